"""The Simulator of a task episode, set up the one way every episode is run.

`run`, `evaluate`, `collect`, the takeover collections and the benches that trace a trial all
simulate their episode diagrams through `episode_simulator` and `advance_in_steps`, so that a
trace replays its trial. The episode's monitor is part of the trial, not only its end: it
removes the wiped mark cells from what the wrist cameras render (a policy sees the mark it left)
and samples the flipped item's turn for the drop and stuck rules.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

from pydrake.common import RandomGenerator
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorStatus
from pydrake.systems.framework import Context, Diagram, EventStatus

from acp_drake.config import Scenario

STEP = 0.1  # AdvanceTo's pieces of an episode [s]


class MonitoredEpisode(Protocol):
    """A task episode (WipeEpisode, FlipEpisode): its monitor, called after every step, says
    when its outcome is settled."""

    def monitor(self, root: Context) -> bool: ...


def episode_simulator(scenario: Scenario, diagram: Diagram,
                      episode: MonitoredEpisode | None = None, *,
                      watch: Callable[[Context], str | None] | None = None) -> Simulator:
    """An initialised Simulator of `diagram` (of `scenario`): the scenario's SimulatorConfig,
    the context seeded from scenario.random_seed and, for a task episode, the episode's monitor
    called after every step, ending the simulation once the episode says its outcome is
    settled. `watch`, called after it, ends the simulation too by returning a reason (a
    takeover's handover)."""
    simulator = Simulator(diagram)
    ApplySimulatorConfig(scenario.simulator_config, simulator)

    def monitor(root: Context) -> EventStatus:
        if episode is not None and episode.monitor(root):
            return EventStatus.ReachedTermination(diagram, "the episode's outcome is settled")
        reason = None if watch is None else watch(root)
        if reason is not None:
            return EventStatus.ReachedTermination(diagram, reason)
        return EventStatus.Succeeded()

    if episode is not None or watch is not None:
        simulator.set_monitor(monitor)
    context = simulator.get_mutable_context()
    diagram.SetRandomContext(context, RandomGenerator(scenario.random_seed))
    simulator.Initialize()
    return simulator


def advance_in_steps(simulator: Simulator, duration: float,
                     on_step: Callable[[], object] | None = None) -> bool:
    """AdvanceTo `duration` in STEP-long pieces (calling `on_step` after each), as every
    episode of `run`, `evaluate` and the takeover rollouts is taken; stop early when a monitor
    ends the episode. True if it did."""
    steps = max(1, round(duration / STEP))
    for k in range(1, steps + 1):
        ended = advance_to(simulator, duration * k / steps)
        if on_step is not None:
            on_step()
        if ended:
            return True
    return False


def advance_to(simulator: Simulator, time: float) -> bool:
    """simulator.AdvanceTo(time); True if a monitor ended the episode on the way."""
    status = simulator.AdvanceTo(time)
    return status.reason() == SimulatorStatus.ReturnReason.kReachedTerminationCondition
