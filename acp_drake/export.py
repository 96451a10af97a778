"""Export a trained policy for shipping: inference weights only, in float16.

    python -m acp_drake.export RUN/policy.pt policies/<task>/<variant>.pt [--as-variant V]
        [--execution_text '{waypoint_interpolation: force, crossfade_steps: 3}']

The exported file loads like any checkpoint (`run --policy`, `evaluate --policy`) and keeps the
configuration, normaliser, training history, dataset record and code version; it cannot be
resumed. The stiff and compliant baselines are one network executed at two stiffnesses, so one
training ships as both: `--as-variant compliant` exports a stiff run as the compliant policy.
`--execution_text` changes how the network's plans are executed (`EXECUTION_FIELDS` of the
PolicyConfig), not the network.
"""

from __future__ import annotations

from pathlib import Path

from acp_drake.cli import UserErrorParser, exit_on_user_error
from acp_drake.errors import UserError
from acp_drake.policy.config import BASELINE_STIFFNESS, EXECUTION_FIELDS


def make_parser() -> UserErrorParser:
    """The command-line interface of `python -m acp_drake.export`."""
    parser = UserErrorParser(prog="python -m acp_drake.export",
                             description=__doc__.split("\n")[0])
    parser.add_argument("source", type=Path, help="a final checkpoint (train's DIR/policy.pt)")
    parser.add_argument("destination", type=Path, help="the exported file")
    parser.add_argument("--as-variant", "--as_variant", dest="as_variant", default=None,
                        choices=tuple(BASELINE_STIFFNESS),
                        help="ship a baseline as the other baseline (the same training)")
    parser.add_argument("--execution_text", "--execution-text", default=None,
                        help="YAML mapping of execution settings written into the exported "
                             f"config ({', '.join(EXECUTION_FIELDS)})")
    return parser


@exit_on_user_error
def main(argv: list[str] | None = None) -> None:
    """Entry point."""
    args = make_parser().parse_args(argv)
    if not args.destination.parent.is_dir():
        raise UserError(f"folder does not exist for {args.destination}")
    from acp_drake.policy.checkpoint import export_for_inference  # torch only when needed

    record = export_for_inference(args.source, args.destination, args.as_variant,
                                  execution=parse_execution_text(args.execution_text))
    config = record["config"]
    size = args.destination.stat().st_size / 1e6
    print(f"wrote {args.destination} ({size:.1f} MB): {config['task']} {config['variant']}, "
          f"epoch {record['epoch']}"
          + (f" (trained as {record['trained_as']})"
             if record["trained_as"] != config["variant"] else ""))


def parse_execution_text(text: str | None) -> dict:
    """The `--execution_text` mapping; a bad one, or one naming another field, is a UserError."""
    if text is None:
        return {}
    import yaml

    try:
        values = yaml.safe_load(text)
    except yaml.YAMLError:
        raise UserError(f"--execution_text is not YAML: {text!r}") from None
    if not isinstance(values, dict):
        raise UserError(f"--execution_text must be a mapping, e.g. '{{crossfade_steps: 3}}', "
                        f"got {text!r}")
    unknown = sorted(set(values) - set(EXECUTION_FIELDS))
    if unknown:
        raise UserError(f"--execution_text: {', '.join(map(str, unknown))} cannot be changed "
                        f"after training (only {', '.join(EXECUTION_FIELDS)})")
    return values


if __name__ == "__main__":
    main()
