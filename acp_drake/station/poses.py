"""Poses as the station's ports carry them, [x, y, z, qw, qx, qy, qz], and as RigidTransforms."""

from __future__ import annotations

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform


def pose_transform(pose) -> RigidTransform:
    """[x, y, z, qw, qx, qy, qz] as a RigidTransform (the quaternion normalised)."""
    q = np.asarray(pose[3:7], dtype=float)
    return RigidTransform(Quaternion(q / np.linalg.norm(q)), np.asarray(pose[:3], dtype=float))


def transform_pose(X: RigidTransform) -> list[float]:
    """A RigidTransform as [x, y, z, qw, qx, qy, qz]."""
    return [float(v) for v in (*X.translation(), *X.rotation().ToQuaternion().wxyz())]
