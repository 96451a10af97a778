"""The vase-wiping task: teacher hand law, perturbation, wrist camera and a teacher episode."""

from __future__ import annotations

import math
import tempfile
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import ContactResults
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.analysis import Simulator

from acp_drake.config import DIAGRAMS_DIR, apply_scenario_text, load_scenario
from acp_drake.control.hand import HandTarget, hand_wrench
from acp_drake.dataset.layout import DEFAULT_CAMERA_MOUNT
from acp_drake.errors import UserError
from acp_drake.run import build_teacher_diagram, run
from acp_drake.station.cameras import camera_mount_pose
from acp_drake.systems.object_push import ObjectPush
from acp_drake.tasks.episode_simulator import advance_to, episode_simulator
from acp_drake.tasks.vase import VaseShape, make_grid
from acp_drake.tasks.wipe import draw_push_force, draw_scene, push_bearing_deg
from acp_drake.tasks.wipe_teacher import (
    APPROACH_LEAD,
    CLEAN_HALF_BAND,
    MAX_FACING_ANGLE,
    SPONGE_HALF_WIDTH,
    STANDOFF,
    STROKE_LEAD,
    TOUCH_LEAD,
    HoldPlan,
    VaseSurface,
    WipePlan,
    max_up_tilt,
    tool_rotation_facing,
    untipping_press_force,
)


def test_hand_is_soft_along_the_normal_and_stiff_across():
    target = HandTarget(position=np.zeros(3), rotation=np.eye(3),
                        normal=np.array([0.0, 0.0, -1.0]), normal_force=5.0, stiffness=400.0,
                        stiffness_normal=40.0, damping=0.0)
    along = hand_wrench(target, np.array([0.0, 0.0, 0.01]), np.eye(3), np.zeros(3), np.zeros(3))
    across = hand_wrench(target, np.array([0.01, 0.0, 0.0]), np.eye(3), np.zeros(3),
                         np.zeros(3))
    np.testing.assert_allclose(along[:3], [0.0, 0.0, -0.4 - 5.0])
    np.testing.assert_allclose(across[:3], [-4.0, 0.0, -5.0])
    np.testing.assert_allclose(along[3:], 0.0)


def test_object_push_starts_on_its_trigger_and_lasts_its_duration():
    push = ObjectPush(BodyIndex(3), np.array([1.0, 2.0, 0.0]), 0.25,
                      trigger=lambda t, poses, wrench, contacts: wrench[2] > 5.0, period=0.01)
    simulator = Simulator(push)
    ctx = simulator.get_mutable_context()
    push.GetInputPort("body_poses").FixValue(ctx, [RigidTransform()])
    push.GetInputPort("contact_results").FixValue(ctx, ContactResults())
    push.GetInputPort("wrench_world").FixValue(ctx, np.zeros(6))
    simulator.AdvanceTo(0.5)
    assert push.GetOutputPort("push_time").Eval(ctx)[0] == -1.0
    force = push.GetOutputPort("applied_force").Eval(ctx)[0]
    assert int(force.body_index) == 3
    np.testing.assert_allclose(force.F_Bq_W.translational(), 0.0)
    push.GetInputPort("wrench_world").FixValue(ctx, [0, 0, 6.0, 0, 0, 0])
    simulator.AdvanceTo(0.6)
    start = push.GetOutputPort("push_time").Eval(ctx)[0]
    assert 0.5 <= start <= 0.6
    np.testing.assert_allclose(push.GetOutputPort("applied_force").Eval(ctx)[0]
                               .F_Bq_W.translational(), [1.0, 2.0, 0.0])
    simulator.AdvanceTo(start + 0.3)
    np.testing.assert_allclose(push.GetOutputPort("applied_force").Eval(ctx)[0]
                               .F_Bq_W.translational(), 0.0)


