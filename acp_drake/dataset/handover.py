"""Rolls a policy episode out as `run` does until a watch hands it over to the teacher.

Shared by the recovery collections of both tasks (acp_drake.dataset.takeover for flipping,
acp_drake.dataset.wipe_takeover for wiping): the episode's own monitor still ends it when its
outcome settles; `look` is called every `period` of simulated time and ends it by returning
True.
"""

from __future__ import annotations

from collections.abc import Callable

from pydrake.common import RandomGenerator
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import Context, Diagram, EventStatus

from acp_drake.config import Scenario
from acp_drake.run import advance_in_steps


def roll_out_until(scenario: Scenario, diagram: Diagram, episode,
                   look: Callable[[Context], bool], period: float) -> Context | None:
    """Simulate `diagram` (a policy episode of `scenario`) from its seeded random context and
    return the root context where `look` first returned True, or None if the outcome settled
    or the time ran out first."""
    simulator = Simulator(diagram)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    next_look = [0.0]
    handed_over = [False]

    def monitor(root: Context) -> EventStatus:
        if episode.monitor(root):
            return EventStatus.ReachedTermination(diagram, "the outcome is settled")
        if root.get_time() >= next_look[0]:
            next_look[0] = root.get_time() + period
            if look(root):
                handed_over[0] = True
                return EventStatus.ReachedTermination(diagram, "the teacher takes over")
        return EventStatus.Succeeded()

    simulator.set_monitor(monitor)
    context = simulator.get_mutable_context()
    diagram.SetRandomContext(context, RandomGenerator(scenario.random_seed))
    simulator.Initialize()
    advance_in_steps(simulator, scenario.simulation_duration)
    return context if handed_over[0] else None
