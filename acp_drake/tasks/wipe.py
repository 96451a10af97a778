"""The bimanual vase-wiping scene: a random vase with a random mark, placed between two arms.

Arm 0 (the right arm) wipes; arm 1 (the left arm) holds the vase by pressing its sponge
against it. The mark faces the wiping arm on the vase's upper part. Mark cells are thin visual
patches on the vase (seen by the wrist cameras and Meshcat) whose roles are removed when the
physics wipes them (see MarkCleaner).
"""

from __future__ import annotations

import dataclasses as dc
import math
from pathlib import Path

import numpy as np
from pydrake.geometry import Box, GeometryId
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.parsing import AddModel, ModelDirective
from pydrake.multibody.plant import MultibodyPlant

from acp_drake.cli import write_atomically
from acp_drake.config import WipeTaskConfig
from acp_drake.errors import UserError
from acp_drake.tasks.vase import (
    MarkGrid,
    VaseShape,
    make_mark,
    random_vase,
    surface_frame,
    write_vase_obj,
)

MARK_SIZE_OF_SCENARIO = {"train": "random", "small_mark": "small", "large_mark": "large",
                         "perturb_before_contact": "small", "perturb_after_contact": "small"}
VASE_MODEL = "vase"
# The vase's foot: a thin compliant disc under the base [m], [Pa].
FOOT_THICKNESS, FOOT_PROTRUSION, FOOT_MODULUS = 0.004, 0.0005, 5e6
FOOT_RADIUS_FRACTION = 0.9  # of the vase's base radius
# The foot's tetrahedra [m]: at 0.01 its patch on the table was ~265 contact polygons, each a
# contact-solver constraint; 0.03 gives ~90 with the same outcome (0.05 changed outcomes).
FOOT_RESOLUTION = 0.03


@dc.dataclass
class WipeScene:
    """One episode's draw: the vase, its pose, its mark and the teacher's style."""

    shape: VaseShape
    X_WV: RigidTransform
    mark: MarkGrid
    press_force: float
    stroke_speed: float
    # The share of the mark's dirty arc the teacher's first stroke covers (1: all of it).
    first_stroke_reach: float = 1.0
    mark_geometry: dict[tuple[int, int], GeometryId] = dc.field(default_factory=dict)
    mark_initial: MarkGrid | None = None  # a copy of the mark as drawn, for the metrics

    def directives(self, folder: Path, config: WipeTaskConfig) -> list[ModelDirective]:
        """Writes the vase model into `folder` and returns the directive that adds it."""
        obj = write_vase_obj(self.shape, folder / "vase.obj")
        sdf = folder / "vase.sdf"
        write_atomically(sdf, vase_sdf_text(self.shape, obj.name, config))
        return [ModelDirective(add_model=AddModel(file=f"file://{sdf}", name=VASE_MODEL))]

    def add_mark_geometry(self, plant: MultibodyPlant) -> None:
        """Registers one thin visual patch per dirty mark cell on the vase body (pre-Finalize)."""
        body = plant.GetBodyByName(VASE_MODEL, plant.GetModelInstanceByName(VASE_MODEL))
        rows, cols = np.nonzero(self.mark.dirty)
        frames = surface_frame(self.shape, self.mark.theta[cols], self.mark.z[rows])
        rgba = np.asarray(self.mark.rgba, dtype=float)
        for (i, j), X in zip(zip(rows, cols, strict=True), frames, strict=True):
            X = X.copy()
            X[:3, 3] += X[:3, 2] * 0.0006  # just outside the surface
            shape = Box(float(self.mark.width[i]) * 1.02, float(self.mark.length[i]) * 1.02,
                        0.0004)
            self.mark_geometry[(int(i), int(j))] = plant.RegisterVisualGeometry(
                body, RigidTransform(X), shape, f"mark_{i}_{j}", rgba)


def draw_scene(config: WipeTaskConfig, rng: np.random.Generator) -> WipeScene:
    """A random vase (or the config's own), pose, mark (facing the wiping arm at -y) and
    teacher style. A user's vase leaves the other draws as they are for the same seed."""
    shape = random_vase(rng)
    if config.vase_radii:
        try:
            shape = VaseShape(config.vase_height, tuple(config.vase_radii))
        except ValueError as e:
            raise UserError(f"wipe.vase_height / wipe.vase_radii: {e}") from None
    xy = np.asarray(config.vase_position) + rng.uniform(-1, 1, 2) * config.position_jitter
    yaw = float(rng.uniform(-1, 1) * config.yaw_jitter)
    X_WV = RigidTransform(RollPitchYaw(0.0, 0.0, yaw), [xy[0], xy[1], 0.0])
    mark = make_mark(shape, rng, MARK_SIZE_OF_SCENARIO[config.scenario],
                     theta_centre=-math.pi / 2 - yaw)
    press_force = float(rng.uniform(*config.press_force))
    stroke_speed = float(rng.uniform(*config.stroke_speed))
    reach = 1.0
    if config.short_first_stroke_share > 0.0:  # drawn last, and only then: the scene as before
        short = rng.uniform() < config.short_first_stroke_share
        reach_drawn = float(rng.uniform(*config.short_first_stroke_reach))
        reach = reach_drawn if short else 1.0
    return WipeScene(shape=shape, X_WV=X_WV, mark=mark,
                     mark_initial=dc.replace(mark, dirty=mark.dirty.copy()),
                     press_force=press_force, stroke_speed=stroke_speed,
                     first_stroke_reach=reach)