def test_wrist_camera_sees_the_mark_and_sees_it_vanish_when_wiped():
    scenario = load_scenario(filename=DIAGRAMS_DIR / "wipe_bimanual.yaml", scenario_text=(
        "{policy: teacher, random_seed: 3, "  # the wiping hand held at its start, facing the mark
        "wipe: {scenario: large_mark, wiper_start_time: 1.0, camera: {size: [96, 96]}}}"))
    with tempfile.TemporaryDirectory() as workdir:
        diagram, episode = build_teacher_diagram(scenario, Path(workdir))
        simulator = Simulator(diagram)
        root = simulator.get_mutable_context()
        simulator.AdvanceTo(0.15)
        camera = episode.cameras[0]
        assert camera.color_image_output_port().Eval(
            camera.GetMyContextFromRoot(root)).data.shape == (96, 96, 4)
        sensor = camera.sensor()  # render now, at the same state, before and after
        port = sensor.color_image_output_port()
        before = port.Eval(sensor.GetMyContextFromRoot(root)).data.astype(float)
        # Wipe everything (as if the cleaner had) and remove the wiped patches.
        cleaner_ctx = episode.cleaner.GetMyMutableContextFromRoot(root)
        state = cleaner_ctx.get_mutable_discrete_state(0).get_mutable_value()
        state[:episode.scene.mark.dirty.size] = 0.0
        episode.show_wiped_cells(root)
        after = port.Eval(sensor.GetMyContextFromRoot(root)).data.astype(float)
    changed = np.any(np.abs(after - before)[..., :3] > 30.0, axis=-1)
    assert changed.sum() > 15  # the wrist camera saw the mark
    mark = np.asarray(episode.scene.mark.rgba[:3]) * 255.0
    # What vanished was the mark's colour (shaded), and the vase's light glaze shows instead.
    assert np.linalg.norm(before[changed][:, :3].mean(0) - mark) < 80.0
    assert after[changed][:, :3].mean() > 120.0


def test_the_camera_mount_places_the_wrist_camera():
    """The scenario's camera.mount is the sensor's pose on its tool: the same camera turned
    90 degrees about the tool axis (beside the sponge instead of above it) sees the scene from
    elsewhere; a mount without 6 numbers is a one-line UserError."""
    default = camera_mount_pose(DEFAULT_CAMERA_MOUNT)
    turned = RigidTransform(RotationMatrix.MakeZRotation(math.pi / 2)) @ default
    mount = [float(v) for v in (*turned.translation(), *RollPitchYaw(turned.rotation()).vector())]
    frames = []
    for X_TC, text in ((default, ""), (turned, f", mount: {mount}")):
        scenario = load_scenario(filename=DIAGRAMS_DIR / "wipe_bimanual.yaml", scenario_text=(
            "{policy: teacher, random_seed: 3, wipe: {scenario: small_mark, "
            f"camera: {{size: [48, 48]{text}}}}}}}"))
        with tempfile.TemporaryDirectory() as workdir:
            diagram, episode = build_teacher_diagram(scenario, Path(workdir))
            context = diagram.CreateDefaultContext()
            sensor = episode.cameras[0].sensor()
            assert sensor.default_X_PB().IsNearlyEqualTo(X_TC, 1e-12)
            frames.append(sensor.color_image_output_port().Eval(
                sensor.GetMyContextFromRoot(context)).data[..., :3].astype(float))
    assert np.abs(frames[0] - frames[1]).max(axis=-1).mean() > 20.0
    with pytest.raises(UserError, match=r"wipe\.camera\.mount needs 6"):
        load_scenario(filename=DIAGRAMS_DIR / "wipe_bimanual.yaml",
                      scenario_text="{wipe: {camera: {mount: [0.0, 0.0, 0.1]}}}")


@pytest.mark.parametrize("seed", [2040001, 2040000])
def test_the_push_is_the_one_drawn_after_the_scene(seed):
    scenario = load_scenario(filename=DIAGRAMS_DIR / "wipe_bimanual.yaml", scenario_text=(
        f"{{policy: teacher, random_seed: {seed}, wipe: {{scenario: perturb_after_contact, "
        "camera: {enabled: false}}}"))
    with tempfile.TemporaryDirectory() as workdir:
        _, episode = build_teacher_diagram(scenario, Path(workdir))
    rng = np.random.default_rng(seed)
    draw_scene(scenario.wipe, rng)
    force = draw_push_force(scenario.wipe, rng)
    np.testing.assert_array_equal(episode.push.force_W, force)
    assert np.linalg.norm(force) == pytest.approx(scenario.wipe.push_force)
    assert force[2] == 0.0
    bearing = push_bearing_deg(episode.scene, force)
    assert min(abs(bearing), 180.0 - abs(bearing)) <= 30.0 + 1e-9  # along or against strokes


