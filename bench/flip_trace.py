"""How a flipping policy pushed one item: rotation, force and its plan's target over time.

    python bench/flip_trace.py [--policy acp|PATH] [--scenario train_items] [--seed 1000000]
        [--duration 10] [--every 0.1]

Runs one evaluation trial as `evaluate` does (the same scenario, seed and 0.1 s steps, ending
when its outcome is settled) and prints, every S seconds: the item's rotation, the sensor's
force, the finger's position, the item's position (its body origin: whether a push slides
it), where the executed plan's virtual target lies from it (a target ahead of the finger is a
push; one on it holds still) and the stiffness's largest and smallest eigenvalues. Last, how
many times the finger came down on the item (bench/flip_descents.py's count, on the 50 Hz log);
how many samples of that log had a compliant plan (smallest stiffness below 1000 N/m), how many
of those sensed under 0.5 N (a push on nothing) and how far their virtual target lay from the
finger; how many plans reached DDIM's clip (a normalised action position at -1 or 1: a motion
the normaliser's range allows no further, see `action_position_halfspan`), per column; and the
trial's success, failure and rotations, as its results-file entry has them.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
from flip_descents import DOWN_M, UP_M, descents  # beside this script in bench/
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from acp_drake.cli import exit_on_user_error
from acp_drake.dataset.takeover import LOST_N, SOFT_K
from acp_drake.evaluation.runner import Trial, trial_scenario
from acp_drake.policy.actions import action_position_mask
from acp_drake.policy.shipped import policy_file
from acp_drake.run import load_trained_policy
from acp_drake.tasks.episode_simulator import advance_in_steps, episode_simulator
from acp_drake.tasks.flip_episode import build_flip_episode

PERIOD = 0.02  # the loggers' period [s]
# A plan whose smallest stiffness is below SOFT_K [N/m] is compliant (pushing); under LOST_N [N]
# it pushes on nothing (the thresholds of `collect --takeover-from`).
CLIP_AT = 0.999  # a normalised action this close to +-1 is at DDIM's clip_sample bound


@exit_on_user_error
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", default="acp")
    parser.add_argument("--scenario", default="train_items")
    parser.add_argument("--seed", type=int, default=1_000_000)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--every", type=float, default=0.1, help="print every this many seconds")
    args = parser.parse_args()
    path = policy_file(args.policy, "flip")
    policy = load_trained_policy(path, "flip")
    clipped = record_clipped_plans(policy)
    scenario = trial_scenario(Trial("flip", args.policy, str(path), args.scenario, args.seed,
                                    args.duration))
    with tempfile.TemporaryDirectory() as workdir:
        builder = DiagramBuilder()
        episode = build_flip_episode(builder, scenario, Path(workdir), policy=policy)
        arm = episode.station.arms[0]
        tcp = builder.GetSubsystemByName(f"{arm.config.name}_tcp_pose")
        decoder = builder.GetSubsystemByName(f"{arm.config.name}_decoder")
        logs = {"pose": LogVectorOutput(tcp.get_output_port(), builder, PERIOD),
                "force": LogVectorOutput(arm.sensor.GetOutputPort("wrench_world"), builder,
                                         PERIOD),
                "target": LogVectorOutput(decoder.GetOutputPort("target_pose"), builder, PERIOD),
                "k": LogVectorOutput(decoder.GetOutputPort("stiffness"), builder, PERIOD)}
        diagram = builder.Build()
        plant = episode.station.plant
        item_log: list[tuple[float, ...]] = []  # time, rotation [deg], item position [m]

        def log_item(root) -> None:
            """Samples the item's turn and place every PERIOD (after the episode's monitor)."""
            if not item_log or root.get_time() >= item_log[-1][0] + PERIOD:
                X_WI = plant.EvalBodyPoseInWorld(plant.GetMyContextFromRoot(root),
                                                 episode.item_body)
                item_log.append((root.get_time(), episode.rotation_deg, *X_WI.translation()))

        simulator = episode_simulator(scenario, diagram, episode, watch=log_item)
        context = simulator.get_mutable_context()
        advance_in_steps(simulator, args.duration)
        data = {name: log.FindLog(context) for name, log in logs.items()}
        times = data["pose"].sample_times()
        rot_t, rot, *item_xyz = np.array(item_log).T
        item_xyz = np.array(item_xyz).T
        step = max(1, round(args.every / PERIOD))
        # per logged sample: the stiffness's eigenvalues (ascending) and the virtual target's
        # offset from the finger [m]
        eigs = np.linalg.eigvalsh(data["k"].data()[:9].T.reshape(-1, 3, 3))
        offsets = data["target"].data()[:3] - data["pose"].data()[:3]
        print(f"item {episode.scene.item.name} ({episode.scene.item.kind})")
        for i in range(0, len(times), step):
            p = data["pose"].data()[:3, i]
            ahead = offsets[:, i] * 1000
            eig = eigs[i]
            j = min(np.searchsorted(rot_t, times[i]), len(rot) - 1)
            print(f"t {times[i]:5.2f} s: rotation {rot[j]:5.1f} deg, force "
                  f"{np.linalg.norm(data['force'].data()[:3, i]):4.1f} N, finger "
                  f"{np.round(p, 3).tolist()} m, item {np.round(item_xyz[j], 3).tolist()} m, "
                  f"target ahead {np.round(ahead, 1).tolist()} mm,"
                  f" k {eig[-1]:6.0f} / {eig[0]:6.0f} N/m")
        print(f"descents: {descents(data['pose'].data()[2], DOWN_M, UP_M)} (the finger below "
              f"{DOWN_M} m after above {UP_M} m)")
        soft = eigs[:, 0] < SOFT_K
        if soft.any():
            lost = soft & (np.linalg.norm(data["force"].data()[:3], axis=0) < LOST_N)
            ahead = np.linalg.norm(offsets, axis=0)
            print(f"compliant: {soft.sum()} of {len(soft)} samples with the smallest stiffness "
                  f"below {SOFT_K:.0f} N/m, {lost.sum()} of them with under {LOST_N} N of force; "
                  f"the virtual target then {np.median(ahead[soft]) * 1000:.1f} mm from the "
                  f"finger (median)")
        else:
            print(f"compliant: none of {len(soft)} samples below {SOFT_K:.0f} N/m")
        columns = np.flatnonzero(action_position_mask(
            1, policy.config.action_dim_per_arm, policy.config.virtual_target_encoding))
        at_clip = np.array(clipped)[:, columns] if clipped else np.zeros((0, len(columns)))
        print(f"at the clip: {at_clip.any(axis=1).sum()} of {len(at_clip)} plans had an action "
              f"position at -1 or 1; per position column "
              f"{dict(zip(columns.tolist(), at_clip.sum(axis=0).tolist(), strict=True))}")
        summary = episode.summarize(context)
        print(json.dumps({k: summary.get(k) for k in ("success", "failure", "rotation_deg",
                                                      "max_rotation_deg")}))


def record_clipped_plans(policy) -> list[np.ndarray]:
    """Wrap `policy.sample` so that each plan appends which action columns reached DDIM's clip
    (|normalised| >= CLIP_AT at any waypoint); returns that list."""
    clipped: list[np.ndarray] = []
    sample = policy.sample

    def recording_sample(*args, **kwargs):
        actions = sample(*args, **kwargs)
        normalised = policy.normalizer.normalize("action", actions)
        clipped.append((normalised.abs() >= CLIP_AT).flatten(0, 1).any(dim=0).cpu().numpy())
        return actions

    policy.sample = recording_sample
    return clipped


if __name__ == "__main__":
    main()
