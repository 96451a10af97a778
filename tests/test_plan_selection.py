"""Choosing among sampled plans: the medoid for "consensus", the plan nearest the one it
replaces over the waypoints both cover for "coherent", the sum of the two distances for
"coherent_consensus", and the fall-backs."""

from __future__ import annotations

import numpy as np
import pytest

from acp_drake.policy.plan_selection import (
    coherent_consensus_index,
    coherent_index,
    consensus_index,
    plan_positions,
    select_plan,
)


def plans_at(offsets_x, horizon: int = 6, arms: int = 1) -> dict[str, np.ndarray]:
    """Plans (N, arms, H, 7) along z, each shifted by its offset along x; the virtual target
    1 cm below the reference."""
    n = len(offsets_x)
    ref = np.zeros((n, arms, horizon, 7))
    ref[..., 3] = 1.0
    ref[..., 2] = 0.01 * np.arange(horizon)
    ref[..., 0] += np.asarray(offsets_x, dtype=float)[:, None, None]
    virt = ref.copy()
    virt[..., 2] -= 0.01
    return {"reference_pose": ref, "virtual_target": virt}


def test_positions_take_reference_and_virtual_target():
    plans = plans_at([0.0, 0.02])
    points = plan_positions(plans["reference_pose"], plans["virtual_target"])
    assert points.shape == (2, 1, 6, 2, 3)
    assert np.allclose(points[1, 0, 3], [[0.02, 0.0, 0.03], [0.02, 0.0, 0.02]])


def test_consensus_is_the_medoid():
    plans = plans_at([0.0, 0.01, 0.05])
    assert select_plan(plans, "consensus") == 1  # summed gaps 6, 5 and 9 cm
    assert select_plan(plans_at([0.05, 0.0, 0.01, 0.012]), "consensus") == 2


def test_coherent_follows_the_replaced_plan_even_against_the_majority():
    plans = plans_at([0.0, 0.01, 0.05])
    previous = {key: value[0, :, :4] for key, value in plans_at([0.048]).items()}
    assert select_plan(plans, "coherent", previous) == 2
    assert select_plan(plans, "consensus", previous) == 1  # consensus ignores it


def test_coherent_compares_only_the_waypoints_both_plans_cover():
    plans = plans_at([0.0, 0.03])
    plans["reference_pose"][0, :, 2:, 0] = 0.2  # plan 0 matches for 2 waypoints, then leaves
    plans["virtual_target"][0, :, 2:, 0] = 0.2
    previous = {key: value[0, :, :2] for key, value in plans_at([0.0]).items()}
    assert select_plan(plans, "coherent", previous) == 0
    longer = {key: value[0, :, :4] for key, value in plans_at([0.0]).items()}
    assert select_plan(plans, "coherent", longer) == 1  # over 4 waypoints plan 1 is nearer


def test_coherent_consensus_weighs_the_replaced_plan_against_the_others():
    plans = plans_at([0.0, 0.01, 0.02, 0.03, 0.08])
    previous = {key: value[0, :, :4] for key, value in plans_at([0.07]).items()}
    assert select_plan(plans, "coherent", previous) == 4  # 1 cm from the replaced plan
    assert select_plan(plans, "consensus", previous) == 2  # the medoid
    # coherence 7 / 6 / 5 / 4 / 1 cm plus mean distance to the others
    # 3.5 / 2.75 / 2.5 / 2.75 / 6.5 cm: 10.5 / 8.75 / 7.5 / 6.75 / 7.5 cm
    assert select_plan(plans, "coherent_consensus", previous) == 3


def test_fall_backs_and_errors():
    plans = plans_at([0.0, 0.01, 0.05])
    points = plan_positions(plans["reference_pose"], plans["virtual_target"])
    assert select_plan(plans, "coherent") == consensus_index(points) == 1  # the first plan
    assert coherent_index(points, np.zeros((1, 0, 2, 3))) == 1  # nothing left of the old one
    assert select_plan(plans, "coherent_consensus") == 1
    assert coherent_consensus_index(points, np.zeros((1, 0, 2, 3))) == 1
    assert select_plan(plans_at([0.3]), "coherent", None) == 0  # one plan: itself
    with pytest.raises(ValueError, match="plan selection"):
        select_plan(plans, "best")
    with pytest.raises(ValueError, match="more than the horizon"):
        coherent_index(points, np.zeros((1, 7, 2, 3)))
    with pytest.raises(ValueError, match="more than the horizon"):
        coherent_consensus_index(points, np.zeros((1, 7, 2, 3)))
    two_arms = plans_at([0.0, 0.01, 0.05], arms=2)
    two_arms["reference_pose"][1, 1] += 1.0  # plan 1's second arm is far from the others
    two_arms["virtual_target"][1, 1] += 1.0
    assert select_plan(two_arms, "consensus") == 0