def test_the_push_after_contact_waits_for_the_sponge_on_the_vase():
    # The teacher's fast start reads above the contact force on the wiping sensor with both
    # sponges in free air; the push once began 0.6 s after that, before either touched.
    scenario = load_scenario(filename=DIAGRAMS_DIR / "wipe_bimanual.yaml", scenario_text=(
        "{policy: teacher, random_seed: 4040005, wipe: {scenario: perturb_after_contact, "
        "camera: {enabled: false}}}"))
    on_force = scenario.wipe.contact_on_force
    with tempfile.TemporaryDirectory() as workdir:
        diagram, episode = build_teacher_diagram(scenario, Path(workdir))
        simulator = episode_simulator(scenario, diagram, episode)
        context = simulator.get_mutable_context()
        sensor = episode.station.arms[0].sensor
        first_force = first_touch = push_time = None
        for t in np.arange(0.01, 2.5, 0.01):
            advance_to(simulator, float(t))
            force = np.linalg.norm(sensor.GetOutputPort("wrench_world").Eval(
                sensor.GetMyContextFromRoot(context))[:3])
            if first_force is None and force > on_force:
                first_force = t
            if first_touch is None and episode.cleaning(context)[2]:
                first_touch = t
            push_time = episode.push.GetOutputPort("push_time").Eval(
                episode.push.GetMyContextFromRoot(context))[0]
            if push_time >= 0.0:
                break
    assert first_force is not None and first_touch is not None and push_time >= 0.0
    assert first_force + 0.6 < first_touch  # the sensor's free-air reading came well before
    # 0.6 s after the first contact (the cleaner's flag, sampled here, lags a tick or two)
    assert first_touch + 0.6 - 0.02 <= push_time <= first_touch + 0.6 + 0.05


def test_the_push_bearing_is_measured_from_the_strokes_way_across_the_mark():
    config = load_scenario(filename=DIAGRAMS_DIR / "wipe_bimanual.yaml").wipe
    scene = draw_scene(config, np.random.default_rng(5))
    theta = scene.mark.theta_centre
    R_WV = scene.X_WV.rotation().matrix()
    along = R_WV @ [-math.sin(theta), math.cos(theta), 0.0]  # increasing vase angle
    out = R_WV @ [math.cos(theta), math.sin(theta), 0.0]  # towards the wiping arm
    assert out[1] < -0.9  # the mark faces the wiping arm at -y
    for force, expected in ((along, 0.0), (out, 90.0), (-out, -90.0), (along + out, 45.0)):
        assert push_bearing_deg(scene, 12.0 * force) == pytest.approx(expected, abs=1e-9)
    assert abs(push_bearing_deg(scene, -along)) == pytest.approx(180.0, abs=1e-9)


def test_teacher_episode_engages_the_vase_and_reports_the_metrics():
    scenario = load_scenario(filename=DIAGRAMS_DIR / "wipe_bimanual.yaml", scenario_text=(
        "{policy: teacher, random_seed: 0, simulation_duration: 3.0, "
        "wipe: {scenario: small_mark, camera: {enabled: false}}}"))
    summary = run(scenario=scenario, progress=False)
    assert summary["policy"] == "teacher" and summary["scenario"] == "small_mark"
    assert summary["initial_mark_cm2"] > 0.5
    assert 0.0 <= summary["remaining_mark_cm2"] <= summary["initial_mark_cm2"]
    holder_peak = summary["peak_force_per_arm_N"][1]
    assert holder_peak > 0.5  # the holding sponge reached the vase and presses on it
    assert summary["failure"] in (None, "force_limit", "mark_left", "too_many_wipes")
    assert summary["success"] == (summary["failure"] is None)
    assert summary["vase_turn_deg"] < 5.0 and summary["vase_shift_cm"] < 1.0  # held still


