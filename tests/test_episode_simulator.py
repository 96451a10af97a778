"""The one way episodes are simulated: seeded, monitored, ended by the monitor or a watch."""

from __future__ import annotations

import numpy as np
from pydrake.common import RandomDistribution
from pydrake.systems.analysis import SimulatorStatus
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, RandomSource

from acp_drake.config import Scenario
from acp_drake.tasks.episode_simulator import advance_in_steps, episode_simulator


class CountingEpisode:
    """An episode whose monitor records every call and settles its outcome at `settle_at`."""

    def __init__(self, settle_at: float):
        self.settle_at, self.calls = settle_at, []

    def monitor(self, root) -> bool:
        self.calls.append(root.get_time())
        return root.get_time() >= self.settle_at - 1e-9


def noise_diagram():
    """A diagram whose only state is a random source's (drawn from the context's seed)."""
    builder = DiagramBuilder()
    noise = builder.AddSystem(RandomSource(RandomDistribution.kUniform, 1,
                                           sampling_interval_sec=0.01))
    log = LogVectorOutput(noise.get_output_port(), builder, publish_period=0.01)
    return builder.Build(), log


def noise_samples(seed: int, duration: float = 0.2) -> np.ndarray:
    diagram, log = noise_diagram()
    scenario = Scenario(random_seed=seed)
    simulator = episode_simulator(scenario, diagram)
    advance_in_steps(simulator, duration)
    return log.FindLog(simulator.get_context()).data().ravel()


def test_the_scenarios_seed_sets_the_random_context():
    assert np.array_equal(noise_samples(7), noise_samples(7))
    assert not np.array_equal(noise_samples(7), noise_samples(8))


def test_the_episodes_monitor_runs_every_step_and_ends_the_episode_once_settled():
    diagram, _ = noise_diagram()
    episode = CountingEpisode(settle_at=0.35)
    simulator = episode_simulator(Scenario(), diagram, episode)
    assert advance_in_steps(simulator, 1.0)
    assert abs(simulator.get_context().get_time() - 0.35) < 1e-6
    assert len(episode.calls) >= 35  # after each of the source's 100 Hz updates at least


def test_a_watch_ends_the_episode_with_its_reason_and_none_goes_to_the_end():
    diagram, _ = noise_diagram()
    seen = []

    def watch(root) -> str | None:
        seen.append(root.get_time())
        return "handed over" if root.get_time() >= 0.2 - 1e-9 else None

    simulator = episode_simulator(Scenario(), diagram, CountingEpisode(settle_at=10.0),
                                  watch=watch)
    status = simulator.AdvanceTo(1.0)
    assert status.reason() == SimulatorStatus.ReturnReason.kReachedTerminationCondition
    assert status.message() == "handed over"
    assert abs(simulator.get_context().get_time() - 0.2) < 1e-6 and seen

    simulator = episode_simulator(Scenario(), noise_diagram()[0])
    assert not advance_in_steps(simulator, 0.5)
    assert abs(simulator.get_context().get_time() - 0.5) < 1e-9
