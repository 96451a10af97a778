"""Shared builders for the station tests."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource, ConstantVectorSource

from acp_drake.config import DIAGRAMS_DIR, Scenario, load_scenario
from acp_drake.station.models import tool_model_name
from acp_drake.station.station import Station, add_station


def quiet_scenario(name: str = "wipe.yaml", text: str = "{}") -> Scenario:
    """A scenario from diagrams/ with the sensor's bias and noise switched off."""
    scenario = load_scenario(filename=DIAGRAMS_DIR / name, scenario_text=text)
    for arm in scenario.arms:
        arm.sensor.bias = [0.0] * 6
        arm.sensor.noise_std = [0.0] * 6
    return scenario


def build_holding_station(scenario: Scenario, *, push_W: np.ndarray | None = None,
                          stiffness: float = 5000.0):
    """Every arm holds its initial pose with stiffness `stiffness`; optionally a constant
    world-frame force `push_W` acts on arm 0's tool at its TCP. Returns (simulator, station)."""
    builder = DiagramBuilder()
    station: Station = add_station(builder, scenario)
    for arm in station.arms:
        pose0 = np.concatenate([arm.X_WT0.translation(),
                                arm.X_WT0.rotation().ToQuaternion().wxyz()])
        target = builder.AddSystem(ConstantVectorSource(pose0))
        K = builder.AddSystem(ConstantVectorSource((stiffness * np.eye(3)).ravel()))
        builder.Connect(target.get_output_port(), arm.admittance.GetInputPort("target_pose"))
        builder.Connect(K.get_output_port(), arm.admittance.GetInputPort("stiffness"))
    if push_W is not None:
        plant = station.plant
        arm = station.arms[0]
        tool_body = plant.get_body(plant.GetBodyIndices(plant.GetModelInstanceByName(
            tool_model_name(arm.config)))[0])
        tcp_in_body = plant.GetFrameByName("tcp", tool_body.model_instance()) \
            .GetFixedPoseInBodyFrame().translation()
        force = ExternallyAppliedSpatialForce()
        force.body_index = tool_body.index()
        force.p_BoBq_B = tcp_in_body
        force.F_Bq_W = SpatialForce(np.zeros(3), np.asarray(push_W, dtype=float))
        source = builder.AddSystem(ConstantValueSource(AbstractValue.Make([force])))
        builder.Connect(source.get_output_port(), plant.get_applied_spatial_force_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.Initialize()
    return simulator, station


@pytest.fixture(scope="session")
def wipe_scenario() -> Scenario:
    return quiet_scenario()


@pytest.fixture
def one_torch_thread():
    """One torch intra-op thread and a fixed seed: the test machine's cores are shared, and
    spinning threads stall. Policy test modules use it for every test (pytestmark)."""
    import torch  # only the policy tests pay for the import

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    yield
    torch.set_num_threads(threads)
