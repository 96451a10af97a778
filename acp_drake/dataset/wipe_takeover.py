"""Where a wiping policy goes wrong: the state from which the teacher takes over.

The shipped wiping ACP's failures are mostly one stroke that leaves part of the mark, after
which it goes home; ACPs trained on the teacher's own recovery demonstrations also stopped
short of the vase and never touched it (README "Vase wiping"). The teacher's demonstrations
hardly hold either state: it cleans its mark in one stroke in 196 of 200. `collect --task wipe
--takeover-from POLICY` rolls the policy out on each attempt's scene, stops it the first time
its sponge has come off the vase with mark left (after a counted wipe) or when it has not
touched the vase by NO_TOUCH_TIME, and records a teacher demonstration that starts from that
state (wipe.takeover): DAgger's on-policy states with the expert's actions, as a person would
take over the handles.
"""

from __future__ import annotations

import dataclasses as dc
from pathlib import Path

import numpy as np
from pydrake.systems.framework import DiagramBuilder

from acp_drake.config import Scenario, WipeTakeoverConfig
from acp_drake.dataset.handover import roll_out_until
from acp_drake.errors import UserError
from acp_drake.policy.shipped import policy_file
from acp_drake.run import load_trained_policy
from acp_drake.station.poses import transform_pose
from acp_drake.tasks.vase import is_clean_enough
from acp_drake.tasks.wipe_episode import HOLDER, WIPER, build_wipe_episode

WATCH_PERIOD = 0.1  # the watch reads the cleaner at 10 Hz, as the outcome is checked [s]
# A policy whose sponge has not touched the vase by then has stalled short of it: the
# teacher's sponge touches at a median 2.0 s (`python bench/wipe_frames.py data/wipe.zarr`
# on the shipped collection recollected), and an episode lasts 14 s.
NO_TOUCH_TIME = 5.0


@dc.dataclass
class WipeTakeoverWatch:
    """Says when the teacher takes a wiping policy over, and why: `mark_left` once a wipe has
    been counted (the sponge off the vase) and the mark is not clean enough, `no_touch` once
    NO_TOUCH_TIME has passed without the sponge ever on the vase."""

    touched: bool = False

    def update(self, t: float, wipes: int, in_contact: bool, clean: bool) -> str | None:
        """Feed one look (time [s], counted wipes, sponge on the vase, mark clean enough);
        the reason once the teacher should take over, else None."""
        self.touched |= in_contact or wipes > 0
        if wipes > 0 and not in_contact and not clean:
            return "mark_left"
        if not self.touched and t >= NO_TOUCH_TIME - 1e-9:
            return "no_touch"
        return None


def find_wipe_takeover(scenario: Scenario, workdir: Path) -> WipeTakeoverConfig | None:
    """Roll out the wiping policy of `scenario` as `run` does and return the state where the
    teacher takes over (WipeTakeoverWatch), or None if the outcome settled first (a clean
    mark, a tripped force limit) or the time ran out."""
    if scenario.task != "wipe":
        raise UserError("find_wipe_takeover takes over wiping policies only")
    policy = load_trained_policy(policy_file(scenario.policy, "wipe"), "wipe")
    builder = DiagramBuilder()
    episode = build_wipe_episode(builder, scenario, workdir, policy=policy)
    tcps = [builder.GetSubsystemByName(f"{arm.config.name}_tcp_pose")
            for arm in episode.station.arms]
    diagram = builder.Build()
    watch = WipeTakeoverWatch()
    reason: list[str | None] = [None]

    def handover(root) -> bool:
        grid, wipes, in_contact = episode.cleaning(root)
        reason[0] = watch.update(root.get_time(), wipes, in_contact, is_clean_enough(grid))
        return reason[0] is not None

    context = roll_out_until(scenario, diagram, episode, handover, WATCH_PERIOD)
    if context is None:
        return None
    plant = episode.station.plant
    poses = [tcp.get_output_port().Eval(tcp.GetMyContextFromRoot(context))[:7] for tcp in tcps]
    plant_context = plant.GetMyContextFromRoot(context)
    joints = [plant.GetPositions(plant_context, arm.model) for arm in episode.station.arms]
    dirty = episode.cleaner.dirty_grid(episode.cleaner.GetMyContextFromRoot(context))
    return WipeTakeoverConfig(
        time=float(context.get_time()), reason=reason[0],
        wiper_pose=[float(v) for v in poses[WIPER]],
        holder_pose=[float(v) for v in poses[HOLDER]],
        vase_pose=transform_pose(plant.EvalBodyPoseInWorld(plant_context, episode.vase_body)),
        wiper_q=[float(v) for v in joints[WIPER]],
        holder_q=[float(v) for v in joints[HOLDER]],
        dirty_cells=[int(c) for c in np.flatnonzero(dirty)])
