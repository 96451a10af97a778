"""How much of a policy's failure belongs to the trial and how much to chance.

    python bench/seed_outcomes.py RUN.json[:POLICY] RUN.json[:POLICY] ...

Each argument is one run of a policy (`python -m acp_drake.evaluate --out`; name the policy
after a colon where the file holds several), typically the same weights executed in several
ways on the same seeds. For the (scenario, seed) trials all runs share, it counts how many of
the runs won each trial, beside the counts that independent runs at the pooled success rate
would give (binomial): many trials won by none or by all say that their outcome is set by the
trial, many split ones that it is set by chance. Per scenario the same counts, then the trials
no run won, with each run's failure reason. The files must share their setup, and a note says
when they do not record one machine, as `python -m acp_drake.compare` checks and says.
"""

from __future__ import annotations

import argparse
from collections import Counter
from math import comb
from pathlib import Path

from acp_drake.cli import UserError, exit_on_user_error
from acp_drake.compare import load_policies
from acp_drake.evaluation.results_file import read_results
from acp_drake.evaluation.table import failure_reason, format_columns


def run_trials(spec: str) -> dict[tuple[str, int], dict]:
    """'FILE[:POLICY]' -> that policy's trials by (scenario, seed)."""
    path, _, name = spec.partition(":")
    results = read_results(Path(path))
    names = results["policies"]
    if not name:
        if len(names) != 1:
            raise UserError(f"{path} holds {len(names)} policies ({', '.join(names)}): "
                            "name one as FILE:POLICY")
        name = names[0]
    elif name not in names:
        raise UserError(f"{path} has no policy {name!r} (it has {', '.join(names)})")
    return {(t["scenario"], t["seed"]): t for t in results["trials"] if t["policy_name"] == name}


def won_counts(runs: list[dict], keys: list) -> Counter:
    """How many trials each number of runs won."""
    return Counter(sum(bool(run[k]["success"]) for run in runs) for k in keys)


def binomial_counts(n_runs: int, n_trials: int, rate: float) -> list[float]:
    """Expected trials won by 0..n_runs runs if every run won every trial with `rate`."""
    return [n_trials * comb(n_runs, c) * rate**c * (1 - rate) ** (n_runs - c)
            for c in range(n_runs + 1)]


@exit_on_user_error
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("runs", nargs="+", help="RUN.json[:POLICY], two or more")
    args = parser.parse_args()
    if len(args.runs) < 2:
        raise UserError("give two or more runs")
    _, note = load_policies(sorted({Path(spec.partition(":")[0]) for spec in args.runs}))
    runs = [run_trials(spec) for spec in args.runs]
    keys = sorted(set.intersection(*(set(run) for run in runs)))
    if not keys:
        raise UserError("the runs share no (scenario, seed) trial")
    n = len(runs)
    rate = sum(bool(run[k]["success"]) for run in runs for k in keys) / (n * len(keys))
    header = ("trials", *(f"won by {c}" for c in range(n + 1)))
    counts = won_counts(runs, keys)
    rows = [header, (f"{len(keys)}", *(str(counts[c]) for c in range(n + 1))),
            ("binomial", *(f"{x:.1f}" for x in binomial_counts(n, len(keys), rate)))]
    print(f"{n} runs, {len(keys)} shared trials, pooled success rate {100 * rate:.1f} %")
    if note:
        print(note)
    print("\n".join(format_columns(rows)))
    print()
    scenario_rows = [("scenario", *header)]
    for scenario in sorted({k[0] for k in keys}):
        mine = [k for k in keys if k[0] == scenario]
        counts = won_counts(runs, mine)
        scenario_rows.append((scenario, str(len(mine)), *(str(counts[c]) for c in range(n + 1))))
    print("\n".join(format_columns(scenario_rows)))
    never = [k for k in keys if not any(run[k]["success"] for run in runs)]
    if never:
        print(f"\nwon by no run ({len(never)}):")
        for key in never:
            reasons = ", ".join(str(failure_reason(run[key])) for run in runs)
            print(f"  {key[0]} {key[1]}: {reasons}")


if __name__ == "__main__":
    main()
