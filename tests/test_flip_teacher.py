"""The flipping teacher's plan, stepped by hand: when it lets go of an item that has turned."""

from __future__ import annotations

import dataclasses
import types

import numpy as np
import pytest
from pydrake.math import RigidTransform

from acp_drake.config import DIAGRAMS_DIR, load_scenario
from acp_drake.errors import UserError
from acp_drake.tasks.flip_objects import TRAIN_ITEMS, rotate_about_pivot
from acp_drake.tasks.flip_teacher import FlipGeometry, FlipPlan, FlipStyle

WEDGE = next(item for item in TRAIN_ITEMS if item.name == "cheese_wedge")
STYLE = FlipStyle(pivot_force=5.0, pivot_speed=0.05, slide_force=4.0, offset=0.0)
ITEM, FIXTURE = 0, 1


def _plan(release_rest_time: float) -> FlipPlan:
    return FlipPlan(WEDGE, STYLE, item_body_index=ITEM, fixture_body_index=FIXTURE,
                    R_WI0=np.eye(3), p_WI0=np.zeros(3), slide_first=False, release_deg=85.0,
                    on_force=1.0, tool_rotation=np.eye(3), release_rest_time=release_rest_time)


def _pivoting(best_deg: float, best_time: float) -> np.ndarray:
    """A plan state in the pivot phase whose best rotation so far came at best_time."""
    state = _plan(0.0).initial_state()
    state[FlipPlan.PHASE], state[FlipPlan.T0] = FlipPlan.PIVOT, 0.0
    state[FlipPlan.BEST], state[FlipPlan.T_BEST] = best_deg, best_time
    state[FlipPlan.T_FELT] = best_time
    return state


def _obs(t: float, rotation_deg: float):
    """The finger on the far face of the wedge turned by rotation_deg, pushing with 5 N."""
    X_WI = rotate_about_pivot(RigidTransform(), rotation_deg)
    p_face = X_WI @ FlipGeometry.of(WEDGE, 0.0).contact
    return types.SimpleNamespace(time=t, X_WT=RigidTransform(p_face), V_WT=np.zeros(6),
                                 contact_force_W=np.array([0.0, 0.0, -5.0]),
                                 body_poses=[X_WI, RigidTransform()], task_info=np.zeros(0))


def test_without_a_rest_time_the_teacher_lets_go_at_the_release_angle():
    state, _ = _plan(0.0).step(_pivoting(84.0, best_time=1.0), _obs(1.2, 85.5))
    assert state[FlipPlan.PHASE] == FlipPlan.RELEASE


def _holding(plan: FlipPlan, t: float = 1.2, rotation: float = 85.5):
    """The plan's state and target once its item has turned past the release angle at t."""
    state, target = plan.step(_pivoting(84.0, best_time=1.0), _obs(t, rotation))
    assert state[FlipPlan.PHASE] == FlipPlan.HOLD
    return state, target


def test_the_holding_finger_stops_dragging_and_keeps_pushing():
    plan = _plan(0.5)
    state, _ = _holding(plan)
    held = state[FlipPlan.POINT].copy()
    obs = _obs(1.3, 85.8)
    obs.X_WT = RigidTransform(held + [0.0, 0.0, 0.001])  # the finger slipped up a little
    state, target = plan.step(state, obs)
    assert state[FlipPlan.PHASE] == FlipPlan.HOLD
    np.testing.assert_allclose(target.position, held)  # no lead up the face: it holds
    assert np.linalg.norm(target.velocity) == 0.0
    assert target.normal_force == pytest.approx(STYLE.pivot_force)  # still pushing


def test_a_weak_first_try_pushes_less_and_its_retry_as_usual():
    weak = dataclasses.replace(STYLE, first_push_scale=0.2)
    plan = FlipPlan(WEDGE, weak, item_body_index=ITEM, fixture_body_index=FIXTURE,
                    R_WI0=np.eye(3), p_WI0=np.zeros(3), slide_first=False, release_deg=85.0,
                    on_force=1.0, tool_rotation=np.eye(3))
    state = _pivoting(10.0, best_time=1.0)
    _, first = plan.step(state.copy(), _obs(1.2, 10.0))
    assert first.normal_force == pytest.approx(0.2 * STYLE.pivot_force)  # ramp done at 0.5 s
    state, _ = plan.step(state, _obs(2.6, 10.0))  # no progress for 1.6 s: back off
    assert state[FlipPlan.PHASE] == FlipPlan.BACK_OFF and state[FlipPlan.RETRIES] == 1
    state[FlipPlan.PHASE], state[FlipPlan.T0] = FlipPlan.PIVOT, 2.6
    state[FlipPlan.T_BEST] = state[FlipPlan.T_FELT] = 2.6
    _, retry = plan.step(state, _obs(3.2, 10.0))
    assert retry.normal_force == pytest.approx(1.3 * STYLE.pivot_force)


@pytest.mark.parametrize("rotation", [85.5, 86.4])  # less than a degree past the best
def test_the_teacher_lets_go_once_the_item_has_rested(rotation):
    plan = _plan(0.5)
    state, _ = _holding(plan)
    state, _ = plan.step(state, _obs(1.6, rotation))
    assert state[FlipPlan.PHASE] == FlipPlan.HOLD
    state, _ = plan.step(state, _obs(1.75, rotation))
    assert state[FlipPlan.PHASE] == FlipPlan.RELEASE


def test_an_item_still_turning_restarts_the_rest():
    plan = _plan(0.5)
    state, _ = _holding(plan)
    state, _ = plan.step(state, _obs(1.5, 87.0))
    assert state[FlipPlan.BEST] == pytest.approx(87.0) and state[FlipPlan.T_BEST] == 1.5
    state, _ = plan.step(state, _obs(1.8, 87.0))
    assert state[FlipPlan.PHASE] == FlipPlan.HOLD
    state, _ = plan.step(state, _obs(2.0, 87.0))
    assert state[FlipPlan.PHASE] == FlipPlan.RELEASE


def test_a_held_item_that_falls_back_is_lifted_again():
    plan = _plan(0.5)
    state, _ = _holding(plan)
    state, _ = plan.step(state, _obs(1.4, 78.0))
    assert state[FlipPlan.PHASE] == FlipPlan.PIVOT and state[FlipPlan.RETRIES] == 0


def test_a_holding_teacher_does_not_back_off_from_a_resting_item():
    """While it holds, no progress means rest, not a lost item to try again."""
    plan = _plan(5.0)
    state, _ = _holding(plan)
    state, _ = plan.step(state, _obs(3.5, 85.5))  # 2.3 s without progress
    assert state[FlipPlan.PHASE] == FlipPlan.HOLD and state[FlipPlan.RETRIES] == 0


@pytest.mark.parametrize("value", ["-0.5", ".inf"])
def test_a_bad_rest_time_is_a_users_error(value):
    with pytest.raises(UserError, match="flip.release_rest_time"):
        load_scenario(filename=DIAGRAMS_DIR / "flip.yaml",
                      scenario_text=f"{{flip: {{release_rest_time: {value}}}}}")
