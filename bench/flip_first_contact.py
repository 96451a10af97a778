"""Where a flipping rollout's finger first meets the item, against where the teacher meets it.

    python bench/flip_first_contact.py RESULTS.json [--policy NAME] [--failure F]
        [--scenes-of OTHER.json] [--limit N] [--teacher]

The teacher lifts an item by its far face: the finger's tip sphere pushes the face at mid
height (flip_teacher.FlipGeometry), below the face's top edge. A finger that comes down on the
top instead presses the item into the table, which no push turns. For each trial of a results
file (`python -m acp_drake.evaluate --out`; `--policy` picks one of its policies, `--failure`
one outcome, `none` for the successes; with `--scenes-of`, the scenes where OTHER's first
policy had that outcome) this re-runs the trial's episode until the finger first
pushes the item with more than 0.5 N (the plant's hydroelastic contact between the two bodies)
and prints where: the tip centre's height above the face's top edge and the force's angle from
the horizontal (about 0 deg on the face, about 90 on the top); then, over the next second, the
mean push, the angle of the mean push above the horizontal (> 0 lifts, < 0 presses down) and
how far the item turned. `--teacher` runs the teacher on
the same scene as well. The outcome is the results file's; a trial runs in one process with one
torch thread as in an evaluation worker, so its rollout up to the contact is the trial's.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from collections import Counter
from pathlib import Path

from acp_drake.cli import exit_on_user_error
from acp_drake.evaluation.results_file import read_results

os.environ.setdefault("OMP_NUM_THREADS", "1")  # as in an evaluation worker

CONTACT_FORCE_N = 0.5
STEP_S = 0.01
FOLLOW_S = 1.0  # how long after the first contact the push is followed [s]


def first_contact(scenario, policy) -> dict | None:
    """Runs the scenario's flip episode (the teacher when `policy` is None) until the finger
    pushes the item with more than CONTACT_FORCE_N, then FOLLOW_S on; returns the contact's
    time, the tip centre's height above the face's top edge [mm], the force's angle from the
    horizontal [deg], the mean push magnitude over FOLLOW_S [N], the mean push's angle above
    the horizontal [deg] (> 0 lifts the item, < 0 presses it down) and the item's rotation at
    its end [deg], or None if they never touch within the scenario's duration."""
    import numpy as np
    from pydrake.all import DiagramBuilder

    from acp_drake.station.models import TOOL_MODEL_NAMES, tool_model_name
    from acp_drake.tasks.episode_simulator import advance_to, episode_simulator
    from acp_drake.tasks.flip_episode import build_flip_episode
    from acp_drake.tasks.flip_objects import item_rotation_deg
    from acp_drake.tasks.flip_teacher import FlipGeometry

    with tempfile.TemporaryDirectory(prefix="acp_drake_") as workdir:
        builder = DiagramBuilder()
        episode = build_flip_episode(builder, scenario, Path(workdir), policy=policy)
        diagram = builder.Build()
        simulator = episode_simulator(scenario, diagram, episode)  # as its trial is run
        root = simulator.get_mutable_context()
        plant = episode.station.plant
        arm = episode.station.arms[0]
        tcp = diagram.GetSubsystemByName(f"{arm.config.name}_tcp_pose")
        tool = plant.GetModelInstanceByName(tool_model_name(arm.config))
        finger = set(plant.GetCollisionGeometriesForBody(
            plant.GetBodyByName(TOOL_MODEL_NAMES[arm.config.tool], tool)))
        item = set(plant.GetCollisionGeometriesForBody(episode.item_body))
        top = FlipGeometry.of(episode.scene.item, 0.0).top
        plant_context = plant.GetMyContextFromRoot(root)
        R_WI_0 = plant.EvalBodyPoseInWorld(plant_context, episode.item_body).rotation()

        def item_force() -> np.ndarray:
            """The finger's push on the item, in world [N]."""
            results = plant.get_contact_results_output_port().Eval(plant_context)
            force = np.zeros(3)
            for i in range(results.num_hydroelastic_contacts()):
                info = results.hydroelastic_contact_info(i)
                surface = info.contact_surface()
                ids = (surface.id_M(), surface.id_N())
                if ids[0] in finger and ids[1] in item:
                    force -= info.F_Ac_W().translational()  # on N (the item) is -F on M
                elif ids[1] in finger and ids[0] in item:
                    force += info.F_Ac_W().translational()
            return force

        contact, pushes = None, []
        while root.get_time() < scenario.simulation_duration - 1e-9:
            ended = advance_to(simulator, root.get_time() + STEP_S)
            force = item_force()
            if contact is None and np.linalg.norm(force) > CONTACT_FORCE_N:
                X_WI = plant.EvalBodyPoseInWorld(plant_context, episode.item_body)
                p_I = X_WI.inverse() @ tcp.get_output_port().Eval(
                    tcp.GetMyContextFromRoot(root))[:3]
                contact = {"time_s": root.get_time(),
                           "above_top_mm": 1000.0 * (p_I[2] - top),
                           "angle_deg": math.degrees(math.atan2(
                               abs(force[2]), math.hypot(force[0], force[1])))}
            elif contact is not None:
                pushes.append(force)
                if root.get_time() >= contact["time_s"] + FOLLOW_S - 1e-9:
                    break
            if ended:  # the outcome settled (a tripped force limit, say)
                break
        if contact is None:
            return None
        R_WI = plant.EvalBodyPoseInWorld(plant_context, episode.item_body).rotation()
        forces = np.array(pushes or [np.zeros(3)])
        mean = forces.mean(axis=0)
        contact.update(mean_push_N=float(np.linalg.norm(forces, axis=1).mean()),
                       lift_deg=math.degrees(math.atan2(mean[2], math.hypot(mean[0], mean[1]))),
                       rotation_deg=item_rotation_deg(R_WI_0, R_WI))
        return contact