def draw_push_force(config: WipeTaskConfig, rng: np.random.Generator) -> np.ndarray:
    """The perturbation scenarios' push on the vase [N, world], drawn right after the scene:
    horizontal, `push_force` strong, within 30 degrees of +x or of -x, i.e. along or against
    the strokes, which cross the mark (facing -y) with increasing vase angle, towards +x."""
    angle = rng.uniform(-math.pi / 6, math.pi / 6) + (0.0 if rng.uniform() < 0.5 else math.pi)
    return config.push_force * np.array([math.cos(angle), math.sin(angle), 0.0])


def push_bearing_deg(scene: WipeScene, force_W: np.ndarray) -> float:
    """The push's horizontal direction at the mark's centre [deg, in (-180, 180]]: 0 along the
    strokes' way across it (increasing vase angle), 90 towards the wiping arm (the mark's
    outward normal), 180 against the strokes, -90 towards the holding arm's side."""
    mark = scene.mark
    x_V = surface_frame(scene.shape, mark.theta_centre, 0.5 * (mark.z0 + mark.z1))[:3, 0]
    along = scene.X_WV.rotation().matrix() @ x_V  # the surface frame's horizontal x axis
    out = np.cross(along, [0.0, 0.0, 1.0])  # horizontal, away from the vase's axis
    return float(np.degrees(math.atan2(float(force_W @ out), float(force_W @ along))))


def foot_radius(shape: VaseShape) -> float:
    """The radius of the vase's foot [m]: the lever of the weight that keeps it standing."""
    return FOOT_RADIUS_FRACTION * float(shape.radius(0.0))


def vase_sdf_text(shape: VaseShape, obj_name: str, config: WipeTaskConfig) -> str:
    """A free rigid-hydroelastic vase: the closed mesh for visual and collision, mass
    properties of the solid of revolution, and a stiff compliant foot just below the base.

    The foot makes the vase stand on a pressure patch rather than the single point of a
    rigid-rigid fallback contact: a patch has torsional friction, so the wiping drag does not
    spin the vase about its axis."""
    z = np.linspace(0.0, shape.height, 200)
    r2 = shape.radius(z) ** 2
    volume = np.trapezoid(np.pi * r2, z)
    z_com = np.trapezoid(np.pi * r2 * z, z) / volume
    rho = config.vase_mass / volume
    izz = np.trapezoid(0.5 * np.pi * rho * r2**2, z)
    ixx = np.trapezoid(np.pi * rho * r2 * (r2 / 4.0 + (z - z_com) ** 2), z)
    mu = config.vase_mu
    return f"""<?xml version="1.0"?>
<sdf version="1.9">
  <model name="{VASE_MODEL}">
    <link name="{VASE_MODEL}">
      <inertial>
        <pose>0 0 {z_com:.6f} 0 0 0</pose>
        <mass>{config.vase_mass}</mass>
        <inertia><ixx>{ixx:.8f}</ixx><iyy>{ixx:.8f}</iyy><izz>{izz:.8f}</izz>
          <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia>
      </inertial>
      <visual name="body">
        <geometry><mesh><uri>{obj_name}</uri></mesh></geometry>
        <material><diffuse>0.92 0.9 0.85 1</diffuse></material>
      </visual>
      <collision name="body">
        <geometry><mesh><uri>{obj_name}</uri></mesh></geometry>
        <drake:proximity_properties>
          <drake:rigid_hydroelastic/>
          <drake:mu_dynamic>{mu}</drake:mu_dynamic>
          <drake:mu_static>{mu}</drake:mu_static>
        </drake:proximity_properties>
      </collision>
      <collision name="foot">
        <pose>0 0 {FOOT_THICKNESS / 2 - FOOT_PROTRUSION:.6f} 0 0 0</pose>
        <geometry><cylinder><radius>{foot_radius(shape):.6f}</radius>
          <length>{FOOT_THICKNESS}</length></cylinder></geometry>
        <drake:proximity_properties>
          <drake:compliant_hydroelastic/>
          <drake:hydroelastic_modulus>{FOOT_MODULUS:.3g}</drake:hydroelastic_modulus>
          <drake:mesh_resolution_hint>{FOOT_RESOLUTION}</drake:mesh_resolution_hint>
          <drake:hunt_crossley_dissipation>5.0</drake:hunt_crossley_dissipation>
          <drake:mu_dynamic>{mu}</drake:mu_dynamic>
          <drake:mu_static>{mu}</drake:mu_static>
        </drake:proximity_properties>
      </collision>
    </link>
  </model>
</sdf>
"""
