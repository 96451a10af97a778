"""Compare evaluated policies trial by trial: paired success counts and sign tests.

    python -m acp_drake.compare RESULTS.json [RESULTS.json ...] [--reference NAME]

Reads the `trials` of one or more `evaluate` results files of one task and pairs every policy
with the reference (the first one, or --reference) on the (scenario, seed) trials both ran:
for each, the trials only one of them won and the two-sided exact sign test on those. A policy
in several files is named FILE:POLICY. Files whose `machine` records differ (or that have
none) get a note: a trial's outcome can change with the machine that ran it.
"""

from __future__ import annotations

from pathlib import Path

from acp_drake.cli import UserErrorParser, exit_on_user_error
from acp_drake.errors import UserError
from acp_drake.evaluation.pairing import pair, trials_by_key
from acp_drake.evaluation.results_file import read_results
from acp_drake.evaluation.resume import SETUP_FIELDS  # what must match for trials to pair
from acp_drake.evaluation.stats import sign_test
from acp_drake.evaluation.table import format_columns
from acp_drake.machine import same_numerics


def make_parser() -> UserErrorParser:
    """The command-line interface of `python -m acp_drake.compare`."""
    parser = UserErrorParser(prog="python -m acp_drake.compare",
                             description=__doc__.split("\n")[0])
    parser.add_argument("results", nargs="+", type=Path, help="evaluate results JSON files")
    parser.add_argument("--reference", default=None,
                        help="the policy every other is paired with (default: the first)")
    return parser


def load_policies(paths: list[Path]) -> tuple[dict[str, dict], str | None]:
    """Per policy (its name, or FILE:NAME where names repeat across files): the success of
    each (scenario, seed) trial; and machine_note of the files' machine records. UserError if
    a file is unreadable or the setups differ."""
    loaded, setup, machines = [], None, []
    for path in paths:
        results = read_results(path)
        machines.append(results.get("machine"))
        by_policy = trials_by_key(results["trials"])
        here = {f: results.get(f) for f in SETUP_FIELDS}
        if setup is not None and here != setup[1]:
            field = next(f for f in SETUP_FIELDS if here[f] != setup[1][f])
            raise UserError(f"{path} has {field} {here[field]!r} but {setup[0]} has "
                            f"{setup[1][field]!r}: their trials do not pair")
        setup = setup or (path, here)
        loaded.append((path, by_policy))
    names = [name for _, by_policy in loaded for name in by_policy]
    policies = {}
    for path, by_policy in loaded:
        for name, trials in by_policy.items():
            policies[f"{path.name}:{name}" if names.count(name) > 1 else name] = trials
    return policies, machine_note(machines)


def machine_note(records: list[dict | None]) -> str | None:
    """A one-line note where the files' trials may not have run on one machine (their
    `machine` records differ, or a file has none), else None."""
    if len(records) < 2 or all(same_numerics(records[0], r) for r in records[1:]):
        return None
    return ("note: these files do not record one machine; a trial's outcome can change with "
            "the machine as well as the policy, so pairs across machines differ more (README "
            "\"Reproducible on one machine\")")


def format_p(p: float) -> str:
    """A p-value to three decimals, or "<0.001"."""
    return f"{p:.3f}" if p >= 0.001 else "<0.001"


def format_comparison(policies: dict[str, dict], reference: str) -> str:
    """One row per other policy: its paired counts against the reference and the p-value."""
    ref = policies[reference]
    rows = [("policy", "trials", "both", "reference only", "policy only", "neither", "p")]
    for name, trials in policies.items():
        if name == reference:
            continue
        p = pair(ref, trials)
        rows.append((name, str(p.n), str(p.both), str(p.a_only), str(p.b_only),
                     str(p.neither), format_p(sign_test(p.a_only, p.b_only))))
    return "\n".join([f"reference: {reference} ({sum(ref.values())}/{len(ref)} succeeded)",
                      *format_columns(rows),
                      "p: two-sided exact sign test on the trials only one of the two won"])


@exit_on_user_error
def main(argv: list[str] | None = None) -> None:
    """Entry point: read the results files, print the paired comparison."""
    args = make_parser().parse_args(argv)
    policies, note = load_policies(args.results)
    reference = args.reference or next(iter(policies))
    if reference not in policies:
        raise UserError(f"--reference {reference!r} is not among the policies "
                        f"({', '.join(policies)})")
    if len(policies) < 2:
        raise UserError("only one policy in the results: nothing to compare it with")
    print(format_comparison(policies, reference))
    if note:
        print(note)


if __name__ == "__main__":
    main()