@exit_on_user_error
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("--policy", help="policy_name in the file (default: its first)")
    parser.add_argument("--failure", help="only trials with this failure (none: successes)")
    parser.add_argument("--scenes-of", type=Path, metavar="OTHER",
                        help="the scenes where OTHER's first policy had --failure")
    parser.add_argument("--limit", type=int, default=0, help="at most this many trials")
    parser.add_argument("--teacher", action="store_true", help="the teacher on each scene too")
    args = parser.parse_args()

    import torch

    from acp_drake.evaluation.runner import Trial, trial_scenario
    from acp_drake.policy.shipped import REPO_ROOT
    from acp_drake.run import load_trained_policy

    torch.set_num_threads(1)
    results = read_results(args.results, task="flip")
    trials = results["trials"]
    name = args.policy or trials[0]["policy_name"]

    def has_outcome(t: dict) -> bool:
        return args.failure is None or str(t["failure"]).lower() == args.failure.lower()

    chosen = [t for t in trials if t["policy_name"] == name and t["task"] == "flip"]
    if args.scenes_of is None:
        chosen = [t for t in chosen if has_outcome(t)]
    else:
        other = read_results(args.scenes_of, task="flip")["trials"]
        scenes = {(o["scenario"], o["seed"]) for o in other
                  if o["policy_name"] == other[0]["policy_name"] and has_outcome(o)}
        chosen = [t for t in chosen if (t["scenario"], t["seed"]) in scenes]
    if args.limit:
        chosen = chosen[:args.limit]
    if not chosen:
        raise SystemExit(f"no flip trials of {name!r} with failure {args.failure!r}")
    path = Path(chosen[0]["policy_file"])
    if not path.is_absolute():  # a shipped policy, recorded relative to the repository
        path = REPO_ROOT / path
    policy = load_trained_policy(path, "flip")
    print(f"{name} ({path}), {len(chosen)} trials; first push above {CONTACT_FORCE_N} N")
    counts = Counter()
    for t in chosen:
        trial = Trial("flip", name, str(path), t["scenario"], t["seed"], results["duration_s"])
        row = [f"{t['scenario']:>16} {t['seed']} {t['item']:>13} {t['failure'] or 'success':>11}"]
        runs = [("policy", policy)] + ([("teacher", None)] if args.teacher else [])
        for who, driver in runs:
            scenario = trial_scenario(trial)
            if driver is None:
                scenario.policy = "teacher"
            contact = first_contact(scenario, driver)
            if contact is None:
                row.append(f"{who}: never")
                counts[(who, "never")] += 1
                continue
            where = "top" if contact["angle_deg"] > 45.0 else "face"
            counts[(who, where)] += 1
            row.append(f"{who}: {where} at {contact['time_s']:.2f} s, "
                       f"{contact['above_top_mm']:+.1f} mm, {contact['angle_deg']:.0f} deg; "
                       f"{FOLLOW_S:g} s on: push {contact['mean_push_N']:.1f} N at "
                       f"{contact['lift_deg']:+.0f} deg, turned {contact['rotation_deg']:.0f} deg")
        print("  ".join(row), flush=True)
    print("first contact:", ", ".join(f"{who} {where} {n}"
                                      for (who, where), n in sorted(counts.items())))


if __name__ == "__main__":
    main()
