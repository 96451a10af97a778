"""Meshcat markers of one arm's compliance: reference pose, virtual target, direction, K."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Box, Cylinder, Meshcat, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import Context, EventStatus, LeafSystem

from acp_drake.config import MeshcatMarkersConfig
from acp_drake.control.compliance import orthonormal_basis
from acp_drake.station.poses import pose_transform


class ComplianceMarkers(LeafSystem):
    """Publishes markers under /compliance/<arm> at a fixed period (recordable).

    Input ports: reference_pose (7), virtual_target (7), stiffness (9, row-major K).
    Markers: a yellow sphere at the reference pose, an orange cube at the virtual target (the
    paper's Fig. 2 colours), a red bar from reference to virtual target (the compliant
    direction), and a translucent stiffness ellipsoid at the reference whose semi-axes lie
    along K's eigenvectors with radii proportional to the eigenvalues (`ellipsoid_scale` metres
    at `k_ref` N/m): a flat ellipsoid means soft along its short axis.
    """

    def __init__(self, meshcat: Meshcat, arm_name: str, config: MeshcatMarkersConfig) -> None:
        super().__init__()
        self._meshcat, self._config = meshcat, config
        self._path = f"/compliance/{arm_name}"
        self._reference = self.DeclareVectorInputPort("reference_pose", 7)
        self._virtual = self.DeclareVectorInputPort("virtual_target", 7)
        self._stiffness = self.DeclareVectorInputPort("stiffness", 9)
        self.DeclarePeriodicPublishEvent(config.period, 0.0, self._publish)
        self.DeclareInitializationPublishEvent(self._publish)
        self.DeclareForcedPublishEvent(self._publish)
        p = self._path
        meshcat.SetObject(f"{p}/reference", Sphere(0.008), Rgba(1.0, 0.85, 0.1, 1.0))
        meshcat.SetObject(f"{p}/virtual_target", Box(0.014, 0.014, 0.014),
                          Rgba(1.0, 0.5, 0.0, 1.0))
        meshcat.SetObject(f"{p}/direction/unit/bar", Cylinder(0.002, 1.0),
                          Rgba(0.9, 0.1, 0.1, 1.0))
        meshcat.SetTransform(f"{p}/direction/unit/bar", RigidTransform([0.0, 0.0, 0.5]))
        meshcat.SetObject(f"{p}/ellipsoid/unit", Sphere(1.0), Rgba(0.2, 0.6, 1.0, 0.25))

    def _publish(self, context: Context) -> EventStatus:
        t = context.get_time()
        p, mc = self._path, self._meshcat
        reference = self._reference.Eval(context)
        virtual = self._virtual.Eval(context)
        K = self._stiffness.Eval(context).reshape(3, 3)
        X_ref = pose_transform(reference)
        mc.SetTransform(f"{p}/reference", X_ref, t)
        mc.SetTransform(f"{p}/virtual_target", pose_transform(virtual), t)
        d = virtual[:3] - reference[:3]
        length = float(np.linalg.norm(d))
        S = orthonormal_basis(d)  # first column along d
        R_dir = RotationMatrix(S[:, [1, 2, 0]])  # z along d
        mc.SetTransform(f"{p}/direction", RigidTransform(R_dir, reference[:3]), t)
        mc.SetProperty(f"{p}/direction/unit", "scale", [1.0, 1.0, max(length, 1e-6)], t)
        eigenvalues, eigenvectors = np.linalg.eigh(0.5 * (K + K.T))
        if np.linalg.det(eigenvectors) < 0:
            eigenvectors[:, 2] *= -1.0
        radii = np.maximum(eigenvalues, 0.0) / self._config.k_ref * self._config.ellipsoid_scale
        radii = np.maximum(radii, 0.002)
        mc.SetTransform(f"{p}/ellipsoid",
                        RigidTransform(RotationMatrix(eigenvectors), reference[:3]), t)
        mc.SetProperty(f"{p}/ellipsoid/unit", "scale", radii.tolist(), t)
        return EventStatus.Succeeded()
