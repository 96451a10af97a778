"""How the wiping trials of an evaluation failed, beyond the table's counts.

    python bench/wipe_failures.py results/wipe.json [--same-as OLD.json] [--early 2.5]

Per variant: the force-limit trips by arm (the one with the higher peak force) and how many
came in the first `--early` seconds (both sponges' first contact), the trials with mark left,
those in which not one mark cell was wiped (the remaining area is the drawn one) and the
trial time (the trials' wall time summed, over all workers) [s]; then
the mark-left trials by their number of wipes (one stroke and a stop, or several), and each
arm's peak force over the trials (median and quartiles), and, where the trials recorded it,
how far the vase turned (successes and failures apart; a vase dragged round turns the mark
out of reach) and, for the trials without a push, the wiping arm's peak force beside the
press the default teacher would have used on the same scenes (drawn, then eased off where
it would tip the vase), for the successes, the failures turned over TURNED_DEG and the
others. With
`--same-as`, how many of the trials both files ran (same variant, scenario and seed) ended
alike: the same outcome, remaining mark and peak force.
"""

from __future__ import annotations

import argparse
import dataclasses as dc
from collections import Counter
from pathlib import Path

import numpy as np

from acp_drake.cli import exit_on_user_error
from acp_drake.config import default_scenario_file, load_scenario
from acp_drake.evaluation.results_file import read_results
from acp_drake.tasks.wipe import draw_scene, foot_radius
from acp_drake.tasks.wipe_teacher import untipping_press_force

TURNED_DEG = 20.0  # a vase turned this far has taken much of a mark's arc with it


def read_trials(path: Path) -> list[dict]:
    """The trials of a wiping results file; UserError if it is not one."""
    return read_results(path, task="wipe")["trials"]


def teacher_press(config, trial: dict) -> float:
    """The press [N] the teacher would have used on the trial's scene (its untipping cap);
    `config`: the default WipeTaskConfig."""
    config = dc.replace(config, scenario=trial["scenario"])
    scene = draw_scene(config, np.random.default_rng(trial["seed"]))
    return untipping_press_force(scene.press_force, scene.shape, scene.mark, config.vase_mass,
                                 foot_radius(scene.shape))


def key(trial: dict) -> tuple:
    return trial["policy_name"], trial["scenario"], trial["seed"]


def outcome(trial: dict) -> tuple:
    return (trial["failure"], round(trial.get("remaining_mark_cm2", -1.0), 9),
            round(trial.get("peak_force_N", -1.0), 9))


@exit_on_user_error
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("--same-as", type=Path)
    parser.add_argument("--early", type=float, default=2.5)
    args = parser.parse_args()
    trials = read_trials(args.results)
    print(f"{'variant':10s} trials  force limit (wiping / holding; first {args.early:g} s)  "
          "mark left  no cell wiped  trial time")
    for name in dict.fromkeys(t["policy_name"] for t in trials):
        mine = [t for t in trials if t["policy_name"] == name]
        trips = [t for t in mine if t["failure"] == "force_limit"]
        arm = Counter(0 if t["peak_force_per_arm_N"][0] >= max(t["peak_force_per_arm_N"]) else 1
                      for t in trips)
        early = sum(t["sim_time_s"] < args.early for t in trips)
        left = sum(t["failure"] == "mark_left" for t in mine)
        untouched = sum(t.get("initial_mark_cm2", 0.0) > 0.0
                        and t["remaining_mark_cm2"] == t["initial_mark_cm2"] for t in mine)
        tripped = f"{len(trips)} ({arm[0]} / {arm[1]}; {early})"
        seconds = sum(t.get("wall_time_s", 0.0) for t in mine)
        print(f"{name:10s} {len(mine):6d}  {tripped:44s} {left:9d}  {untouched:13d}  "
              f"{seconds:10.0f}")
    print(f"\n{'variant':10s} mark left after 0 / 1 / 2 / 3+ wipes")
    for name in dict.fromkeys(t["policy_name"] for t in trials):
        wipes = Counter(min(t["wipes"], 3) for t in trials
                        if t["policy_name"] == name and t["failure"] == "mark_left")
        print(f"{name:10s} " + " / ".join(str(wipes[k]) for k in range(4)))
    print(f"\n{'variant':10s} peak force [N], median (quartiles): wiping arm, holding arm")
    for name in dict.fromkeys(t["policy_name"] for t in trials):
        peaks = np.array([t["peak_force_per_arm_N"] for t in trials if t["policy_name"] == name])
        print(f"{name:10s} " + ", ".join(
            "{1:.1f} ({0:.1f}-{2:.1f})".format(*np.percentile(peaks[:, arm], [25, 50, 75]))
            for arm in range(peaks.shape[1])))
    turned = [t for t in trials if "vase_turn_deg" in t]
    if turned:
        print(f"\n{'variant':10s} vase turn [deg], median (max): successes, failures; "
              f"failures turned over {TURNED_DEG:g} deg")
        for name in dict.fromkeys(t["policy_name"] for t in turned):
            mine = [t for t in turned if t["policy_name"] == name]
            cells = []
            for success in (True, False):
                turns = [t["vase_turn_deg"] for t in mine if t["success"] == success]
                cells.append(f"{np.median(turns):.1f} ({max(turns):.1f})" if turns else "-")
            far = sum(t["vase_turn_deg"] > TURNED_DEG for t in mine if not t["success"])
            print(f"{name:10s} {cells[0]}, {cells[1]}; {far}")
        print(f"\n{'variant':10s} without a push, wiping arm's peak force and the teacher's "
              f"press [N], range: successes; failures turned over {TURNED_DEG:g} deg; other "
              "failures")
        config = load_scenario(filename=default_scenario_file("wipe", bimanual=True)).wipe
        for name in dict.fromkeys(t["policy_name"] for t in turned):
            calm = [t for t in turned if t["policy_name"] == name
                    and not t["scenario"].startswith("perturb")]
            groups = ([t for t in calm if t["success"]],
                      [t for t in calm if not t["success"] and t["vase_turn_deg"] > TURNED_DEG],
                      [t for t in calm if not t["success"] and t["vase_turn_deg"] <= TURNED_DEG])
            cells = []
            for group in groups:
                peaks = [t["peak_force_per_arm_N"][0] for t in group]
                press = [teacher_press(config, t) for t in group]
                cells.append(f"{len(group)} trials {min(peaks):.1f}-{max(peaks):.1f} / "
                             f"{min(press):.1f}-{max(press):.1f}" if group else "-")
            print(f"{name:10s} " + "; ".join(cells))
    if args.same_as:
        old = {key(t): outcome(t) for t in read_trials(args.same_as)}
        shared = [t for t in trials if key(t) in old]
        same = sum(outcome(t) == old[key(t)] for t in shared)
        print(f"{same} of the {len(shared)} trials both files ran ended alike")


if __name__ == "__main__":
    main()
