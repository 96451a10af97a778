"""Why the teacher fails from a wiping takeover: the handed-over state, then its episode.

    python bench/wipe_takeover_trace.py SEED [--policy acp] [--scenario_text TEXT] [--every S]

Rolls `--policy` out on training scene SEED as `collect --task wipe --takeover-from` does and,
where the teacher takes over, prints the handover (time, reason), how far the vase had turned,
the mark left's angles on the vase against the side facing the wiping arm's home (the teacher
wipes within MAX_FACING_ANGLE of it), and the wiping arm's joints beside the inverse-kinematics
solution from its tool pose. Then it runs the teacher's episode from that state and prints,
every S seconds, the wiping hand's plan phase, the tool centre, the sensed force and the joints,
and last the episode's outcome. `--scenario_text` is the collection's (default: the shipped
wiping collection's).
"""

from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path

import numpy as np

from acp_drake.cli import exit_on_user_error
from acp_drake.dataset.collect import CollectParams
from acp_drake.dataset.takeover import policy_scenario
from acp_drake.dataset.wipe_takeover import find_wipe_takeover
from acp_drake.run import build_teacher_diagram
from acp_drake.station.poses import pose_transform
from acp_drake.station.station import make_controller_plant, solve_initial_configuration
from acp_drake.tasks.episode_simulator import advance_to, episode_simulator
from acp_drake.tasks.wipe import draw_scene
from acp_drake.tasks.wipe_episode import WIPER, tool_start_poses
from acp_drake.tasks.wipe_teacher import MAX_FACING_ANGLE, WipePlan

SHIPPED_COLLECTION = ("{wipe: {calm_hold_touch: true, hold_touch_slow_zone: 0.0, "
                      "hold_touch_lead: 0.03, camera: {mount: [0.0, 0.06, 0.04, -0.64, 0.0, "
                      "3.1416]}}}")
PHASES = {WipePlan.WAIT: "wait", WipePlan.APPROACH: "approach", WipePlan.TOUCH: "touch",
          WipePlan.STROKE: "stroke", WipePlan.LIFT: "lift", WipePlan.DONE: "done",
          WipePlan.RETURN: "return"}


def facing_angle(X_WV, home: np.ndarray) -> float:
    """The vase angle [rad] (vase frame) of the side facing `home`."""
    d = X_WV.inverse() @ home
    return math.atan2(d[1], d[0])


def wrapped_deg(a: float) -> float:
    return math.degrees(math.remainder(a, 2.0 * math.pi))


@exit_on_user_error
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("seed", type=int)
    parser.add_argument("--policy", default="acp")
    parser.add_argument("--scenario_text", default=SHIPPED_COLLECTION)
    parser.add_argument("--every", type=float, default=0.5)
    args = parser.parse_args()
    params = CollectParams(task="wipe", seed=args.seed, scenario_text=args.scenario_text,
                           takeover_from=args.policy)
    scenario = params.scenario_for(0)
    with tempfile.TemporaryDirectory(prefix="acp_drake_") as workdir:
        takeover = find_wipe_takeover(policy_scenario(scenario, args.policy), Path(workdir))
        if takeover is None:
            print(f"seed {args.seed}: no takeover (the policy cleaned the mark, tripped or ran "
                  "out of time)")
            return
        scenario.wipe.takeover = takeover
        diagram, episode = build_teacher_diagram(scenario.validate(), Path(workdir))
        scene, arms = episode.scene, episode.station.arms
        X_WV0 = pose_transform(takeover.vase_pose)
        # The teacher's home is the seed's start pose, placed from the vase as it was drawn.
        drawn = draw_scene(scenario.wipe, np.random.default_rng(scenario.random_seed))
        home = tool_start_poses(drawn)[WIPER].translation()
        print(f"seed {args.seed}: taken over at {takeover.time:.2f} s ({takeover.reason}), "
              f"{len(takeover.dirty_cells)} cells left")
        turn = (drawn.X_WV.rotation().inverse() @ X_WV0.rotation()).ToAngleAxis().angle()
        print(f"the vase had turned {math.degrees(turn):.1f} deg from where it stood")
        grid = scene.mark
        left = np.flatnonzero(grid.dirty.any(axis=0))
        facing = facing_angle(X_WV0, home)
        off = [wrapped_deg(grid.theta[c] - facing) for c in left]
        print(f"mark left at {min(off):.0f} to {max(off):.0f} deg from the side facing the "
              f"wiping arm (the teacher wipes within {math.degrees(MAX_FACING_ANGLE):.0f})")
        arm = arms[WIPER].config
        q_ik = solve_initial_configuration(make_controller_plant(scenario, arm), arm,
                                           pose_transform(takeover.wiper_pose))
        print(f"wiping arm joints {np.round(takeover.wiper_q, 2)}, IK from its tool pose "
              f"{np.round(q_ik, 2)}")

        simulator = episode_simulator(scenario, diagram, episode)  # as `collect` runs it
        context = simulator.get_mutable_context()
        hand = diagram.GetSubsystemByName(f"{arm.name}_teacher_hand")
        tcp = diagram.GetSubsystemByName(f"{arm.name}_tcp_pose")
        plant, sensor = episode.station.plant, arms[WIPER].sensor
        t, ended = 0.0, False
        while t < scenario.simulation_duration and not ended:
            t = min(t + args.every, scenario.simulation_duration)
            ended = advance_to(simulator, t)
            t = context.get_time()
            phase = hand.GetOutputPort("plan_state").Eval(hand.GetMyContextFromRoot(context))[0]
            p = tcp.get_output_port().Eval(tcp.GetMyContextFromRoot(context))[:3]
            force = sensor.GetOutputPort("wrench_world").Eval(
                sensor.GetMyContextFromRoot(context))[:3]
            q = plant.GetPositions(plant.GetMyContextFromRoot(context), arms[WIPER].model)
            print(f"t {t:5.2f} s  {PHASES[int(phase)]:8s}  tool {np.round(p, 3)}  "
                  f"|F| {np.linalg.norm(force):4.1f} N  joints {np.round(q, 2)}")
        summary = episode.summarize(context)
        print(f"outcome: success {summary['success']}, failure {summary['failure']}, "
              f"wipes {summary['wipes']}")


if __name__ == "__main__":
    main()
