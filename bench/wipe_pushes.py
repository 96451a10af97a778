"""Which way each perturbation trial's push went, and how the trials ended by its direction.

    python bench/wipe_pushes.py results/wipe.json [MORE.json ...] [--trials]

The push of the perturbation scenarios is drawn from the trial's seed after its scene
(`draw_push_force`); this replays both draws as the episode makes them from the default
scenario file (as `evaluate` runs it) and gives the push's bearing at the mark
(`push_bearing_deg`: 0 along the strokes' way across the mark, 90 towards the wiping arm,
180 against the strokes, -90 towards the holding arm's side). Per file and variant: the
perturbation trials in each quarter of bearings and in the last three together, their
successes with the rate's 95 % Wilson interval, and the median of how far the vase slid and
turned by the end. `--trials` lists every trial.
"""

from __future__ import annotations

import argparse
import dataclasses as dc
from pathlib import Path

import numpy as np

from acp_drake.cli import exit_on_user_error
from acp_drake.config import default_scenario_file, load_scenario
from acp_drake.evaluation.results_file import read_results
from acp_drake.evaluation.stats import wilson_interval
from acp_drake.tasks.wipe import draw_push_force, draw_scene, push_bearing_deg

QUARTERS = (("along the strokes, towards the wiping arm", 0.0, 90.0),
            ("along the strokes, towards the holding side", -90.0, 0.0),
            ("against the strokes, towards the wiping arm", 90.0, 180.0),
            ("against the strokes, towards the holding side", -180.0, -90.0))


def push_bearing(config, trial: dict) -> float:
    """The bearing [deg] of the push drawn for a perturbation trial; `config`: the default
    WipeTaskConfig (the evaluation's)."""
    config = dc.replace(config, scenario=trial["scenario"])
    rng = np.random.default_rng(trial["seed"])
    scene = draw_scene(config, rng)
    return push_bearing_deg(scene, draw_push_force(config, rng))


def quarter(bearing: float) -> int:
    """The index in QUARTERS of the quarter holding `bearing`."""
    return next(i for i, (_, lo, hi) in enumerate(QUARTERS) if lo < bearing <= hi)


def median(trials: list[dict], field: str) -> str:
    values = [t[field] for t in trials if field in t]
    return f"{np.median(values):5.1f}" if values else "    -"


def cell(trials: list[dict]) -> str:
    """Successes of the trials with their interval, and the vase's median shift and turn."""
    wins = sum(t["success"] for t in trials)
    lo, hi = wilson_interval(wins, len(trials)) if trials else (0.0, 1.0)
    return (f"{wins:2d}/{len(trials):<2d} [{100 * lo:3.0f}-{100 * hi:3.0f}] "
            f"{median(trials, 'vase_shift_cm')} {median(trials, 'vase_turn_deg')}")


@exit_on_user_error
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path, nargs="+")
    parser.add_argument("--trials", action="store_true", help="list every perturbation trial")
    args = parser.parse_args()
    config = load_scenario(filename=default_scenario_file("wipe", bimanual=True)).wipe
    for path in args.results:
        trials = [t for t in read_results(path, task="wipe")["trials"]
                  if t["scenario"].startswith("perturb")]
        print(f"{path}: {len(trials)} perturbation trials")
        bearings = [push_bearing(config, t) for t in trials]
        names = dict.fromkeys(t["policy_name"] for t in trials)
        labels = [f"{label} ({lo:g}, {hi:g}]" for label, lo, hi in QUARTERS]
        width = max(len(label) for label in labels)
        print(f"  {'push bearing':{width}s}  " + "  ".join(f"{n[-32:]:>32s}" for n in names))
        groups = [[i] for i in range(len(QUARTERS))] + [[1, 2, 3]]
        for group, label in zip(groups, [*labels, "the last three together"], strict=True):
            cells = []
            for name in names:
                mine = [t for t, b in zip(trials, bearings, strict=True)
                        if t["policy_name"] == name and quarter(b) in group]
                cells.append(cell(mine))
            print(f"  {label:{width}s}  " + "  ".join(f"{c:>32s}" for c in cells))
        print(f"  {'':{width}s}  (successes/trials [95 % Wilson interval, %], median vase "
              "shift [cm] and turn [deg])")
        if args.trials:
            pairs = sorted(zip(trials, bearings, strict=True),
                           key=lambda tb: (tb[0]["policy_name"], tb[1]))
            for t, b in pairs:
                print(f"    {t['policy_name'][-24:]:24s} {t['scenario']:22s} {t['seed']:8d} "
                      f"bearing {b:7.1f}  {'success' if t['success'] else t['failure']:14s} "
                      f"shift {t.get('vase_shift_cm', float('nan')):5.1f} cm  turn "
                      f"{t.get('vase_turn_deg', float('nan')):5.1f} deg")


if __name__ == "__main__":
    main()
