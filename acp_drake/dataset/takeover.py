"""Where a flipping policy loses the item: the state from which the teacher takes over.

A policy that has lost the item keeps planning a compliant push (a virtual target a few mm ahead
of the finger) on nothing, and rides the pivot's arc over the item until the trial is stuck
(README "Item flipping"). Demonstrations hardly hold such states: the teacher rarely loses the
item. `collect --takeover-from POLICY` rolls the policy out on each attempt's scene, stops it
the first time it has pushed compliantly on nothing for LOST_TIME, and records a teacher
demonstration that starts from that state (flip.takeover): DAgger's on-policy states with the
expert's actions, as a person would take over the handle.
"""

from __future__ import annotations

import copy
import dataclasses as dc
from pathlib import Path

import numpy as np
from pydrake.systems.framework import DiagramBuilder

from acp_drake.config import FlipTakeoverConfig, Scenario
from acp_drake.dataset.handover import roll_out_until
from acp_drake.errors import UserError
from acp_drake.policy.shipped import policy_file
from acp_drake.run import load_trained_policy
from acp_drake.station.poses import transform_pose
from acp_drake.tasks.flip_episode import build_flip_episode

WATCH_PERIOD = 0.02  # the watch reads the sensor and the plan at 50 Hz [s]
TOUCH_N = 1.0  # the finger has touched the item once the sensor has read this much [N]
SOFT_K = 1000.0  # a plan whose smallest stiffness is below this is a compliant push [N/m]
LOST_N = 0.5  # ... on nothing while the sensor reads less than this [N]
# ... for this long without a break: the policy has lost the item. The flipping ACP's stuck
# trials did so for 1.3-3.4 s, its successes for at most 0.04 s (bench/flip_trace.py).
LOST_TIME = 0.2


@dc.dataclass
class LostContactWatch:
    """Says when a policy has lost the item: after a first touch, compliant plans under LOST_N
    of sensed force for LOST_TIME without a break."""

    touched: bool = False
    lost_since: float | None = None

    def update(self, t: float, force_n: float, k_min: float) -> bool:
        """Feed one sample (time [s], sensed force [N], the plan's smallest stiffness [N/m]);
        True once the item is lost."""
        self.touched |= force_n >= TOUCH_N
        if not (self.touched and k_min < SOFT_K and force_n < LOST_N):
            self.lost_since = None
            return False
        if self.lost_since is None:
            self.lost_since = t
        return t - self.lost_since >= LOST_TIME - 1e-9


def policy_scenario(teacher: Scenario, policy: str) -> Scenario:
    """The attempt's scenario (the same scene and seed) driven by `policy` instead."""
    scenario = copy.deepcopy(teacher)
    scenario.policy = policy
    return scenario.validate()


def find_takeover(scenario: Scenario, workdir: Path) -> FlipTakeoverConfig | None:
    """Roll out the flipping policy of `scenario` as `run` does and return the poses where it
    first lost the item (LostContactWatch), or None if it never did before its outcome settled
    or its time ran out."""
    if scenario.task != "flip":
        raise UserError("--takeover-from takes over flipping policies only")
    policy = load_trained_policy(policy_file(scenario.policy, "flip"), "flip")
    builder = DiagramBuilder()
    episode = build_flip_episode(builder, scenario, workdir, policy=policy)
    arm = episode.station.arms[0]
    decoder = builder.GetSubsystemByName(f"{arm.config.name}_decoder")
    tcp = builder.GetSubsystemByName(f"{arm.config.name}_tcp_pose")
    diagram = builder.Build()
    watch = LostContactWatch()

    def lost(root) -> bool:
        force = arm.sensor.GetOutputPort("wrench_world").Eval(
            arm.sensor.GetMyContextFromRoot(root))[:3]
        k = decoder.GetOutputPort("stiffness").Eval(decoder.GetMyContextFromRoot(root))
        k_min = float(np.linalg.eigvalsh(np.reshape(k[:9], (3, 3)))[0])
        return watch.update(root.get_time(), float(np.linalg.norm(force)), k_min)

    context = roll_out_until(scenario, diagram, episode, lost, WATCH_PERIOD)
    if context is None:
        return None
    plant = episode.station.plant
    plant_context = plant.GetMyContextFromRoot(context)
    tool = tcp.get_output_port().Eval(tcp.GetMyContextFromRoot(context))
    return FlipTakeoverConfig(
        time=float(context.get_time()), tool_pose=[float(v) for v in tool[:7]],
        item_pose=transform_pose(plant.EvalBodyPoseInWorld(plant_context, episode.item_body)),
        fixture_pose=transform_pose(plant.EvalBodyPoseInWorld(plant_context,
                                                              episode.fixture_body)),
        arm_q=[float(v) for v in plant.GetPositions(plant_context, episode.station.arms[0].model)])
