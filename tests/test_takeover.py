"""Recovery demonstrations (acp_drake.dataset.takeover, `collect --takeover-from`): when a
policy has lost the item, the teacher episode that starts from that state, and the bad input.

The end-to-end test rolls the shipped flipping ACP out on a training-configuration scene where
it loses the dowel (push_and_flip at 3 cm, seed 30,005 of the recovery collection in the README)
and checks the stored teacher episode: about 40 s on the 2-core VM.
"""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator

from acp_drake.collect import main as collect_main
from acp_drake.config import DIAGRAMS_DIR, FlipTakeoverConfig, load_scenario
from acp_drake.dataset import store
from acp_drake.dataset.collect import CollectParams, collect
from acp_drake.dataset.takeover import LOST_TIME, WATCH_PERIOD, LostContactWatch
from acp_drake.errors import UserError
from acp_drake.policy.shipped import shipped_policy_path
from acp_drake.run import build_teacher_diagram, run
from acp_drake.station.poses import pose_transform, transform_pose
from acp_drake.tasks.flip_episode import draw_flip_scene
from acp_drake.tasks.flip_teacher import FlipPlan

SOFT, STIFF = 300.0, 5000.0  # a compliant and a stiff plan's smallest stiffness [N/m]


def _feed(watch: LostContactWatch, samples: list[tuple[float, float]], t0: float = 0.0):
    """Feed (force, k_min) samples at the watch's period; the first time it fires, or None."""
    for i, (force, k) in enumerate(samples):
        t = t0 + i * WATCH_PERIOD
        if watch.update(t, force, k):
            return t
    return None


def test_a_compliant_plan_on_nothing_after_a_touch_is_a_lost_item():
    n = round(LOST_TIME / WATCH_PERIOD)
    watch = LostContactWatch()
    fired = _feed(watch, [(3.0, SOFT)] * 5 + [(0.1, SOFT)] * (n + 3))
    assert fired == pytest.approx((5 + n) * WATCH_PERIOD)


@pytest.mark.parametrize("samples", [
    [(0.1, SOFT)] * 30,  # never touched: the approach, not a lost item
    [(3.0, SOFT)] * 5 + [(0.1, STIFF)] * 30,  # a stiff plan in free space moves, it does not push
    [(3.0, SOFT)] * 5 + ([(0.1, SOFT)] * 6 + [(0.8, SOFT)]) * 5,  # brief losses, felt again
])
def test_no_lost_item_without_a_touch_a_compliant_plan_and_a_lasting_loss(samples):
    assert _feed(LostContactWatch(), samples) is None


def _takeover_scenario(takeover: FlipTakeoverConfig, duration: float = 0.3):
    scenario = load_scenario(filename=DIAGRAMS_DIR / "flip.yaml", scenario_text=(
        f"{{policy: teacher, random_seed: 3, simulation_duration: {duration}, "
        "flip: {camera: {enabled: false}}}"))
    scenario.flip.takeover = takeover
    return scenario.validate()


def _lost_above_the_item() -> FlipTakeoverConfig:
    """The finger 3 cm above the middle of seed 3's item, which lies where it was placed."""
    scenario = load_scenario(filename=DIAGRAMS_DIR / "flip.yaml",
                             scenario_text="{random_seed: 3}")
    scene = draw_flip_scene(scenario, np.random.default_rng(3))
    R = RotationMatrix(np.diag([1.0, -1.0, -1.0]))  # pointing down
    X_WT = RigidTransform(R, scene.X_WI.translation() + [0.0, 0.0, 0.06])
    return FlipTakeoverConfig(time=2.0, tool_pose=transform_pose(X_WT),
                              item_pose=transform_pose(scene.X_WI),
                              fixture_pose=transform_pose(scene.X_WF))


