"""Where the wiping sponge touched the vase, against where the mark is, in one episode.

    python bench/wipe_strokes.py [--policy teacher|acp|PATH] [--scenario small_mark]
        [--seed 1000000] [--duration 14] [--every S] [--return-offset D]

Runs one wiping episode (cameras on for a policy, as in an evaluation) and prints the mark's
cells (height up the vase and angle about its axis, vase frame at the start), then each stretch
of at least 0.1 s in which the wiping arm's sensor reads above 0.8 N (a contact, or early on
the hand's own acceleration): when, the tool centre's height and angle range, and the force.
With `--every S`, also where the tool centre was every S seconds: its height and angle and its
distance outside the vase's surface as the vase stood at the start (a sponge that never
touches: how far off it stayed; a vase pushed or dragged away reads as a larger distance).
`--return-offset D` runs the teacher back and forth (`wipe.return_stroke_offset`).
Last, the episode's success, failure and wipes.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from acp_drake.cli import exit_on_user_error
from acp_drake.evaluation.runner import Trial, trial_scenario
from acp_drake.policy.shipped import policy_file
from acp_drake.run import load_trained_policy
from acp_drake.tasks.wipe_episode import build_wipe_episode

PERIOD, ON_FORCE, MIN_SAMPLES = 0.02, 0.8, 5


@exit_on_user_error
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", default="teacher")
    parser.add_argument("--scenario", default="small_mark")
    parser.add_argument("--seed", type=int, default=1_000_000)
    parser.add_argument("--duration", type=float, default=14.0)
    parser.add_argument("--every", type=float, default=0.0,
                        help="also print the tool centre's place every this many seconds")
    parser.add_argument("--return-offset", type=float, default=0.0,
                        help="the teacher's wipe.return_stroke_offset [m] (back and forth)")
    args = parser.parse_args()
    path = None if args.policy == "teacher" else policy_file(args.policy, "wipe")
    policy = None if path is None else load_trained_policy(path, "wipe")
    scenario = trial_scenario(Trial("wipe", args.policy, str(path or "teacher"), args.scenario,
                                    args.seed, args.duration))
    scenario.wipe.return_stroke_offset = args.return_offset
    scenario.validate()
    with tempfile.TemporaryDirectory() as workdir:
        builder = DiagramBuilder()
        episode = build_wipe_episode(builder, scenario, Path(workdir), policy=policy)
        arm = episode.station.arms[0]
        tcp = builder.GetSubsystemByName(f"{arm.config.name}_tcp_pose")
        pose_log = LogVectorOutput(tcp.get_output_port(), builder, publish_period=PERIOD)
        force_log = LogVectorOutput(arm.sensor.GetOutputPort("wrench_world"), builder,
                                    publish_period=PERIOD)
        diagram = builder.Build()
        simulator = Simulator(diagram)
        ApplySimulatorConfig(scenario.simulator_config, simulator)
        context = simulator.get_mutable_context()
        diagram.SetRandomContext(context, RandomGenerator(args.seed))
        simulator.Initialize()
        simulator.AdvanceTo(args.duration)
        scene, mark = episode.scene, episode.scene.mark_initial
        rows, cols = np.nonzero(mark.dirty)
        print(f"mark cells: {mark.z[rows].min() * 100:.1f}-{mark.z[rows].max() * 100:.1f} cm "
              f"up the {scene.shape.height * 100:.1f} cm vase, angle "
              f"{mark.theta[cols].min():.2f}-{mark.theta[cols].max():.2f} rad")
        times = pose_log.FindLog(context).sample_times()
        p_V = (scene.X_WV.inverse().multiply(pose_log.FindLog(context).data()[:3])).T
        force = np.linalg.norm(force_log.FindLog(context).data()[:3], axis=0)
        edges = np.flatnonzero(np.diff(np.r_[0, (force > ON_FORCE).astype(int), 0]))
        for start, end in zip(edges[::2], edges[1::2], strict=True):
            if end - start < MIN_SAMPLES:
                continue
            z, angle = p_V[start:end, 2] * 100, np.arctan2(p_V[start:end, 1], p_V[start:end, 0])
            print(f"contact {times[start]:5.2f}-{times[end - 1]:5.2f} s: tool centre "
                  f"{z.min():.1f}-{z.max():.1f} cm up, angle {angle.min():.2f}-{angle.max():.2f}"
                  f" rad, force mean {force[start:end].mean():.1f} N, peak "
                  f"{force[start:end].max():.1f} N")
        if args.every > 0:
            step = max(1, round(args.every / PERIOD))
            for i in range(0, len(times), step):
                z = float(np.clip(p_V[i, 2], 0.0, scene.shape.height))
                gap = np.hypot(p_V[i, 0], p_V[i, 1]) - float(scene.shape.radius(z))
                print(f"t {times[i]:5.2f} s: tool centre {p_V[i, 2] * 100:5.1f} cm up, angle "
                      f"{np.arctan2(p_V[i, 1], p_V[i, 0]):5.2f} rad, {gap * 100:5.1f} cm outside"
                      f" the surface, force {force[i]:4.1f} N")
        summary = episode.summarize(context)
        print(json.dumps({k: summary.get(k) for k in ("success", "failure", "wipes",
                                                      "initial_mark_cm2", "remaining_mark_cm2")}))


if __name__ == "__main__":
    main()
