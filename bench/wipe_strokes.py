"""Where the wiping sponge touched the vase, against where the mark is, in one episode.

    python bench/wipe_strokes.py [--policy teacher|acp|PATH] [--scenario small_mark]
        [--seed 1000000] [--duration 14] [--every S] [--return-offset D]
        [--scenario_text TEXT]

Runs one wiping episode as an evaluation trial is run (cameras on for a policy; the episode's
monitor removes the wiped cells from the cameras' view and ends it once its outcome is settled,
so the trace replays the trial of the same seed) and prints the mark's cells (height up the
vase and angle about its axis, vase frame at the start), then each stretch of at least 0.1 s
in which the wiping arm's sensor reads above 0.8 N (a contact, or early on the hand's own
acceleration): when, the tool centre's height and angle range, and the force.
With `--every S`, also where the tool centre was every S seconds: its height and angle and its
distance outside the vase's surface as the vase stood at the start (a sponge that never
touches: how far off it stayed; a vase pushed or dragged away reads as a larger distance),
how far the vase had turned about the vertical and tilted by then, the wiping and holding
arms' peak force over the S seconds before, and, for a policy, each arm's commanded stiffness
k, how far its virtual target lay from its reference pose (the spring's stretch: k times it
is the press it asks for) and the angle between that stretch and the force read then (the
policy is compliant along the stretch and stiff across it; a sliding sponge's friction alone
tilts the force by up to about 29 degrees).
`--return-offset D` runs the teacher back and forth (`wipe.return_stroke_offset`);
`--scenario_text` is applied on top of the trial's scenario (the teacher's press force, say).
Last, the episode's success, failure, wipes, mark before and after, the vase's turn and, in
the perturbation scenarios, when the push began.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from acp_drake.cli import exit_on_user_error
from acp_drake.config import apply_scenario_text
from acp_drake.evaluation.runner import Trial, trial_scenario
from acp_drake.policy.shipped import policy_file
from acp_drake.run import load_trained_policy
from acp_drake.tasks.episode_simulator import advance_to, episode_simulator
from acp_drake.tasks.wipe_episode import build_wipe_episode

PERIOD, ON_FORCE, MIN_SAMPLES = 0.02, 0.8, 5


def vase_yaw_and_tilt(episode, root) -> tuple[float, float]:
    """How far the vase has turned about the vertical [deg, signed] and tilted off it [deg]
    since the start."""
    plant = episode.station.plant
    X_WV = plant.EvalBodyPoseInWorld(plant.GetMyContextFromRoot(root), episode.vase_body)
    R = (episode.scene.X_WV.rotation().inverse() @ X_WV.rotation()).matrix()
    tilt = np.degrees(np.arccos(np.clip(R[2, 2], -1.0, 1.0)))
    return float(np.degrees(np.arctan2(R[1, 0], R[0, 0]))), float(tilt)


def commanded_spring(diagram, root, arm) -> tuple[float, float, float] | None:
    """The policy's commanded stiffness k [N/m] for `arm`, the distance [m] from its reference
    pose to its virtual target, and the angle [deg] between that stretch and the force its
    sensor reads now (the ACP is compliant along the stretch only, stiff across it; a sliding
    sponge's friction tilts the force off the normal by up to its friction angle, about 29
    degrees on the vase); None without a policy."""
    try:
        decoder = diagram.GetSubsystemByName(f"{arm.config.name}_decoder")
    except RuntimeError:
        return None
    d_ctx = decoder.GetMyContextFromRoot(root)
    stretch = (decoder.GetInputPort("virtual_target").Eval(d_ctx)[:3]
               - decoder.GetInputPort("reference_pose").Eval(d_ctx)[:3])
    k = float(decoder.GetInputPort("stiffness_k").Eval(d_ctx)[0])
    force = arm.sensor.GetOutputPort("wrench_world").Eval(arm.sensor.GetMyContextFromRoot(root))
    norms = np.linalg.norm(stretch) * np.linalg.norm(force[:3])
    angle = np.degrees(np.arccos(min(1.0, abs(stretch @ force[:3]) / norms))) if norms else 0.0
    return k, float(np.linalg.norm(stretch)), float(angle)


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
    parser.add_argument("--scenario_text", default="{}",
                        help="YAML applied on top of the trial's scenario")
    args = parser.parse_args()
    path = None if args.policy == "teacher" else policy_file(args.policy, "wipe")
    policy = None if path is None else load_trained_policy(path, "wipe")
    scenario = trial_scenario(Trial("wipe", args.policy, str(path or "teacher"), args.scenario,
                                    args.seed, args.duration))
    scenario.wipe.return_stroke_offset = args.return_offset
    scenario = apply_scenario_text(scenario, args.scenario_text)
    with tempfile.TemporaryDirectory() as workdir:
        builder = DiagramBuilder()
        episode = build_wipe_episode(builder, scenario, Path(workdir), policy=policy)
        arm = episode.station.arms[0]
        tcp = builder.GetSubsystemByName(f"{arm.config.name}_tcp_pose")
        pose_log = LogVectorOutput(tcp.get_output_port(), builder, publish_period=PERIOD)
        force_log = LogVectorOutput(arm.sensor.GetOutputPort("wrench_world"), builder,
                                    publish_period=PERIOD)
        holder_force_log = LogVectorOutput(
            episode.station.arms[1].sensor.GetOutputPort("wrench_world"), builder,
            publish_period=PERIOD)
        diagram = builder.Build()
        # As the trial is run: its monitor removes the wiped cells from the cameras' view (the
        # policy sees the mark it left) and ends the episode once its outcome is settled.
        simulator = episode_simulator(scenario, diagram, episode)
        context = simulator.get_mutable_context()
        instants = []
        step_s = args.every if args.every > 0 else args.duration
        for t in np.arange(step_s, args.duration + 1e-9, step_s):
            ended = advance_to(simulator, float(t))
            instants.append((context.get_time(), vase_yaw_and_tilt(episode, context),
                             [commanded_spring(diagram, context, a)
                              for a in episode.station.arms]))
            if ended:
                break
        else:
            advance_to(simulator, args.duration)  # the rest of a duration not a multiple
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
            holder = np.linalg.norm(holder_force_log.FindLog(context).data()[:3], axis=0)
            for t, (yaw, tilt), springs in instants:
                i = min(int(np.searchsorted(times, t - 1e-9)), len(times) - 1)
                window = (times > t - args.every - 1e-9) & (times <= t + 1e-9)
                z = float(np.clip(p_V[i, 2], 0.0, scene.shape.height))
                gap = np.hypot(p_V[i, 0], p_V[i, 1]) - float(scene.shape.radius(z))
                line = (f"t {t:5.2f} s: tool centre {p_V[i, 2] * 100:5.1f} cm up, angle "
                        f"{np.arctan2(p_V[i, 1], p_V[i, 0]):5.2f} rad, {gap * 100:5.1f} cm "
                        f"outside the surface; vase yaw {yaw:5.1f}, tilt {tilt:4.1f} deg; peak "
                        f"force {force[window].max(initial=0.0):4.1f} / "
                        f"{holder[window].max(initial=0.0):4.1f} N")
                if springs[0] is not None:
                    (k0, s0, a0), (k1, s1, a1) = springs
                    line += (f"; k {k0:4.0f} / {k1:4.0f} N/m, stretch {s0 * 1000:4.1f} / "
                             f"{s1 * 1000:4.1f} mm, force off it {a0:3.0f} / {a1:3.0f} deg")
                print(line)
        summary = episode.summarize(context)
        if episode.push is not None:  # when the perturbation's push began (None: never)
            start = float(episode.push.GetOutputPort("push_time").Eval(
                episode.push.GetMyContextFromRoot(context))[0])
            summary["push_time_s"] = start if start >= 0.0 else None
        print(json.dumps({k: summary.get(k) for k in ("success", "failure", "wipes",
                                                      "initial_mark_cm2", "remaining_mark_cm2",
                                                      "vase_turn_deg", "push_time_s")
                          if k in summary}))


if __name__ == "__main__":
    main()
