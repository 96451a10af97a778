"""Inspect a demonstration dataset.

    python -m acp_drake.dataset info PATH.zarr     episodes, durations, rates and sizes
    python -m acp_drake.dataset check PATH.zarr    the same after reading every chunk back
    python -m acp_drake.dataset merge OUT.zarr IN.zarr IN.zarr [...]
                                                   a new store of their episodes, in order
"""

from __future__ import annotations

import argparse
from pathlib import Path

from acp_drake.cli import UserErrorParser, exit_on_user_error
from acp_drake.dataset.info import format_info
from acp_drake.dataset.merge import merge_stores


def make_parser() -> argparse.ArgumentParser:
    """The command-line interface of `python -m acp_drake.dataset`."""
    parser = UserErrorParser(prog="python -m acp_drake.dataset",
                             description=__doc__.split("\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    for name, text in (("info", "episodes, durations, rates and sizes"),
                       ("check", "read every chunk back and check it, then print the info")):
        command = commands.add_parser(name, help=text, description=text)
        command.add_argument("store", type=Path, help="the dataset, PATH.zarr")
    merge = commands.add_parser(
        "merge", help="a new store of the episodes of several, in order",
        description="Write a new store holding the episodes of the given stores, renumbered "
                    "in order (same task, arms, camera and labels).")
    merge.add_argument("out", type=Path, help="the new dataset, OUT.zarr (must not exist)")
    merge.add_argument("inputs", type=Path, nargs="+", metavar="IN",
                       help="the stores to join, PATH.zarr")
    return parser


@exit_on_user_error
def main(argv: list[str] | None = None) -> None:
    """Entry point."""
    args = make_parser().parse_args(argv)
    if args.command == "merge":
        count = merge_stores(args.out, args.inputs)
        print(f"{args.out}: {count} episodes from {len(args.inputs)} stores")
        return
    print(format_info(args.store, deep=args.command == "check"))
    if args.command == "check":
        print("check: every chunk of every episode reads back")


if __name__ == "__main__":
    main()
