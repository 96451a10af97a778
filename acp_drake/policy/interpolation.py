"""Interpolation between waypoints: positions linearly, orientations by slerp (pure numpy)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from acp_drake.control.rotations import quat_normalize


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