def test_the_teacher_takes_over_from_the_given_state_and_backs_off_first(tmp_path):
    takeover = _lost_above_the_item()
    diagram, episode = build_teacher_diagram(_takeover_scenario(takeover), tmp_path)
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant, arm = episode.station.plant, episode.station.arms[0]
    plant_context = plant.GetMyContextFromRoot(context)
    hand = diagram.GetSubsystemByName(f"{arm.config.name}_teacher_hand")
    tcp = diagram.GetSubsystemByName(f"{arm.config.name}_tcp_pose")

    def tool_position() -> np.ndarray:
        return tcp.get_output_port().Eval(tcp.GetMyContextFromRoot(context))[:3]

    simulator.Initialize()
    item0 = plant.EvalBodyPoseInWorld(plant_context, episode.item_body)
    assert item0.IsNearlyEqualTo(pose_transform(takeover.item_pose), 1e-9)
    phase = hand.GetOutputPort("plan_state").Eval(hand.GetMyContextFromRoot(context))
    assert phase[FlipPlan.PHASE] == FlipPlan.BACK_OFF and phase[FlipPlan.RETRIES] == 0
    np.testing.assert_allclose(tool_position(), takeover.tool_pose[:3], atol=1e-4)
    z0 = tool_position()[2]
    simulator.AdvanceTo(0.6)
    assert tool_position()[2] > z0 + 0.005  # up and back, away from where it lost the item
    assert episode.summarize(context)["rotation_deg"] < 2.0  # from where the item lay


def test_pose_lists_round_trip():
    X = RigidTransform(RotationMatrix.MakeZRotation(0.4), [0.1, -0.2, 0.3])
    back = pose_transform(transform_pose(X))
    assert back.IsNearlyEqualTo(X, 1e-12)


@pytest.mark.parametrize(("field", "value"), [("tool_pose", [0.1, 0.2, 0.3]),
                                              ("item_pose", [0, 0, 0, 0, 0, 0, 0]),
                                              ("fixture_pose", [0, 0, 0, 1, 0, 0, float("nan")]),
                                              ("arm_q", [0.0, 0.0, 0.0])])
def test_a_bad_takeover_pose_is_a_users_error(field, value):
    takeover = _lost_above_the_item()
    setattr(takeover, field, value)
    with pytest.raises(UserError, match=f"flip.takeover.{field}"):
        _takeover_scenario(takeover)


def test_a_policy_run_cannot_start_from_a_takeover():
    scenario = _takeover_scenario(_lost_above_the_item())
    scenario.policy = "acp"
    with pytest.raises(UserError, match="takeover starts a teacher episode"):
        run(scenario=scenario.validate(), progress=False)


@pytest.mark.parametrize("task", ["flip", "wipe"])
def test_takeover_needs_a_policy_before_any_work(task, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        collect_main(["--task", task, "--episodes", "1", "--out", str(tmp_path / "d.zarr"),
                      "--takeover-from", str(tmp_path / "missing.pt")])
    assert exit_info.value.code == 2
    assert "unknown policy" in capsys.readouterr().err
    assert not (tmp_path / "d.zarr").exists()


@pytest.mark.skipif(not shipped_policy_path("flip", "acp").is_file(),
                    reason="needs the shipped flipping ACP")
def test_collect_records_the_teacher_taking_over_where_the_policy_lost_the_item(tmp_path):
    params = CollectParams(task="flip", scenario="push_and_flip", seed=30_005,
                           scenario_text="{flip: {push_gap: 0.03, release_rest_time: 0.5, "
                                         "camera: {size: [32, 32]}}}", takeover_from="acp")
    out = tmp_path / "recovery.zarr"
    report = collect(params, out, 1, workers=0, max_attempts=1, progress=False)
    assert report.stored == 1, report.failures
    (name,) = store.list_episodes(out)
    attrs = store.check_episode(out, name)
    made = attrs["collect"]
    assert made["takeover_from"] == "acp" and made["takeover_time_s"] > LOST_TIME
    assert attrs["success"], attrs["metrics"]
    episode = store.read_episode(out, name)
    takeover = load_scenario(scenario_text=attrs["scenario_yaml"]).flip.takeover
    start = episode.arms[0].pose[0]
    np.testing.assert_allclose(start[:3], takeover.tool_pose[:3], atol=1e-3)
    # The arm starts where the policy's was, joint for joint, not where IK would put it.
    _, teacher = build_teacher_diagram(load_scenario(scenario_text=attrs["scenario_yaml"]),
                                       tmp_path)
    assert len(takeover.arm_q) == 6
    np.testing.assert_array_equal(teacher.station.arms[0].q0, takeover.arm_q)