def test_the_summary_measures_how_far_the_vase_turned_and_slid():
    scenario = load_scenario(filename=DIAGRAMS_DIR / "wipe_bimanual.yaml", scenario_text=(
        "{policy: teacher, random_seed: 0, wipe: {camera: {enabled: false}}}"))
    with tempfile.TemporaryDirectory() as workdir:
        diagram, episode = build_teacher_diagram(scenario, Path(workdir))
        context = diagram.CreateDefaultContext()
        plant = episode.station.plant
        plant_context = plant.GetMyMutableContextFromRoot(context)
        assert episode.vase_motion(context) == pytest.approx({"vase_turn_deg": 0.0,
                                                              "vase_shift_cm": 0.0}, abs=1e-6)
        X_0 = episode.scene.X_WV
        moved = RigidTransform(RotationMatrix.MakeZRotation(math.radians(30.0)) @ X_0.rotation(),
                               X_0.translation() + [0.03, -0.04, 0.01])
        plant.SetFreeBodyPose(plant_context, episode.vase_body, moved)
        assert episode.vase_motion(context) == pytest.approx({"vase_turn_deg": 30.0,
                                                              "vase_shift_cm": 5.0}, abs=1e-6)


def test_tool_never_points_up_more_than_the_wrist_clearance_allows():
    normal = np.array([1.0, 0.0, -0.3])  # a vase widening upwards: the normal points down
    up = np.array([0.0, 0.0, 1.0])
    R = tool_rotation_facing(normal, up)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert abs(R[2, 2]) < 1e-12  # the tool axis is level: the wrist stays at the TCP's height
    assert max_up_tilt(0.05) == 0.0 and max_up_tilt(0.2) > 0.3
    flush = tool_rotation_facing(normal, up, max_up_tilt(0.3))
    np.testing.assert_allclose(flush[:, 2], -normal / np.linalg.norm(normal))


def _plan(shape: VaseShape, grid, first_stroke_reach: float = 1.0,
          return_offset: float = 0.0) -> WipePlan:
    """A wiping plan for a vase at the origin with the arm's home towards -y."""
    return WipePlan(VaseSurface(shape, 0), grid, force=5.0, speed=0.04, max_strokes=5,
                    start_time=0.0, on_force=0.8, off_force=0.3,
                    home=np.array([0.0, -0.3, 0.1]), first_stroke_reach=first_stroke_reach,
                    return_offset=return_offset)


def test_next_stroke_covers_a_rim_the_last_one_left():
    shape = VaseShape(height=0.22, radii=(0.07, 0.07, 0.07))
    grid = make_grid(shape, (-math.pi / 2 - 0.3, -math.pi / 2 + 0.3), (0.06, 0.14))
    grid.dirty[:3] = True  # the bottom and top rims of a tall mark, the middle wiped
    grid.dirty[-3:] = True
    plan = _plan(shape, grid)
    state = plan.initial_state()
    obs = SimpleNamespace(task_info=grid.dirty.ravel().astype(float), body_poses=[RigidTransform()])
    assert plan._plan_stroke(state, obs)
    rims = [grid.z[:3], grid.z[-3:]]
    assert any(np.all(np.abs(rim - state[5]) <= CLEAN_HALF_BAND) for rim in rims)


