"""Wiping recovery demonstrations (acp_drake.dataset.wipe_takeover, `collect --task wipe
--takeover-from`): when the teacher takes a wiping policy over, the teacher episode that starts
from that state, and the bad input.

The end-to-end test rolls the shipped wiping ACP out on a training scene until its stroke has
left mark and checks the stored teacher episode: about a minute on the 2-core VM.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator

from acp_drake.config import DIAGRAMS_DIR, WipeTakeoverConfig, load_scenario
from acp_drake.dataset import store
from acp_drake.dataset.collect import CollectParams, collect
from acp_drake.dataset.wipe_takeover import NO_TOUCH_TIME, WATCH_PERIOD, WipeTakeoverWatch
from acp_drake.errors import UserError
from acp_drake.policy.shipped import shipped_policy_path
from acp_drake.run import build_teacher_diagram, run
from acp_drake.station.poses import transform_pose
from acp_drake.tasks.vase import VaseShape
from acp_drake.tasks.wipe import draw_scene
from acp_drake.tasks.wipe_episode import HOLDER, WIPER, tool_start_poses
from acp_drake.tasks.wipe_teacher import (
    HoldPlan,
    VaseSurface,
    WipePlan,
    tool_rotation_facing,
)

SEED = 5


def _feed(watch: WipeTakeoverWatch, looks: list[tuple[int, bool, bool]]):
    """Feed (wipes, in contact, clean) looks at the watch's period from t = 0; (time, reason)
    of the first handover, or None."""
    for i, (wipes, in_contact, clean) in enumerate(looks):
        reason = watch.update(i * WATCH_PERIOD, wipes, in_contact, clean)
        if reason is not None:
            return i * WATCH_PERIOD, reason
    return None


def test_a_wipe_that_leaves_mark_hands_over_once_the_sponge_is_off():
    looks = [(0, False, False)] * 10 + [(0, True, False)] * 10 + [(1, False, False)]
    assert _feed(WipeTakeoverWatch(), looks) == (pytest.approx(2.0), "mark_left")


def test_a_sponge_that_never_touches_hands_over_at_the_no_touch_time():
    n = round(NO_TOUCH_TIME / WATCH_PERIOD)
    assert _feed(WipeTakeoverWatch(), [(0, False, False)] * (n + 5)) == (
        pytest.approx(NO_TOUCH_TIME), "no_touch")


@pytest.mark.parametrize("looks", [
    [(0, False, False)] * 10 + [(0, True, False)] * 60,  # one long stroke, still on the vase
    [(0, True, False)] * 10 + [(1, False, True)] * 60,  # a wipe that cleans the mark
    [(0, True, False)] * 5 + [(0, False, False)] * 60,  # touched, lifted: no wipe counted yet
])
def test_no_handover_while_the_stroke_goes_on_or_after_it_cleans(looks):
    assert _feed(WipeTakeoverWatch(), looks) is None


def test_a_gripping_holder_holds_at_once_where_it_feels_the_vase():
    shape = VaseShape(height=0.22, radii=(0.07, 0.07, 0.07))
    obs = SimpleNamespace(time=0.0, X_WT=RigidTransform([0.0, 0.068, 0.1]),
                          contact_force_W=np.array([0.0, -5.0, 0.0]),
                          body_poses=[RigidTransform()])  # pressed on the vase, facing +y

    def step(grips: bool):
        plan = HoldPlan(VaseSurface(shape, 0), theta=math.pi / 2, z=0.1, force=6.0,
                        on_force=0.8, calm=True, grips=grips)
        return plan.step(plan.initial_state(), obs)

    state, target = step(grips=True)
    assert state[0] == HoldPlan.PRESS
    np.testing.assert_allclose(target.position, [0.0, 0.07 - HoldPlan.HOLD_DEPTH, 0.1],
                               atol=1e-9)
    state, target = step(grips=False)  # a hand that does not grip backs off to approach
    assert state[0] == HoldPlan.APPROACH and target.position[1] > 0.068


def _scenario(takeover: WipeTakeoverConfig, duration: float = 0.5):
    scenario = load_scenario(filename=DIAGRAMS_DIR / "wipe_bimanual.yaml", scenario_text=(
        f"{{policy: teacher, random_seed: {SEED}, simulation_duration: {duration}, "
        "wipe: {scenario: train, camera: {enabled: false}}}"))
    scenario.wipe.takeover = takeover
    return scenario.validate()


def _holding_already() -> WipeTakeoverConfig:
    """Seed SEED's vase moved 1 cm, its holding sponge pressed on it where the teacher holds,
    the wiping tool at its start, and the lower half of the mark's rows still dirty."""
    scenario = load_scenario(filename=DIAGRAMS_DIR / "wipe_bimanual.yaml",
                             scenario_text="{wipe: {scenario: train}}")
    scene = draw_scene(scenario.wipe, np.random.default_rng(SEED))
    X_WV = RigidTransform(scene.X_WV.rotation(), scene.X_WV.translation() + [0.01, 0.0, 0.0])
    yaw = X_WV.rotation().ToRollPitchYaw().yaw_angle()
    theta, z = math.pi / 2 - yaw, 0.45 * scene.shape.height
    R_WV = X_WV.rotation().matrix()
    n = R_WV @ scene.shape.normal(theta, z)
    p = X_WV @ scene.shape.point(theta, z) - HoldPlan.HOLD_DEPTH * n
    holder = RigidTransform(RotationMatrix(tool_rotation_facing(n, np.array([0.0, 0.0, 1.0]))),
                            p)
    dirty = scene.mark.dirty.copy()
    dirty[dirty.shape[0] // 2:] = False
    return WipeTakeoverConfig(time=3.0, reason="mark_left",
                              wiper_pose=transform_pose(tool_start_poses(scene)[WIPER]),
                              holder_pose=transform_pose(holder), vase_pose=transform_pose(X_WV),
                              dirty_cells=[int(c) for c in np.flatnonzero(dirty)])


def test_the_teacher_takes_over_with_the_vase_held_and_the_mark_as_left(tmp_path):
    takeover = _holding_already()
    diagram, episode = build_teacher_diagram(_scenario(takeover), tmp_path)
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant = episode.station.plant
    arms = episode.station.arms
    simulator.Initialize()
    grid, wipes, _ = episode.cleaning(context)
    assert sorted(np.flatnonzero(grid.dirty)) == takeover.dirty_cells and wipes == 0
    assert len(episode.scene.mark_geometry) == len(takeover.dirty_cells)  # the cameras' mark
    vase = episode.vase_body
    X_WV0 = plant.EvalBodyPoseInWorld(plant.GetMyContextFromRoot(context), vase)
    np.testing.assert_allclose(X_WV0.translation(), takeover.vase_pose[:3], atol=1e-9)
    for i, pose in ((WIPER, takeover.wiper_pose), (HOLDER, takeover.holder_pose)):
        tcp = diagram.GetSubsystemByName(f"{arms[i].config.name}_tcp_pose")
        np.testing.assert_allclose(tcp.get_output_port().Eval(tcp.GetMyContextFromRoot(
            context))[:3], pose[:3], atol=1e-4)
    simulator.AdvanceTo(0.5)
    holder = diagram.GetSubsystemByName(f"{arms[HOLDER].config.name}_teacher_hand")
    wiper = diagram.GetSubsystemByName(f"{arms[WIPER].config.name}_teacher_hand")
    phase = holder.GetOutputPort("plan_state").Eval(holder.GetMyContextFromRoot(context))[0]
    assert phase == HoldPlan.PRESS  # it held at once, without backing off to approach
    X_WV = plant.EvalBodyPoseInWorld(plant.GetMyContextFromRoot(context), vase)
    assert np.linalg.norm(X_WV.translation() - X_WV0.translation()) < 0.003  # held still
    wiping = wiper.GetOutputPort("plan_state").Eval(wiper.GetMyContextFromRoot(context))[0]
    assert wiping == WipePlan.APPROACH  # on its way to a stroke over what is left


def test_a_dirty_cell_outside_the_mark_grid_is_a_users_error(tmp_path):
    takeover = _holding_already()
    takeover.dirty_cells = [10**6]
    with pytest.raises(UserError, match="outside this seed's mark grid"):
        build_teacher_diagram(_scenario(takeover), tmp_path)


@pytest.mark.parametrize(("field", "value", "problem"), [
    ("vase_pose", [0.5, 0.0], "wipe.takeover.vase_pose needs"),
    ("holder_pose", [0, 0, 0, 0, 0, 0, 0], "wipe.takeover.holder_pose needs"),
    ("dirty_cells", [-1], "wipe.takeover.dirty_cells must be cell indices"),
    ("wiper_q", [0.0] * 5, "wipe.takeover.wiper_q needs the arm's 6 joint positions"),
    ("holder_q", [0.0] * 5 + [math.nan], "wipe.takeover.holder_q needs"),
])
def test_a_bad_takeover_is_a_users_error(field, value, problem):
    takeover = _holding_already()
    setattr(takeover, field, value)
    with pytest.raises(UserError, match=problem):
        _scenario(takeover)


def test_a_policy_run_cannot_start_from_a_wiping_takeover():
    scenario = _scenario(_holding_already())
    scenario.policy = "acp"
    with pytest.raises(UserError, match="takeover starts a teacher episode"):
        run(scenario=scenario.validate(), progress=False)


@pytest.mark.skipif(not shipped_policy_path("wipe", "acp").is_file(),
                    reason="needs the shipped wiping ACP")
def test_collect_records_the_teacher_taking_over_where_the_stroke_left_mark(tmp_path):
    # Seed 40,000 of the recovery collection in the README: the shipped ACP's stroke has
    # left mark within 5 s (on 32 px images; the ACP shipped before left it on 40,002).
    params = CollectParams(task="wipe", seed=40_000, duration=5.0,
                           scenario_text="{wipe: {camera: {size: [32, 32]}}}",
                           takeover_from="acp")
    out = tmp_path / "recovery.zarr"
    report = collect(params, out, 1, workers=0, keep_failures=True, max_attempts=1,
                     progress=False)
    assert report.stored == 1, report.failures
    (name,) = store.list_episodes(out)
    attrs = store.check_episode(out, name)
    made = attrs["collect"]
    assert made["takeover_from"] == "acp" and made["takeover_reason"] == "mark_left"
    takeover = load_scenario(scenario_text=attrs["scenario_yaml"]).wipe.takeover
    assert takeover.time == made["takeover_time_s"] < 5.0 and takeover.dirty_cells
    assert attrs["metrics"]["initial_mark_cm2"] > 0.0  # what the policy left, not the drawn mark
    episode = store.read_episode(out, name)
    for i, pose in ((WIPER, takeover.wiper_pose), (HOLDER, takeover.holder_pose)):
        np.testing.assert_allclose(episode.arms[i].pose[0][:3], pose[:3], atol=1e-3)
    # The arms start where the policy's were, joint for joint, not where IK would put them.
    diagram, teacher = build_teacher_diagram(load_scenario(scenario_text=attrs["scenario_yaml"]),
                                             tmp_path)
    for arm, q in zip(teacher.station.arms, (takeover.wiper_q, takeover.holder_q), strict=True):
        assert len(q) == 6
        np.testing.assert_array_equal(arm.q0, q)
