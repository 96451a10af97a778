"""The item-flipping task: the scene draw, a teacher episode and the run command."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator

from acp_drake.config import DIAGRAMS_DIR, REPO_ROOT, FlipTakeoverConfig, load_scenario
from acp_drake.errors import UserError
from acp_drake.run import build_teacher_diagram, run
from acp_drake.station.poses import transform_pose
from acp_drake.tasks.flip_episode import draw_flip_scene
from acp_drake.tasks.flip_objects import LIGHT_FIXTURE, TRAIN_ITEMS, UNSEEN_ITEMS
from acp_drake.tasks.flip_teacher import least_lifting_push

SUMMARY_FIELDS = {"scenario", "item", "rotation_deg", "max_rotation_deg",
                  "fixture_displacement_m", "success", "failure"}


def _scenario(name: str, seed: int, duration: float = 6.0):
    return load_scenario(filename=DIAGRAMS_DIR / "flip.yaml", scenario_text=(
        f"{{policy: teacher, random_seed: {seed}, simulation_duration: {duration}, "
        f"flip: {{scenario: {name}, camera: {{enabled: false}}}}}}"))


def test_the_draw_follows_the_scenario():
    unseen = {item.name for item in UNSEEN_ITEMS}
    train = {item.name for item in TRAIN_ITEMS}
    for seed in range(5):
        rng = np.random.default_rng(seed)
        assert draw_flip_scene(_scenario("unseen_items", seed), rng).item.name in unseen
        scene = draw_flip_scene(_scenario("unstable_fixture", seed), np.random.default_rng(seed))
        assert scene.item.name in train and scene.fixture == LIGHT_FIXTURE and scene.gap == 0.0
        scene = draw_flip_scene(_scenario("push_and_flip", seed), np.random.default_rng(seed))
        assert scene.gap > 0.0
        assert 2.0 <= scene.style.pivot_force <= 15.0
    a = draw_flip_scene(_scenario("train_items", 7), np.random.default_rng(7))
    b = draw_flip_scene(_scenario("train_items", 7), np.random.default_rng(7))
    assert a.item == b.item and a.fixture_pose == b.fixture_pose  # same seed, same episode


def test_a_weak_first_push_is_drawn_only_for_its_share_and_leaves_other_draws_alone():
    def scene(text: str, seed: int):
        scenario = load_scenario(filename=DIAGRAMS_DIR / "flip.yaml",
                                 scenario_text=f"{{flip: {{{text}}}}}")
        return draw_flip_scene(scenario, np.random.default_rng(seed))

    scales = [scene("weak_first_push_share: 0.5", seed).style.first_push_scale
              for seed in range(40)]
    assert 10 <= sum(s < 1.0 for s in scales) <= 30
    for seed in range(4):
        plain, weak = scene("weak_first_push_share: 0.0", seed), scene(
            "weak_first_push_share: 1.0, weak_first_push_scale: 0.5", seed)
        assert plain.style.first_push_scale == 1.0 and weak.style.first_push_scale < 1.0
        assert (plain.item, plain.fixture_pose) == (weak.item, weak.fixture_pose)
        assert plain.style.pivot_force == weak.style.pivot_force
        # The first try pushes half of what friction needs to lift the item: it cannot tip it.
        first = weak.style.pivot_force * weak.style.first_push_scale
        assert first == pytest.approx(0.5 * least_lifting_push(weak.item))
    for text, problem in (("weak_first_push_share: -0.1", "share must be in"),
                          ("weak_first_push_scale: 0", "scale must be in")):
        with pytest.raises(UserError, match=problem):
            load_scenario(filename=DIAGRAMS_DIR / "flip.yaml",
                          scenario_text=f"{{flip: {{{text}}}}}")


def test_a_users_own_items_replace_the_scenarios():
    own = ("{name: my_box, kind: box, dimensions: [0.09, 0.05, 0.03], mass: 0.1, mu: 0.6}, "
           "{name: my_wedge, kind: prism, dimensions: [0.1, 0.05, 0.03], mass: 0.08, mu: 0.6}")
    scenario = load_scenario(filename=DIAGRAMS_DIR / "flip.yaml",
                             scenario_text=f"{{flip: {{items: [{own}]}}}}")
    drawn = {draw_flip_scene(scenario, np.random.default_rng(seed)).item.name
             for seed in range(12)}
    assert drawn == {"my_box", "my_wedge"}
    short = load_scenario(filename=DIAGRAMS_DIR / "flip.yaml", scenario_text=(
        "{flip: {items: [{name: stub, kind: prism, dimensions: [0.05, 0.05, 0.02], mass: 0.05, "
        "mu: 0.6}]}}"))
    with pytest.raises(UserError, match="stub.*pass over"):
        draw_flip_scene(short, np.random.default_rng(0))
    bad = load_scenario(filename=DIAGRAMS_DIR / "flip.yaml",
                        scenario_text="{flip: {items: [{name: blob, kind: sphere}]}}")
    with pytest.raises(UserError, match=r"flip.items\[0\].*kind"):
        draw_flip_scene(bad, np.random.default_rng(0))


def test_teacher_flips_a_training_item():
    scenario = _scenario("train_items", 0, duration=8.0)
    scenario.flip.teacher_must_finish = True  # it does: lets go and retreats in time
    summary = run(scenario=scenario, progress=False)
    assert summary.keys() >= SUMMARY_FIELDS
    assert summary["sim_time_s"] < 7.0  # ends teacher_settle_time after the teacher is done
    assert summary["item"] == "marker"
    assert not summary["force_limit_tripped"]
    assert summary["rotation_deg"] > 70.0, summary
    assert summary["success"] and summary["failure"] is None, summary
    assert summary["fixture_displacement_m"] < 0.005
    assert summary["first_retry_s"] is None  # flipped at the first try


def test_a_retry_demonstration_records_when_the_teacher_first_backed_off():
    def summary(duration: float) -> dict:
        scenario = _scenario("train_items", 0, duration=duration)
        scenario.flip.weak_first_push_share = 1.0
        return run(scenario=scenario, progress=False)

    retried = summary(6.0)
    assert retried["first_retry_s"] is not None and 0.5 < retried["first_retry_s"] < 6.0
    assert summary(retried["first_retry_s"] - 0.05)["first_retry_s"] is None


def test_run_command_runs_the_flip_teacher(tmp_path):
    out = tmp_path / "summary.json"
    result = subprocess.run(
        [sys.executable, "-m", "acp_drake.run", "--task", "flip", "--policy", "teacher",
         "--scenario", "unseen_items", "--no-meshcat", "--duration", "1.0", "--summary",
         str(out)], cwd=REPO_ROOT, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    summary = json.loads(out.read_text())
    assert summary["task"] == "flip" and summary["scenario"] == "unseen_items"
    assert summary.keys() >= SUMMARY_FIELDS


def test_a_teacher_cut_off_before_it_lets_go_is_unfinished_when_it_must_finish():
    scenario = _scenario("train_items", 0, duration=3.0)
    scenario.flip.teacher_must_finish = True
    summary = run(scenario=scenario, progress=False)
    assert summary["rotation_deg"] > 70.0, summary  # turned: a success by the rotation alone
    assert summary["failure"] == "unfinished" and not summary["success"], summary


def test_an_item_over_on_its_other_face_is_overturned_not_flipped(tmp_path):
    """Turned 180° (as a tumbling item may end), the item lies on its top face: no success."""
    box = "{name: my_box, kind: box, dimensions: [0.09, 0.05, 0.03], mass: 0.1, mu: 0.6}"
    scenario = load_scenario(filename=DIAGRAMS_DIR / "flip.yaml", scenario_text=(
        "{policy: teacher, random_seed: 3, simulation_duration: 0.3, "
        f"flip: {{items: [{box}], camera: {{enabled: false}}}}}}"))
    scene = draw_flip_scene(scenario, np.random.default_rng(3))
    half = RigidTransform([0.0, 0.0, 0.015])  # the box's middle, above its origin on the table
    over = scene.X_WI @ half @ RigidTransform(RotationMatrix.MakeXRotation(np.pi)) @ half.inverse()
    finger = RigidTransform(RotationMatrix(np.diag([1.0, -1.0, -1.0])),
                            scene.X_WI.translation() + [0.0, 0.0, 0.08])
    outcomes = {}
    for name, X_WI in (("over", over), ("lying", scene.X_WI)):
        scenario.flip.takeover = FlipTakeoverConfig(
            time=1.0, tool_pose=transform_pose(finger), item_pose=transform_pose(X_WI),
            fixture_pose=transform_pose(scene.X_WF))
        diagram, episode = build_teacher_diagram(scenario.validate(), tmp_path / name)
        simulator = Simulator(diagram)
        simulator.AdvanceTo(0.3)
        outcomes[name] = episode.summarize(simulator.get_context())
    assert outcomes["over"]["rotation_deg"] > 175.0
    assert not outcomes["over"]["success"] and outcomes["over"]["failure"] == "overturned"
    assert outcomes["lying"]["rotation_deg"] < 2.0 and outcomes["lying"]["failure"] != "overturned"


@pytest.mark.parametrize("angles", ["{success_deg: 150}", "{overturn_deg: 181}"])
def test_success_and_overturn_angles_must_be_in_order(angles):
    with pytest.raises(UserError, match="success_deg < overturn_deg"):
        load_scenario(filename=DIAGRAMS_DIR / "flip.yaml",
                      scenario_text=f"{{flip: {angles}}}").validate()
