"""Interpolation between waypoints and between plans (pure numpy).

Poses: positions linearly, orientations by slerp. Compliant waypoints (reference pose, virtual
target, k), `interpolate_compliant`: the reference pose as a pose, k geometrically (it spans
200 to 5000 N/m) and the spring force k (virtual - reference) linearly, the virtual target then
placed at reference + force / k (its orientation slerped). Interpolating the two poses and
holding k instead, as the authors' code does, commands up to k_next |virtual - reference|
half-way while k rises: between a 6 N hold at 200 N/m (virtual target 3 cm deep) and a 4 N
waypoint at 2000 N/m, 2000 N/m x 1.6 cm = 32 N, where the forces of both waypoints are 6 N
or less. The same function cross-fades a new plan into the one it replaces
(`crossfade_weights`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from acp_drake.control.rotations import quat_normalize

# How a PolicySystem evaluates its commands between waypoints (module doc): "pose" holds k.
WAYPOINT_INTERPOLATIONS = ("pose", "force")


def slerp(q0: ArrayLike, q1: ArrayLike, alpha: ArrayLike) -> NDArray[np.float64]:
    """Spherical interpolation (..., 4) of unit quaternions [w x y z] along the shorter arc."""
    q0, q1 = quat_normalize(q0), quat_normalize(q1)
    alpha = np.asarray(alpha, dtype=float)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0.0, -q1, q1)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin = np.sin(theta)
    close = sin < 1e-6  # nearly equal: linear interpolation is exact enough
    safe = np.where(close, 1.0, sin)
    w0 = np.where(close, 1.0 - alpha, np.sin((1.0 - alpha) * theta) / safe)
    w1 = np.where(close, alpha, np.sin(alpha * theta) / safe)
    return quat_normalize(w0 * q0 + w1 * q1)


def interpolate_pose(p0: ArrayLike, p1: ArrayLike, alpha: ArrayLike) -> NDArray[np.float64]:
    """Pose (..., 7) a fraction `alpha` in [0, 1] of the way from p0 to p1 (..., 7)."""
    p0, p1 = np.asarray(p0, dtype=float), np.asarray(p1, dtype=float)
    a = np.clip(np.asarray(alpha, dtype=float), 0.0, 1.0)
    position = p0[..., :3] + a[..., None] * (p1[..., :3] - p0[..., :3])
    return np.concatenate([position, slerp(p0[..., 3:], p1[..., 3:], a)], axis=-1)


_MIN_K = 1.0  # k below this [N/m] is interpolated as this (log and division stay finite)


def interpolate_compliant(ref0: ArrayLike, virtual0: ArrayLike, k0: ArrayLike, ref1: ArrayLike,
                          virtual1: ArrayLike, k1: ArrayLike, alpha: ArrayLike,
                          ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(reference (..., 7), virtual target (..., 7), k (...)) a fraction `alpha` (...) of the
    way from waypoint 0 to waypoint 1 (module doc): the spring force is interpolated linearly
    and k geometrically, so the commanded force lies between the two waypoints' forces.
    `alpha` 1 gives waypoint 1 exactly."""
    a = np.clip(np.asarray(alpha, dtype=float), 0.0, 1.0)
    ref0, ref1 = np.asarray(ref0, dtype=float), np.asarray(ref1, dtype=float)
    virtual0, virtual1 = np.asarray(virtual0, dtype=float), np.asarray(virtual1, dtype=float)
    k1_raw = np.asarray(k1, dtype=float)
    k0, k1 = np.maximum(np.asarray(k0, dtype=float), _MIN_K), np.maximum(k1_raw, _MIN_K)
    reference = interpolate_pose(ref0, ref1, a)
    k = np.exp((1.0 - a) * np.log(k0) + a * np.log(k1))
    force = ((1.0 - a)[..., None] * k0[..., None] * (virtual0[..., :3] - ref0[..., :3])
             + a[..., None] * k1[..., None] * (virtual1[..., :3] - ref1[..., :3]))
    virtual = np.concatenate([reference[..., :3] + force / k[..., None],
                              slerp(virtual0[..., 3:], virtual1[..., 3:], a)], axis=-1)
    end = a >= 1.0  # exactly waypoint 1 there, without the round-off of the formula
    return (np.where(end[..., None], ref1, reference), np.where(end[..., None], virtual1, virtual),
            np.where(end, k1_raw, k))


def crossfade_weights(steps: int, horizon: int) -> NDArray[np.float64]:
    """Weights (horizon,) of a new plan at its waypoints 1..horizon when it is cross-faded over
    `steps` waypoints from the plan it replaces: j / (steps + 1) for j <= steps, then 1."""
    if steps < 0:
        raise ValueError(f"cross-fade steps must be >= 0, got {steps}")
    j = np.arange(1, horizon + 1, dtype=float)
    return np.minimum(j / (steps + 1), 1.0)