def test_a_short_first_stroke_leaves_the_far_part_of_the_mark_for_the_next():
    shape = VaseShape(height=0.22, radii=(0.07, 0.07, 0.07))
    grid = make_grid(shape, (-math.pi / 2 - 0.9, -math.pi / 2 + 0.9), (0.08, 0.12))
    grid.dirty[:, 5:-5] = True  # 8 cm of arc
    dirty_lo = grid.theta0 + 5 * grid.dtheta
    dirty_hi = grid.theta0 + (grid.shape[1] - 5) * grid.dtheta
    obs = SimpleNamespace(task_info=grid.dirty.ravel().astype(float), body_poses=[RigidTransform()])
    full, short = _plan(shape, grid), _plan(shape, grid, first_stroke_reach=0.3)
    s_full, s_short = full.initial_state(), short.initial_state()
    assert full._plan_stroke(s_full, obs) and short._plan_stroke(s_short, obs)
    assert s_short[3] == pytest.approx(s_full[3]) and s_full[3] < s_full[4]  # same start
    # The sponge's leading edge (half its width and the hand's lead ahead of the TCP) stops 30 %
    # of the way across the dirty arc; the full stroke runs past its far end.
    edge = s_short[4] + (SPONGE_HALF_WIDTH + STROKE_LEAD) / 0.07
    assert edge == pytest.approx(dirty_lo + 0.3 * (dirty_hi - dirty_lo))
    assert s_full[4] > dirty_hi
    # Only the first stroke is short: the next one (the mark's far part left) spans what is left.
    grid.dirty[:, : grid.shape[1] // 2] = False
    s_short[1] = 1
    obs.task_info = grid.dirty.ravel().astype(float)
    assert short._plan_stroke(s_short, obs)
    assert s_short[3] > dirty_hi > grid.theta0 + grid.shape[1] // 2 * grid.dtheta > s_short[4]


def test_back_and_forth_wipes_below_then_above_the_mark_without_lifting():
    shape = VaseShape(height=0.22, radii=(0.07, 0.07, 0.07))
    grid = make_grid(shape, (-math.pi / 2 - 0.6, -math.pi / 2 + 0.6), (0.06, 0.14))
    grid.dirty[8:12, 8:-8] = True  # a 1.6 cm band
    obs = SimpleNamespace(task_info=grid.dirty.ravel().astype(float),
                          body_poses=[RigidTransform()], time=0.0,
                          contact_force_W=np.array([0.0, 0.0, 5.0]))
    one_way, both = _plan(shape, grid), _plan(shape, grid, return_offset=0.03)
    s_one, state = one_way.initial_state(), both.initial_state()
    assert one_way._plan_stroke(s_one, obs) and both._plan_stroke(state, obs)
    assert math.isnan(s_one[7])
    assert state[5] == pytest.approx(s_one[5] - 0.015)  # out below the mark's height
    assert state[7] == pytest.approx(s_one[5] + 0.015)  # back above it
    start, end = state[3], state[4]

    def at(theta: float, z: float):  # the tool's pose on the surface there
        p, _, _ = VaseSurface(shape, 0).frame(obs.body_poses, theta, z)
        return RigidTransform(p)

    state[0] = WipePlan.STROKE
    obs.X_WT = at(end + 0.01, state[5])  # past the stroke's end: it turns, pressing on
    state, target = both.step(state, obs)
    assert state[0] == WipePlan.RETURN and (state[3], state[4]) == (pytest.approx(end + 0.01),
                                                                    start)
    assert target.normal_force == 5.0
    obs.X_WT = at(0.5 * (start + end), state[5])  # half-way back: at the return's height
    state, target = both.step(state, obs)
    assert state[0] == WipePlan.RETURN
    assert target.position[2] == pytest.approx(state[7], abs=2e-3)
    assert state[6] < 0.5 * (start + end)  # the hand leads the sponge back towards the start
    # A sponge stuck half-way back presses on until the return's time limit, then lifts off.
    limit = both.return_time_limit(abs(end + 0.01 - start) * 0.07)
    assert limit == pytest.approx(2.0 * abs(end + 0.01 - start) * 0.07 / 0.04 + 1.0)
    stuck = state.copy()
    obs.time = stuck[2] + limit - 0.05
    stuck, _ = both.step(stuck, obs)
    assert stuck[0] == WipePlan.RETURN
    obs.time = stuck[2] + limit + 0.05
    stuck, _ = both.step(stuck, obs)
    assert stuck[0] == WipePlan.LIFT and math.isnan(stuck[7])
    obs.time = 0.0
    obs.X_WT = at(start - 0.01, state[7])  # back where it began: now it lifts off
    z_return = state[7]
    state, _ = both.step(state, obs)
    assert state[0] == WipePlan.LIFT and state[5] == z_return and math.isnan(state[7])
    # The next stroke starts on the same side as the first, not where a one-way one would.
    state[1] = 1
    assert both._plan_stroke(state, obs) and state[3] < state[4]
    with pytest.raises(UserError, match="return_stroke_offset must be in"):
        load_scenario(filename=DIAGRAMS_DIR / "wipe_bimanual.yaml",
                      scenario_text="{wipe: {return_stroke_offset: 0.05}}")


def test_a_short_first_stroke_is_drawn_only_for_its_share_and_leaves_other_draws_alone():
    def scene(text: str, seed: int):
        scenario = load_scenario(filename=DIAGRAMS_DIR / "wipe_bimanual.yaml",
                                 scenario_text=f"{{wipe: {{scenario: train, {text}}}}}")
        return draw_scene(scenario.wipe, np.random.default_rng(seed))

    reaches = [scene("short_first_stroke_share: 0.5", seed).first_stroke_reach
               for seed in range(40)]
    short = [r for r in reaches if r < 1.0]
    assert 10 <= len(short) <= 30 and all(0.0 <= r <= 0.4 for r in short)
    for seed in range(3):
        plain, recovery = scene("short_first_stroke_share: 0.0", seed), scene(
            "short_first_stroke_share: 1.0", seed)
        assert plain.first_stroke_reach == 1.0 and recovery.first_stroke_reach < 1.0
        assert (plain.press_force, plain.stroke_speed) == (recovery.press_force,
                                                           recovery.stroke_speed)
        np.testing.assert_array_equal(plain.mark.dirty, recovery.mark.dirty)
    for text, problem in (("short_first_stroke_share: 1.5", "share must be in"),
                          ("short_first_stroke_reach: [0.5, 0.2]", "0 <= low <= high < 1")):
        with pytest.raises(UserError, match=problem):
            load_scenario(filename=DIAGRAMS_DIR / "wipe_bimanual.yaml",
                          scenario_text=f"{{wipe: {{{text}}}}}")


def test_a_users_own_vase_replaces_the_random_one():
    text = "{wipe: {vase_height: 0.2, vase_radii: [0.06, 0.075, 0.05]}}"
    own = load_scenario(filename=DIAGRAMS_DIR / "wipe_bimanual.yaml", scenario_text=text)
    scene = draw_scene(own.wipe, np.random.default_rng(4))
    assert scene.shape == VaseShape(height=0.2, radii=(0.06, 0.075, 0.05))
    default = load_scenario(filename=DIAGRAMS_DIR / "wipe_bimanual.yaml")
    random = draw_scene(default.wipe, np.random.default_rng(4))
    assert random.shape != scene.shape and random.X_WV.IsExactlyEqualTo(scene.X_WV)
    bad = load_scenario(filename=DIAGRAMS_DIR / "wipe_bimanual.yaml",
                        scenario_text="{wipe: {vase_radii: [0.06, 0.07]}}")
    with pytest.raises(UserError, match="vase_radii.*3 control radii"):
        draw_scene(bad.wipe, np.random.default_rng(0))


def test_holder_moves_in_at_the_approach_pace_and_holds_where_it_touches():
    shape = VaseShape(height=0.22, radii=(0.07, 0.07, 0.07))
    plan = HoldPlan(VaseSurface(shape, 0), theta=math.pi / 2, z=0.1, force=6.0, on_force=0.8,
                    calm=True)
    state = plan.initial_state()

    def obs(t: float, y: float, force: float) -> SimpleNamespace:
        return SimpleNamespace(time=t, X_WT=RigidTransform([0.0, y, 0.1]),
                               contact_force_W=np.array([0.0, -force, 0.0]),
                               body_poses=[RigidTransform()])

    state, _ = plan.step(state, obs(0.0, 0.07 + STANDOFF, 0.0))  # at the standoff: touch
    assert state[0] == HoldPlan.TOUCH
    for y, lead in ((0.07 + STANDOFF, APPROACH_LEAD), (0.08, TOUCH_LEAD)):
        state, target = plan.step(state, obs(0.1, y, 0.0))  # no lunge at the hold point
        assert state[0] == HoldPlan.TOUCH
        np.testing.assert_allclose(target.position, [0.0, y - lead, 0.1], atol=1e-9)
    state, target = plan.step(state, obs(0.2, 0.0705, 2.0))  # touched: hold just inside
    assert state[0] == HoldPlan.PRESS
    np.testing.assert_allclose(target.position, [0.0, 0.07 - HoldPlan.HOLD_DEPTH, 0.1],
                               atol=1e-9)
    state = plan.initial_state()
    state[0], state[4] = HoldPlan.TOUCH, 0.0
    state, _ = plan.step(state, obs(HoldPlan.TOUCH_TIMEOUT + 0.1, 0.08, 0.0))
    assert state[0] == HoldPlan.PRESS  # a touch that never feels the vase holds anyway
    brisk = HoldPlan(VaseSurface(shape, 0), theta=math.pi / 2, z=0.1, force=6.0, on_force=0.8,
                     calm=True, lead=0.015, slow_zone=0.0)  # its own lead all the way in
    state, _ = brisk.step(brisk.initial_state(), obs(0.0, 0.07 + STANDOFF, 0.0))
    state, target = brisk.step(state, obs(0.1, 0.085, 0.0))
    assert state[0] == HoldPlan.TOUCH
    np.testing.assert_allclose(target.position, [0.0, 0.085 - 0.015, 0.1], atol=1e-9)


def test_a_calm_touch_refuses_a_lead_or_slow_zone_out_of_range():
    for text, problem in (("hold_touch_slow_zone: -0.01", "slow_zone must not be negative"),
                          ("hold_touch_lead: 0", "hold_touch_lead must be positive")):
        with pytest.raises(UserError, match=problem):
            load_scenario(filename=DIAGRAMS_DIR / "wipe_bimanual.yaml",
                          scenario_text=f"{{wipe: {{{text}}}}}")


def test_scenario_text_applies_on_top_of_a_scenario_already_built():
    scenario = load_scenario(filename=DIAGRAMS_DIR / "wipe_bimanual.yaml")
    scenario.random_seed, scenario.wipe.scenario = 7, "large_mark"
    lighter = apply_scenario_text(scenario, "{wipe: {press_force: [2.0, 5.0]}}")
    assert lighter.wipe.press_force == [2.0, 5.0]
    assert (lighter.random_seed, lighter.wipe.scenario) == (7, "large_mark")
    assert scenario.wipe.press_force == [3.0, 8.0]  # the scenario it started from is kept
    with pytest.raises(UserError, match="malformed scenario"):
        apply_scenario_text(scenario, "{wipe: {bogus: 1}}")
    with pytest.raises(UserError, match="press_force"):
        apply_scenario_text(scenario, "{wipe: {press_force: [5.0, 2.0]}}")


def test_holder_without_calm_touch_sets_its_hold_spring_at_the_standoff():
    shape = VaseShape(height=0.22, radii=(0.07, 0.07, 0.07))
    plan = HoldPlan(VaseSurface(shape, 0), theta=math.pi / 2, z=0.1, force=6.0, on_force=0.8)
    obs = SimpleNamespace(time=0.5, X_WT=RigidTransform([0.0, 0.07 + STANDOFF, 0.1]),
                          contact_force_W=np.zeros(3), body_poses=[RigidTransform()])
    state, _ = plan.step(plan.initial_state(), obs)
    assert state[0] == HoldPlan.PRESS
    state, target = plan.step(state, obs)
    np.testing.assert_allclose(target.position, [0.0, 0.07 - HoldPlan.HOLD_DEPTH, 0.1],
                               atol=1e-9)
    assert target.stiffness == HoldPlan.HOLD_STIFFNESS


def test_holder_grips_again_where_a_knocked_vase_stands():
    shape = VaseShape(height=0.22, radii=(0.07, 0.07, 0.07))
    plan = HoldPlan(VaseSurface(shape, 0), theta=math.pi / 2, z=0.1, force=6.0, on_force=0.8)
    state = plan.initial_state()
    state[0], state[4] = HoldPlan.PRESS, 0.0
    state[1:4] = [0.0, 0.067, 0.1]  # just inside the surface, facing +y

    def obs(t: float, vase_x: float, force: float) -> SimpleNamespace:
        tool = RigidTransform([0.0, 0.075, 0.1])
        return SimpleNamespace(time=t, X_WT=tool, contact_force_W=np.array([0.0, -force, 0.0]),
                               body_poses=[RigidTransform([vase_x, 0.0, 0.0])])

    state, _ = plan.step(state, obs(0.2, 0.0, 5.0))  # in contact: the hold point stays
    np.testing.assert_allclose(state[1:4], [0.0, 0.067, 0.1])
    state, _ = plan.step(state, obs(0.4, 0.05, 0.0))  # knocked away, 0.2 s without contact
    np.testing.assert_allclose(state[1:4], [0.0, 0.067, 0.1])
    state, target = plan.step(state, obs(0.55, 0.05, 0.0))  # 0.35 s: hold where it stands
    np.testing.assert_allclose(state[1:4], [0.05, 0.067, 0.1], atol=1e-9)
    np.testing.assert_allclose(target.position, state[1:4])


def test_stroke_stays_within_the_arms_comfortable_side_of_the_vase():
    shape = VaseShape(height=0.22, radii=(0.07, 0.07, 0.07))
    grid = make_grid(shape, (-math.pi / 2 - 1.6, -math.pi / 2 + 1.6), (0.09, 0.11))
    grid.dirty[:] = True
    plan = _plan(shape, grid)
    state = plan.initial_state()
    obs = SimpleNamespace(task_info=grid.dirty.ravel().astype(float), body_poses=[RigidTransform()])
    assert plan._plan_stroke(state, obs)
    np.testing.assert_allclose(sorted(state[3:5]), [-math.pi / 2 - MAX_FACING_ANGLE,
                                                    -math.pi / 2 + MAX_FACING_ANGLE])


def test_the_wiping_hand_sets_off_at_its_start_time():
    # By default at once: a wait at the start, which the policy cannot see the end of, taught
    # it to stay at home.
    shape = VaseShape(height=0.22, radii=(0.07, 0.07, 0.07))
    grid = make_grid(shape, (-math.pi / 2 - 0.3, -math.pi / 2 + 0.3), (0.06, 0.14))
    grid.dirty[:] = True
    home = np.array([0.0, -0.3, 0.1])
    obs = SimpleNamespace(time=0.002, X_WT=RigidTransform(home), contact_force_W=np.zeros(3),
                          task_info=grid.dirty.ravel().astype(float),
                          body_poses=[RigidTransform()])
    for start, phase in ((0.0, WipePlan.APPROACH), (1.5, WipePlan.WAIT)):
        plan = WipePlan(VaseSurface(shape, 0), grid, force=5.0, speed=0.04, max_strokes=5,
                        start_time=start, on_force=0.8, off_force=0.3, home=home)
        state, _ = plan.step(plan.initial_state(), obs)
        assert state[0] == phase
    assert load_scenario(filename=DIAGRAMS_DIR / "wipe_bimanual.yaml").wipe.wiper_start_time == 0
    with pytest.raises(UserError, match="wiper_start_time must not be negative"):
        load_scenario(filename=DIAGRAMS_DIR / "wipe_bimanual.yaml",
                      scenario_text="{wipe: {wiper_start_time: -1}}")


def test_no_wipe_is_counted_before_the_sponge_touches_the_vase():
    # With the wiping hand held back until 1.5 s, the sensor reads only the tool settling,
    # which once counted as a stroke (seed 1005) although the sponge was in free air.
    scenario = load_scenario(filename=DIAGRAMS_DIR / "wipe_bimanual.yaml", scenario_text=(
        "{policy: teacher, random_seed: 1005, simulation_duration: 1.4, "
        "wipe: {scenario: train, wiper_start_time: 1.5, camera: {enabled: false}}}"))
    summary = run(scenario=scenario, progress=False)
    assert summary["wipes"] == 0 and summary["first_wipe_end_s"] is None


def test_the_first_wipes_end_is_recorded_when_the_wipe_is_counted():
    # A recovery demonstration (seed 50001): its cut-short first stroke touches the vase briefly
    # at about 1.6 s; the wipe is counted once the contact has been off for the release time.
    def summary(duration: float) -> dict:
        scenario = load_scenario(filename=DIAGRAMS_DIR / "wipe_bimanual.yaml", scenario_text=(
            f"{{policy: teacher, random_seed: 50001, simulation_duration: {duration}, "
            "wipe: {scenario: train, short_first_stroke_share: 0.5, camera: {enabled: false}}}"))
        return run(scenario=scenario, progress=False)

    done = summary(2.4)
    assert done["wipes"] >= 1 and 1.0 < done["first_wipe_end_s"] < 2.4
    before = summary(done["first_wipe_end_s"] - 0.01)
    assert before["first_wipe_end_s"] is None


def test_the_teacher_presses_gently_where_its_push_would_tip_the_vase():
    # 2 kg, foot radius 5 cm: the weight's restoring moment is 0.98 N m. A mark at 4 cm keeps
    # the drawn 8 N (0.32 N m); at 20 cm the push is capped at TIP_MARGIN 0.98 / 0.2 = 2.45 N.
    shape = VaseShape(0.25, (0.0556, 0.06, 0.065))
    def dirty_at(z: float):
        grid = make_grid(shape, (-0.2, 0.2), (z - 0.01, z + 0.01))
        grid.dirty[:] = True
        return grid
    low = untipping_press_force(8.0, shape, dirty_at(0.04), 2.0, 0.05)
    high = untipping_press_force(8.0, shape, dirty_at(0.20), 2.0, 0.05)
    assert low == 8.0
    assert high == pytest.approx(0.5 * 2.0 * 9.81 * 0.05 / 0.20, rel=0.05)
    assert untipping_press_force(8.0, shape, dirty_at(0.20), 0.5, 0.05) == 2.0  # the floor
