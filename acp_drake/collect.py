"""Collect teacher demonstrations into a zarr dataset, in parallel and resumably.

    python -m acp_drake.collect --task wipe --episodes 200 --out data/wipe.zarr

Each attempt runs the task's simulated kinesthetic teacher with seed `--seed` + attempt and
records both arms' streams and wrist-camera frames (acp_drake.dataset.layout). Successful
episodes are stored (all of them with --keep-failures) until the store holds N episodes;
rerunning the same command after an interruption resumes where it stopped.

    python -m acp_drake.collect --task flip --takeover-from acp --seed 30000 --episodes 260 \
        --max_attempts 300 --out data/flip.zarr

adds recovery demonstrations: each attempt rolls the policy out first and, where it loses the
item, records the teacher taking over from that state (acp_drake.dataset.takeover). With
`--task wipe` the teacher takes over where the wiping policy's sponge came off the vase with
mark left, or where it has not touched the vase after 5 s (acp_drake.dataset.wipe_takeover).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from acp_drake.cli import UserErrorParser, exit_on_user_error
from acp_drake.config import TASKS
from acp_drake.dataset.collect import CollectParams, WorkerPoolError, collect


def make_parser() -> argparse.ArgumentParser:
    """The command-line interface of `python -m acp_drake.collect`."""
    parser = UserErrorParser(prog="python -m acp_drake.collect",
                             description=__doc__.split("\n")[0])
    parser.add_argument("--task", choices=TASKS, required=True, help="which task's teacher")
    parser.add_argument("--episodes", type=int, required=True,
                        help="how many episodes the store should hold")
    parser.add_argument("--out", type=Path, required=True, help="the dataset, PATH.zarr")
    parser.add_argument("--scenario", default=None,
                        help="the task's scenario (default: train for wipe, train_items for "
                             "flip)")
    parser.add_argument("--seed", type=int, default=0, help="seed of attempt 0 (attempt a uses "
                                                           "seed + a)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                        help="worker processes (default: one per core; 0 runs in this process)")
    parser.add_argument("--keep-failures", "--keep_failures", dest="keep_failures",
                        action="store_true", help="store failed episodes too")
    parser.add_argument("--scenario_file", default=None,
                        help="scenario YAML (default: diagrams/wipe_bimanual.yaml or "
                             "diagrams/flip.yaml)")
    parser.add_argument("--scenario_text", default="{}",
                        help="YAML applied on top of the scenario file, e.g. "
                             "'{wipe: {camera: {size: [224, 224]}}}'")
    parser.add_argument("--duration", type=float, default=None,
                        help="simulated seconds per episode (default: 14 wipe, 10 flip)")
    parser.add_argument("--takeover-from", "--takeover_from", dest="takeover_from",
                        default=None, metavar="POLICY",
                        help="roll this policy (a shipped variant or a checkpoint) out first "
                             "and record the teacher taking over where it loses the item "
                             "(flip), or leaves mark or stalls short of the vase (wipe)")
    parser.add_argument("--max_attempts", type=int, default=None,
                        help="give up after this many attempts of this run (default: 5 N)")
    return parser


@exit_on_user_error
def main(argv: list[str] | None = None) -> None:
    """Entry point: parse flags, collect, report."""
    args = make_parser().parse_args(argv)
    params = CollectParams(task=args.task, scenario=args.scenario, seed=args.seed,
                           scenario_file=args.scenario_file, scenario_text=args.scenario_text,
                           duration=args.duration, takeover_from=args.takeover_from)
    try:
        report = collect(params, args.out, args.episodes, workers=args.workers,
                         keep_failures=args.keep_failures, max_attempts=args.max_attempts)
    except WorkerPoolError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(1)
    print(report.line())
    if not report.complete:
        print(f"error: gave up after the maximum number of attempts with {report.total} of "
              f"{args.episodes} episodes (raise --max_attempts)", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
