"""Interpolating compliant waypoints (acp_drake.policy.interpolation): k geometrically, the
spring force linearly, waypoint 1 exactly at alpha 1; the cross-fade weights."""

from __future__ import annotations

import numpy as np
import pytest

from acp_drake.policy.interpolation import crossfade_weights, interpolate_compliant

Z_DOWN = [0.0, 1.0, 0.0, 0.0]  # tool z pointing down: a 180 degree turn about x


def pose(x: float, z: float, quat=Z_DOWN) -> np.ndarray:
    return np.array([x, 0.0, z, *quat])


def test_weights_ramp_then_hold_at_one():
    assert np.allclose(crossfade_weights(3, 6), [0.25, 0.5, 0.75, 1.0, 1.0, 1.0])
    assert np.allclose(crossfade_weights(0, 4), 1.0)
    with pytest.raises(ValueError, match="cross-fade steps"):
        crossfade_weights(-1, 4)


def test_half_way_blends_k_geometrically_and_the_spring_force_linearly():
    # Old: holding 6 N (k 200, virtual target 3 cm below); new: k 1800, 2 mm below, 3.6 N.
    old_ref, new_ref = pose(0.50, 0.20), pose(0.52, 0.20)
    old_vt, new_vt = pose(0.50, 0.17), pose(0.52, 0.198)
    ref, vt, k = interpolate_compliant(old_ref, old_vt, 200.0, new_ref, new_vt, 1800.0, 0.5)
    assert k == pytest.approx(600.0)
    assert ref[:3] == pytest.approx([0.51, 0.0, 0.20])
    force = k * (vt[:3] - ref[:3])
    assert force == pytest.approx([0.0, 0.0, -0.5 * (6.0 + 3.6)])  # 4.8 N, not 1800 * 1.5 cm
    assert np.allclose(vt[3:], Z_DOWN)


def test_weight_one_is_the_new_plan_and_zero_the_old():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(2, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    old = (pose(0.4, 0.1, q[0]), pose(0.41, 0.1, q[0]), 3000.0)
    new = (pose(0.5, 0.2, q[1]), pose(0.5, 0.18, q[1]), 250.0)
    ref, vt, k = interpolate_compliant(*old, *new, np.array(1.0))
    assert np.array_equal(ref, new[0]) and np.array_equal(vt, new[1]) and k == 250.0
    ref, vt, k = interpolate_compliant(*old, *new, np.array(0.0))
    assert np.allclose(ref[:3], old[0][:3]) and np.allclose(vt[:3], old[1][:3])
    assert abs(np.dot(ref[3:], q[0])) == pytest.approx(1.0) and k == pytest.approx(3000.0)


def test_vectorised_over_arms_and_waypoints():
    H = 4
    old_ref = np.tile(pose(0.5, 0.2), (2, H, 1))
    new_ref = np.tile(pose(0.6, 0.2), (2, H, 1))
    w = crossfade_weights(3, H)
    ref, vt, k = interpolate_compliant(old_ref, old_ref, np.full((2, H), 5000.0), new_ref, new_ref,
                             np.full((2, H), 5000.0), w)
    assert ref.shape == vt.shape == (2, H, 7) and k.shape == (2, H)
    assert np.allclose(ref[0, :, 0], 0.5 + 0.1 * w)
    assert np.allclose(vt, ref) and np.allclose(k, 5000.0)
