"""The station's diagrams build, run real contact, and show in a live Meshcat."""

from __future__ import annotations

import urllib.request

import numpy as np
import pytest
from pydrake.geometry import Meshcat

from acp_drake.config import DIAGRAMS_DIR, load_scenario
from acp_drake.run import build_diagram, run
from tests.conftest import build_holding_station, quiet_scenario


@pytest.mark.parametrize("name, n_arms", [("wipe.yaml", 1), ("flip.yaml", 1),
                                          ("wipe_bimanual.yaml", 2)])
def test_diagrams_build(name, n_arms):
    scenario = load_scenario(filename=DIAGRAMS_DIR / name)
    diagram, station = build_diagram(scenario)
    assert len(station.arms) == n_arms
    names = {diagram.GetSystems()[i].get_name() for i in range(len(diagram.GetSystems()))}
    for arm in station.arms:
        for stage in ("ft_sensor", "admittance", "cartesian_to_joint", "gravity_compensation",
                      "decoder"):
            assert f"{arm.config.name}_{stage}" in names
    # Position control through the plant's own PD: every arm actuator has gains.
    plant = station.plant
    for arm in station.arms:
        for index in plant.GetJointActuatorIndices(arm.model):
            assert plant.get_joint_actuator(index).has_controller()


def test_meshcat_answers_http_200_on_localhost():
    meshcat = Meshcat()
    scenario = load_scenario(filename=DIAGRAMS_DIR / "wipe.yaml",
                             scenario_text="{simulation_duration: 0.05}")
    run(scenario=scenario, meshcat=meshcat, progress=False)
    url = meshcat.web_url()
    assert url.startswith("http://localhost:")
    with urllib.request.urlopen(url, timeout=10) as response:
        assert response.status == 200
        assert b"meshcat" in response.read().lower()
    assert meshcat.HasPath("/compliance/ur5e/ellipsoid")
    assert meshcat.HasPath("/drake/illustration")


def test_arm_holds_its_pose_in_free_space(wipe_scenario):
    simulator, station = build_holding_station(wipe_scenario)
    simulator.AdvanceTo(1.0)
    arm = station.arms[0]
    plant = station.plant
    ctx = plant.GetMyContextFromRoot(simulator.get_context())
    tcp = plant.GetFrameByName("tcp", plant.GetModelInstanceByName("ur5e_sponge_tool"))
    X = tcp.CalcPoseInWorld(ctx)
    assert np.linalg.norm(X.translation() - arm.X_WT0.translation()) < 1e-3
    assert X.rotation().inverse().multiply(arm.X_WT0.rotation()).ToAngleAxis().angle() < 1e-2


def test_scripted_wipe_presses_with_the_commanded_force():
    scenario = quiet_scenario(text="{simulation_duration: 6.0}")
    summary = run(scenario=scenario, progress=False)
    assert not summary["force_limit_tripped"]
    # 8 N commanded through a 500 N/m virtual spring; the sponge gives a little, so the
    # steady force is a little lower. The peak stays far below the protective stop.
    assert 5.0 < summary["peak_force_N"] < 12.0
    assert summary["sim_time_s"] == pytest.approx(6.0)


def test_same_seed_same_episode_other_seed_other_start():
    a = run(scenario=load_scenario(filename=DIAGRAMS_DIR / "wipe.yaml",
                                   scenario_text="{simulation_duration: 2.5}"), progress=False)
    b = run(scenario=load_scenario(filename=DIAGRAMS_DIR / "wipe.yaml",
                                   scenario_text="{simulation_duration: 2.5}"), progress=False)
    c = run(scenario=load_scenario(filename=DIAGRAMS_DIR / "wipe.yaml",
                                   scenario_text="{simulation_duration: 2.5, random_seed: 7}"),
            progress=False)
    assert a["peak_force_N"] == b["peak_force_N"]
    assert a["peak_force_N"] != c["peak_force_N"]


def test_an_arm_starts_at_given_joints_even_where_ik_would_pick_another_branch():
    import dataclasses as dc

    from pydrake.math import RigidTransform
    from pydrake.systems.framework import DiagramBuilder

    from acp_drake.errors import UserError
    from acp_drake.station.station import (
        add_station,
        make_controller_plant,
        solve_initial_configuration,
        tool_pose_at,
    )

    scenario = load_scenario(filename=DIAGRAMS_DIR / "wipe.yaml")
    arm = scenario.arms[0]
    home = np.asarray(arm.home_q, dtype=float)
    controller_plant = make_controller_plant(scenario, arm)
    # Another branch to the home pose's tool pose: IK started from the wrist turned round.
    guess = home + [0.0, 0.0, 0.0, np.pi, -2.0 * home[4], np.pi]
    other = solve_initial_configuration(controller_plant, dc.replace(arm, home_q=list(guess)),
                                        tool_pose_at(controller_plant, home))
    assert np.abs(other - home).max() > 0.5
    X_WT = tool_pose_at(controller_plant, other)
    by_ik = add_station(DiagramBuilder(), scenario, initial_tool_poses=[X_WT]).arms[0]
    np.testing.assert_allclose(by_ik.q0, home, atol=0.02)  # IK picks the branch near home_q
    station = add_station(DiagramBuilder(), scenario, initial_tool_poses=[X_WT],
                          initial_joint_positions=[other])
    np.testing.assert_array_equal(station.arms[0].q0, other)
    context = station.plant.CreateDefaultContext()
    np.testing.assert_array_equal(station.plant.GetPositions(context, station.arms[0].model),
                                  other)
    off = RigidTransform(X_WT.rotation(), X_WT.translation() + [0.01, 0.0, 0.0])
    with pytest.raises(UserError, match="put the tool 10.0 mm and 0.0 deg from"):
        add_station(DiagramBuilder(), scenario, initial_tool_poses=[off],
                    initial_joint_positions=[other])
