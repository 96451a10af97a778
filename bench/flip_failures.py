"""How the flipping trials of an evaluation went by item kind, beyond the table's counts.

    python bench/flip_failures.py results/flip.json [--past 70]

Per variant: the successes per item kind (box, cylinder, prism) out of its trials, the drops
per kind and how many of them had turned past `--past` degrees before falling back
(`max_rotation_deg`), and the stuck trials that never touched the item (peak force below
1 N). Then the mean peak force per scenario (how hard each variant presses), and the prisms
flipped item by item (the kind on which the variants differ most) and the trial time (the
trials' wall-clock seconds summed, whatever the workers).
"""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

from acp_drake.cli import exit_on_user_error
from acp_drake.evaluation.results_file import read_results
from acp_drake.tasks.flip_objects import ITEM_KINDS, TRAIN_ITEMS, UNSEEN_ITEMS

UNTOUCHED_N = 1.0


@exit_on_user_error
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("--past", type=float, default=70.0)
    args = parser.parse_args()
    results = read_results(args.results, task="flip")
    kind = {item.name: item.kind for item in TRAIN_ITEMS + UNSEEN_ITEMS}
    trials = results["trials"]
    print(f"{'variant':10s} " + "  ".join(f"{k + ' flipped':>16s}" for k in ITEM_KINDS)
          + f"  drops by kind (past {args.past:g} deg)          stuck, never touched")
    for name in dict.fromkeys(t["policy_name"] for t in trials):
        mine = [t for t in trials if t["policy_name"] == name]
        n, won = Counter(kind[t["item"]] for t in mine), Counter()
        drops, past = Counter(), Counter()
        for t in mine:
            won[kind[t["item"]]] += t["success"]
            if t["failure"] == "dropped":
                drops[kind[t["item"]]] += 1
                past[kind[t["item"]]] += t["max_rotation_deg"] > args.past
        untouched = sum(t["failure"] == "stuck" and t["peak_force_N"] < UNTOUCHED_N
                        for t in mine)
        flipped = "  ".join(f"{f'{won[k]} / {n[k]}':>16s}" for k in ITEM_KINDS)
        dropped = ", ".join(f"{k} {drops[k]} ({past[k]})" for k in ITEM_KINDS)
        print(f"{name:10s} {flipped}  {dropped:40s}  {untouched}")
    scenarios = list(dict.fromkeys(t["scenario"] for t in trials))
    print(f"\nmean peak force [N]\n{'variant':10s} " + "  ".join(f"{s:>16s}" for s in scenarios))
    for name in dict.fromkeys(t["policy_name"] for t in trials):
        peaks = [[t["peak_force_N"] for t in trials
                  if t["policy_name"] == name and t["scenario"] == s] for s in scenarios]
        print(f"{name:10s} " + "  ".join(f"{sum(p) / len(p):16.1f}" if p else f"{'-':>16s}"
                                         for p in peaks))
    prisms = sorted({t["item"] for t in trials if kind[t["item"]] == "prism"})
    print("\nprisms flipped, item by item")
    for name in dict.fromkeys(t["policy_name"] for t in trials):
        mine = [t for t in trials if t["policy_name"] == name]
        cells = []
        for item in prisms:
            n = sum(t["item"] == item for t in mine)
            if n:
                cells.append(f"{item} {sum(t['success'] for t in mine if t['item'] == item)} / {n}")
        print(f"{name:10s} " + ", ".join(cells))
    print("\ntrial time [s]")
    for name in dict.fromkeys(t["policy_name"] for t in trials):
        mine = [t["wall_time_s"] for t in trials if t["policy_name"] == name]
        print(f"{name:10s} {sum(mine):.0f} over {len(mine)} trials")


if __name__ == "__main__":
    main()
