"""Rolls a policy episode out as `run` does until a watch hands it over to the teacher.

Shared by the recovery collections of both tasks (acp_drake.dataset.takeover for flipping,
acp_drake.dataset.wipe_takeover for wiping): the episode's own monitor still ends it when its
outcome settles; `look` is called every `period` of simulated time and ends it by returning
True.
"""

from __future__ import annotations

from collections.abc import Callable

from pydrake.systems.framework import Context, Diagram

from acp_drake.config import Scenario
from acp_drake.tasks.episode_simulator import advance_in_steps, episode_simulator


def roll_out_until(scenario: Scenario, diagram: Diagram, episode,
                   look: Callable[[Context], bool], period: float) -> Context | None:
    """Simulate `diagram` (a policy episode of `scenario`) from its seeded random context and
    return the root context where `look` first returned True, or None if the outcome settled
    or the time ran out first."""
    next_look = [0.0]
    handed_over = [False]

    def watch(root: Context) -> str | None:
        if root.get_time() >= next_look[0]:
            next_look[0] = root.get_time() + period
            if look(root):
                handed_over[0] = True
                return "the teacher takes over"
        return None

    simulator = episode_simulator(scenario, diagram, episode, watch=watch)
    advance_in_steps(simulator, scenario.simulation_duration)
    return simulator.get_mutable_context() if handed_over[0] else None
