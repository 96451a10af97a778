"""Trial by trial, how a rerun of an evaluation differs from the original.

    python bench/rerun_diff.py ORIGINAL.json RERUN.json

For each policy in both results files (`python -m acp_drake.evaluate --out`), on the
(scenario, seed) trials both ran: the success rate in each, how many trials ended the same
way (and, of the others, how many only the original won : only the rerun won), how many
ended with the same failure reason, and how many reached the same peak force to 0.01 N
(README "Reproducible on one machine").
"""

from __future__ import annotations

import argparse
from pathlib import Path

from acp_drake.cli import exit_on_user_error
from acp_drake.evaluation.results_file import read_results
from acp_drake.evaluation.table import format_columns

PEAK_TOLERANCE_N = 0.01


@exit_on_user_error
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("original", type=Path)
    parser.add_argument("rerun", type=Path)
    args = parser.parse_args()
    a, b = read_results(args.original), read_results(args.rerun)
    rows = [("policy", "trials", "original", "rerun", "same outcome", "only original : only rerun",
             "same failure", f"peak within {PEAK_TOLERANCE_N} N")]
    for name in a["policies"]:
        one = {(t["scenario"], t["seed"]): t for t in a["trials"] if t["policy_name"] == name}
        two = {(t["scenario"], t["seed"]): t for t in b["trials"] if t["policy_name"] == name}
        keys = [k for k in one if k in two]
        if not keys:
            continue
        changed = [k for k in keys if one[k]["success"] != two[k]["success"]]
        rows.append((name, str(len(keys)),
                     f"{100 * sum(one[k]['success'] for k in keys) / len(keys):.0f} %",
                     f"{100 * sum(two[k]['success'] for k in keys) / len(keys):.0f} %",
                     str(len(keys) - len(changed)),
                     f"{sum(one[k]['success'] for k in changed)} : "
                     f"{sum(two[k]['success'] for k in changed)}",
                     str(sum(one[k]["failure"] == two[k]["failure"] for k in keys)),
                     str(sum(abs(one[k]["peak_force_N"] - two[k]["peak_force_N"])
                             < PEAK_TOLERANCE_N for k in keys))))
    print("\n".join(format_columns(rows)))


if __name__ == "__main__":
    main()
