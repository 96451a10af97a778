"""The policy's action and pose features <-> poses, virtual targets and stiffness (pure numpy).

Per arm and waypoint ACP predicts 19 numbers (paper sec. III-D): the reference pose (position 3
+ 6-D rotation), the virtual target (position 3 + 6-D rotation) and the scalar stiffness k.
The baselines (`stiff`, `compliant`) predict the reference pose only (9 numbers); they are
executed with the virtual target at the reference and a uniform stiffness.

* Poses are 7-vectors [x, y, z, qw, qx, qy, qz] in world.
* The 6-D rotation is the first two COLUMNS of the rotation matrix (the tool's x and y axes in
  the reference frame), `acp_drake.control.rotations.rotation_6d_from_matrix`; it is turned back
  into a rotation by Gram-Schmidt.
* The reference pose is RELATIVE to the arm's pose when observed: T_rel = T_obs^-1 T, i.e.
  position and rotation in the observed tool frame (as in UMI and the authors' code).
* The virtual target has three encodings (`VIRTUAL_TARGET_ENCODINGS`):
  - "observed": relative to the observed pose, like the reference (the authors' code). Its
    offset from the reference, a few mm, is then the difference of two features that each span
    centimetres, so small errors in either are large errors in the force k |vt - ref|.
  - "offset": relative to the waypoint's own reference pose, T_ref^-1 T_vt: the offset is its
    own feature, normalised over its own (mm) range.
  - "force": as "offset", but the position is the spring force k (vt - ref) in the reference
    frame [N], so that the executed force does not depend on how well k and the offset pair.
* Several arms are concatenated along the last axis, arm 0 first.

Every function is vectorised over leading batch dimensions.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from acp_drake.control.compliance import decode_compliance
from acp_drake.control.rotations import (
    matrix_from_rotation_6d,
    matrix_to_quat,
    quat_to_matrix,
    rotation_6d_from_matrix,
)

__all__ = [
    "VIRTUAL_TARGET_ENCODINGS",
    "absolute_pose",
    "action_position_mask",
    "action_rotation_mask",
    "decode_actions",
    "encode_actions",
    "pose_features",
    "pose_features_dim",
    "pose_features_rotation_mask",
    "pose_from_9d",
    "pose_to_9d",
    "relative_pose",
    "stiffness_matrices",
]


VIRTUAL_TARGET_ENCODINGS = ("observed", "offset", "force")
# Below this k [N/m] a "force" encoding is decoded as if k were this: the offset f / k stays
# finite (the labels' k is at least a few hundred N/m).
_FORCE_DECODE_MIN_K = 1.0


def _split(pose: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    pose = np.asarray(pose, dtype=float)
    if pose.ndim < 1 or pose.shape[-1] != 7:
        raise ValueError(f"pose must have shape (..., 7), got {pose.shape}")
    return pose[..., :3], quat_to_matrix(pose[..., 3:])


def _join(p: NDArray[np.float64], R: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.concatenate([p, matrix_to_quat(R)], axis=-1)


def pose_to_9d(pose: ArrayLike) -> NDArray[np.float64]:
    """(..., 9): position then the 6-D rotation (first two columns of R)."""
    p, R = _split(pose)
    return np.concatenate([p, rotation_6d_from_matrix(R)], axis=-1)


def pose_from_9d(x: ArrayLike) -> NDArray[np.float64]:
    """(..., 7) pose from (..., 9) features; the rotation by Gram-Schmidt (w >= 0)."""
    x = np.asarray(x, dtype=float)
    if x.ndim < 1 or x.shape[-1] != 9:
        raise ValueError(f"9-D pose must have shape (..., 9), got {x.shape}")
    return _join(x[..., :3], matrix_from_rotation_6d(x[..., 3:]))


def relative_pose(pose: ArrayLike, base: ArrayLike) -> NDArray[np.float64]:
    """T_base^-1 T (..., 7): `pose` expressed in the frame `base` (both world poses)."""
    p, R = _split(pose)
    pb, Rb = _split(base)
    Rt = np.swapaxes(Rb, -1, -2)
    return _join(np.einsum("...ij,...j->...i", Rt, p - pb), Rt @ R)


def absolute_pose(rel: ArrayLike, base: ArrayLike) -> NDArray[np.float64]:
    """T_base T_rel (..., 7): the world pose of `rel`, which is expressed in `base`."""
    p, R = _split(rel)
    pb, Rb = _split(base)
    return _join(pb + np.einsum("...ij,...j->...i", Rb, p), Rb @ R)


def _check_encoding(encoding: str) -> None:
    if encoding not in VIRTUAL_TARGET_ENCODINGS:
        raise ValueError(f"virtual-target encoding must be one of {VIRTUAL_TARGET_ENCODINGS}, "
                         f"got {encoding!r}")


def encode_actions(reference: ArrayLike, observed: ArrayLike, virtual: ArrayLike | None = None,
                   k: ArrayLike | None = None, encoding: str = "observed",
                   ) -> NDArray[np.float64]:
    """Action features (..., H, 19) from world reference (..., H, 7), virtual target (..., H, 7)
    and k (..., H), the reference relative to the observed pose (..., 7) and the virtual target
    by `encoding` (module doc); (..., H, 9) without virtual/k."""
    _check_encoding(encoding)
    observed = np.asarray(observed, dtype=float)[..., None, :]
    reference = np.asarray(reference, dtype=float)
    parts = [pose_to_9d(relative_pose(reference, observed))]
    if virtual is not None:
        if k is None:
            raise ValueError("k is needed with a virtual target")
        k = np.asarray(k, dtype=float)
        base = observed if encoding == "observed" else reference
        virtual_9d = pose_to_9d(relative_pose(virtual, base))
        if encoding == "force":
            virtual_9d[..., :3] *= k[..., None]
        parts += [virtual_9d, k[..., None]]
    return np.concatenate(parts, axis=-1)


def decode_actions(action: ArrayLike, observed: ArrayLike,
                   uniform_stiffness: float | None = None, encoding: str = "observed",
                   ) -> dict[str, NDArray[np.float64]]:
    """World `reference_pose` (..., H, 7), `virtual_target` (..., H, 7) and `stiffness` k
    (..., H) from one arm's actions (..., H, 19), relative to `observed` (..., 7), the virtual
    target by `encoding`. Baseline actions (..., H, 9) need `uniform_stiffness`: the virtual
    target is then the reference."""
    _check_encoding(encoding)
    a = np.asarray(action, dtype=float)
    observed = np.asarray(observed, dtype=float)[..., None, :]
    reference = absolute_pose(pose_from_9d(a[..., :9]), observed)
    if a.shape[-1] == 19:
        k = np.maximum(a[..., 18], 0.0)
        virtual_9d = a[..., 9:18].copy()
        if encoding == "force":
            virtual_9d[..., :3] /= np.maximum(k, _FORCE_DECODE_MIN_K)[..., None]
        base = observed if encoding == "observed" else reference
        virtual = absolute_pose(pose_from_9d(virtual_9d), base)
    elif a.shape[-1] == 9:
        if uniform_stiffness is None:
            raise ValueError("reference-only actions need uniform_stiffness")
        virtual = reference.copy()
        k = np.full(a.shape[:-1], float(uniform_stiffness))
    else:
        raise ValueError(f"an arm's action has 19 or 9 numbers, got {a.shape[-1]}")
    return {"reference_pose": reference, "virtual_target": virtual, "stiffness": k}


def stiffness_matrices(decoded: dict[str, NDArray[np.float64]], k_high: float = 5000.0,
                       ) -> NDArray[np.float64]:
    """Full 3 x 3 stiffness (..., H, 3, 3) of decoded waypoints, by the station's decoding
    (`decode_compliance`): a baseline (virtual = reference) gets k_high I, so pass its uniform k
    as k_high."""
    _, K = decode_compliance(decoded["reference_pose"], decoded["virtual_target"],
                             decoded["stiffness"], k_high=k_high)
    return K


def pose_features_dim(n_poses: int, absolute: bool) -> int:
    """Length of `pose_features` for one arm."""
    return 9 * (n_poses + int(absolute))


def pose_features(poses: ArrayLike, absolute: bool = True) -> NDArray[np.float64]:
    """Observation features (..., 9 T [+ 9]) of one arm's pose history (..., T, 7), oldest first:
    each pose relative to the newest, then (if `absolute`) the newest pose in world."""
    poses = np.asarray(poses, dtype=float)
    rel = pose_to_9d(relative_pose(poses, poses[..., -1:, :]))
    parts = [rel.reshape(rel.shape[:-2] + (-1,))]
    if absolute:
        parts.append(pose_to_9d(poses[..., -1, :]))
    return np.concatenate(parts, axis=-1)


def action_rotation_mask(n_arms: int, per_arm: int) -> NDArray[np.bool_]:
    """True for the 6-D rotation entries of an action vector (left unnormalised)."""
    arm = np.zeros(per_arm, dtype=bool)
    arm[3:9] = True
    if per_arm == 19:
        arm[12:18] = True
    return np.tile(arm, n_arms)


def action_position_mask(n_arms: int, per_arm: int,
                         virtual_target_encoding: str = "observed") -> NDArray[np.bool_]:
    """True for the action entries that are positions relative to the observed pose [m]: the
    reference's, and the virtual target's where it is encoded "observed" (its "offset" spans
    millimetres and its "force" is in newtons)."""
    arm = np.zeros(per_arm, dtype=bool)
    arm[0:3] = True
    if per_arm == 19 and virtual_target_encoding == "observed":
        arm[9:12] = True
    return np.tile(arm, n_arms)


def pose_features_rotation_mask(n_arms: int, n_poses: int, absolute: bool) -> NDArray[np.bool_]:
    """True for the 6-D rotation entries of the concatenated pose features."""
    one = np.tile(np.r_[np.zeros(3, bool), np.ones(6, bool)], n_poses + int(absolute))
    return np.tile(one, n_arms)
