"""Items and the fixture of the item-flipping task: their specs, SDF models and placement.

A free, heavy fixture (a base block with a vertical wall) rests on the table; an item lies flat
against the wall, on the wall's -x side. The finger turns the item about its edge at the wall
until it stands up (success: rotation > 70 degrees). Pressing down and pushing towards the wall
only jams a flat item whose face is flush with the wall (the wall blocks a turn about the bottom
edge, and about the top edge both forces turn it the wrong way); the far end must be lifted,
e.g. by the finger's friction dragging up its far face. A box or cylinder then turns about its
top +x edge, its bottom edge sliding off the wall; a prism (thin edge at the wall) turns about
that edge.

**Item frame I** (every kind): z up, y along the pivot edge, +x towards the wall. The origin is
the middle of the pivot edge, the bottom edge on the +x side, so the item occupies x <= 0 and
z >= 0 and rests on the table with X_WI at z = 0, touching a wall at x = 0. Rotating the item
by +theta about its own y axis through the origin (`rotate_about_pivot`) lifts the -x end;
`item_rotation_deg` reads theta (0 lying, 90 standing).

**Feet.** Rigid-rigid contact (item/fixture against table and wall) falls back to point contact,
one point per geometry pair, and Drake's box-box point sits at a corner of the overlap, so a box
resting on a box rocks and creeps. Each model therefore carries small spheres ("feet", point
contact only) that stick out FOOT_RADIUS beyond its shape: the item's shape (the rigid
hydroelastic geometry the finger touches) has its bottom face FOOT_RADIUS above and its +x face
FOOT_RADIUS behind the origin; the fixture's base floats FIXTURE_FOOT_RADIUS above the table.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydrake.math import RigidTransform, RotationMatrix

from acp_drake.cli import write_atomically

__all__ = [
    "DEFAULT_FIXTURE_XY_YAW",
    "FIXTURE",
    "FIXTURE_FOOT_RADIUS",
    "FIXTURE_LINK",
    "FOOT_RADIUS",
    "ITEM_KINDS",
    "ITEM_LINK",
    "LIGHT_FIXTURE",
    "PRISM_WALL_CLEARANCE",
    "SUCCESS_ROTATION_DEG",
    "TRAIN_ITEMS",
    "UNSEEN_ITEMS",
    "FixtureSpec",
    "ItemSpec",
    "fixture_sdf_text",
    "far_top_edge",
    "item_rotation_deg",
    "item_sdf_text",
    "pivot_weight_torque",
    "place_item_against_fixture",
    "prism_obj_text",
    "rotate_about_pivot",
    "write_fixture_model",
    "write_item_model",
]

ITEM_KINDS = ("box", "prism", "cylinder")
ITEM_LINK = "item"  # every item model's one link (the model is named after the item)
FIXTURE_LINK = "fixture"
SUCCESS_ROTATION_DEG = 70.0
PRISM_WALL_CLEARANCE = 0.005  # [m] a prism's far top edge passes this far over the wall's top
FOOT_RADIUS = 0.001  # [m] item feet: spheres on the shape's corners (box, prism) or end rims
FIXTURE_FOOT_RADIUS = 0.0005  # [m] under the fixture base; below FOOT_RADIUS, so that an item
#                               foot meets the wall's face, not the gap under it
_CYLINDER_FOOT_ANGLE = math.radians(25.0)  # feet on the rims at +-25 deg from bottom and top
_FOOT_STIFFNESS = 1.0e6  # [N/m] point-contact stiffness declared on the feet
_G = 9.81
# The fixture's default pose (x, y, yaw) on the table (top centred at x = 0.5 in front of the
# robot): the wall faces the robot and the item lies at x in [0.48, 0.6) or so.
DEFAULT_FIXTURE_XY_YAW = (0.6, 0.0, 0.0)

_DIMENSION_NAMES = {
    "box": ("length", "width", "thickness"),
    "prism": ("length", "width", "height"),
    "cylinder": ("radius", "length"),
}


def _check(condition: bool, message: str) -> None:
    if not condition:
        raise ValueError(message)


@dataclass(frozen=True)
class ItemSpec:
    """One flippable item. `dimensions` by kind [m]: box (length along x, width y, thickness z);
    prism, a right triangular prism on its rectangular face, the tall end away from the wall
    (base length x, width y, height z); cylinder, on its side with its axis along x, pointing
    at the wall (radius, length). `mu` is both the static and the dynamic friction."""

    name: str
    kind: str
    dimensions: tuple[float, ...]
    mass: float
    mu: float
    rgba: tuple[float, float, float, float] = (0.8, 0.6, 0.2, 1.0)

    def __post_init__(self) -> None:
        _check(self.name.isidentifier(), f"item name must be an identifier, got {self.name!r}")
        _check(self.kind in ITEM_KINDS, f"{self.name}: kind must be one of {ITEM_KINDS}")
        names = _DIMENSION_NAMES[self.kind]
        _check(len(self.dimensions) == len(names),
               f"{self.name}: a {self.kind} has dimensions {names}, got {self.dimensions}")
        _check(all(math.isfinite(d) and d > 0.0 for d in self.dimensions),
               f"{self.name}: dimensions must be finite and > 0, got {self.dimensions}")
        _check(math.isfinite(self.mass) and self.mass > 0.0, f"{self.name}: mass must be > 0")
        _check(math.isfinite(self.mu) and self.mu > 0.0, f"{self.name}: mu must be > 0")
        _check(len(self.rgba) == 4, f"{self.name}: rgba must have 4 entries")

    @property
    def size(self) -> tuple[float, float, float]:
        """The shape's bounding box (along x, y, z) [m], without the feet."""
        if self.kind == "cylinder":
            radius, length = self.dimensions
            return (length, 2.0 * radius, 2.0 * radius)
        length, width, height = self.dimensions
        return (length, width, height)

    @property
    def thickness(self) -> float:
        """Height of the shape's top above its bottom face, lying flat [m]."""
        return self.size[2]


@dataclass(frozen=True)
class FixtureSpec:
    """A free L-shaped fixture: a base block (x away from the item, y, z) and, on its front
    edge, a wall of `wall_thickness` whose top is `wall_height` above the table [m]."""

    name: str = "fixture"
    base_size: tuple[float, float, float] = (0.10, 0.24, 0.02)
    wall_thickness: float = 0.02
    wall_height: float = 0.07
    mass: float = 3.0
    mu: float = 0.6
    rgba: tuple[float, float, float, float] = (0.35, 0.4, 0.48, 1.0)

    def __post_init__(self) -> None:
        _check(self.name.isidentifier(), f"fixture name must be an identifier: {self.name!r}")
        values = (*self.base_size, self.wall_thickness, self.wall_height, self.mass, self.mu)
        _check(len(self.base_size) == 3 and all(math.isfinite(v) and v > 0.0 for v in values),
               f"{self.name}: sizes, mass and mu must be finite and > 0")
        _check(self.wall_thickness <= self.base_size[0], f"{self.name}: wall thicker than base")
        _check(self.wall_height > FIXTURE_FOOT_RADIUS + self.base_size[2],
               f"{self.name}: the wall must rise above the base")


FIXTURE = FixtureSpec()
LIGHT_FIXTURE = dataclasses.replace(FIXTURE, name="fixture_light", mass=0.5)  # slides away


def _item(name: str, kind: str, dimensions: tuple[float, ...], mass: float, mu: float,
          rgb: tuple[float, float, float]) -> ItemSpec:
    return ItemSpec(name, kind, dimensions, mass, mu, (*rgb, 1.0))


TRAIN_ITEMS: tuple[ItemSpec, ...] = (
    _item("eraser", "box", (0.06, 0.025, 0.018), 0.03, 0.85, (0.95, 0.95, 0.9)),
    _item("card_case", "box", (0.10, 0.065, 0.015), 0.06, 0.35, (0.2, 0.3, 0.7)),
    _item("soap_bar", "box", (0.09, 0.055, 0.03), 0.12, 0.3, (0.9, 0.8, 0.85)),
    _item("power_bank", "box", (0.11, 0.06, 0.022), 0.20, 0.5, (0.15, 0.15, 0.15)),
    _item("wood_block", "box", (0.08, 0.04, 0.04), 0.09, 0.55, (0.75, 0.55, 0.3)),
    _item("foam_block", "box", (0.12, 0.07, 0.035), 0.05, 0.8, (0.3, 0.75, 0.4)),
    _item("rubber_block", "box", (0.07, 0.05, 0.02), 0.10, 0.9, (0.8, 0.2, 0.2)),
    _item("notebook", "box", (0.12, 0.08, 0.025), 0.25, 0.45, (0.9, 0.7, 0.2)),
    _item("ceramic_tile", "box", (0.10, 0.10, 0.02), 0.22, 0.6, (0.85, 0.85, 0.8)),
    _item("cassette", "box", (0.10, 0.065, 0.016), 0.05, 0.4, (0.4, 0.4, 0.45)),
    _item("door_wedge", "prism", (0.10, 0.04, 0.03), 0.06, 0.7, (0.55, 0.35, 0.2)),
    _item("cheese_wedge", "prism", (0.10, 0.06, 0.03), 0.15, 0.5, (0.95, 0.8, 0.3)),
    _item("ramp_block", "prism", (0.12, 0.05, 0.035), 0.20, 0.6, (0.5, 0.5, 0.8)),
    _item("shim", "prism", (0.08, 0.03, 0.02), 0.04, 0.65, (0.8, 0.65, 0.45)),
    _item("marker", "cylinder", (0.009, 0.11), 0.03, 0.4, (0.1, 0.5, 0.9)),
    _item("glue_stick", "cylinder", (0.012, 0.09), 0.04, 0.5, (0.9, 0.5, 0.1)),
    _item("dowel", "cylinder", (0.01, 0.12), 0.06, 0.6, (0.8, 0.6, 0.35)),
)

UNSEEN_ITEMS: tuple[ItemSpec, ...] = (
    _item("chocolate_bar", "box", (0.11, 0.045, 0.017), 0.10, 0.35, (0.4, 0.25, 0.15)),
    _item("hard_drive", "box", (0.10, 0.07, 0.02), 0.25, 0.45, (0.6, 0.6, 0.65)),
    _item("cork_block", "box", (0.05, 0.05, 0.035), 0.03, 0.85, (0.7, 0.55, 0.4)),
    _item("wedge_large", "prism", (0.12, 0.07, 0.035), 0.18, 0.55, (0.3, 0.6, 0.6)),
    _item("wedge_thin", "prism", (0.085, 0.035, 0.018), 0.05, 0.75, (0.9, 0.4, 0.6)),
    _item("flashlight", "cylinder", (0.016, 0.12), 0.22, 0.5, (0.2, 0.2, 0.25)),
    _item("chalk", "cylinder", (0.0075, 0.08), 0.03, 0.3, (0.95, 0.95, 0.95)),
)


# --- Geometry, mass and inertia in the item frame ---------------------------------------------

def _shape_centre(item: ItemSpec) -> NDArray[np.float64]:
    """Centre of the shape's bounding box in I."""
    length, _, height = item.size
    return np.array([-FOOT_RADIUS - length / 2.0, 0.0, FOOT_RADIUS + height / 2.0])


def _prism_vertices(item: ItemSpec) -> NDArray[np.float64]:
    """The prism's 6 corners in I: the right angle at the bottom far (-x) edge, the thin edge
    at the pivot. Order: (far bottom, near bottom, far top) at y = -w/2, then at y = +w/2."""
    length, width, height = item.dimensions
    x0, z0 = -FOOT_RADIUS, FOOT_RADIUS
    triangle = [(x0 - length, z0), (x0, z0), (x0 - length, z0 + height)]
    return np.array([[x, y, z] for y in (-width / 2.0, width / 2.0) for x, z in triangle])


def _com_and_inertia(item: ItemSpec) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Centre of mass in I and the rotational inertia about it, in I's axes (uniform density)."""
    m = item.mass
    if item.kind == "box":
        a, b, c = item.dimensions
        return _shape_centre(item), np.diag([b * b + c * c, a * a + c * c, a * a + b * b]) * m / 12
    if item.kind == "cylinder":
        r, length = item.dimensions
        i_t = m * (3.0 * r * r + length * length) / 12.0
        return _shape_centre(item), np.diag([m * r * r / 2.0, i_t, i_t])
    length, width, height = item.dimensions
    com = _prism_vertices(item)[:3].mean(axis=0) * [1.0, 0.0, 1.0]
    # Right triangle with legs along +x and +z from its right angle: int(x z dA) about the
    # centroid is -L^2 H^2 / 72, so the tensor's xz entry -int(x z dm) is +m L H / 36.
    inertia = m * np.array([
        [width**2 / 12 + height**2 / 18, 0.0, length * height / 36],
        [0.0, (length**2 + height**2) / 18, 0.0],
        [length * height / 36, 0.0, length**2 / 18 + width**2 / 12],
    ])
    return com, inertia


def _feet(item: ItemSpec) -> list[tuple[NDArray[np.float64], float]]:
    """(centre in I, radius) of the item's feet, each sticking out FOOT_RADIUS beyond the shape's
    bounding box: on every corner (box, prism), four per end rim (cylinder)."""
    if item.kind == "prism":
        return [(v, FOOT_RADIUS) for v in _prism_vertices(item)]
    centre = _shape_centre(item)
    half = np.array(item.size) / 2.0
    if item.kind == "box":
        return [(centre + half * [sx, sy, sz], FOOT_RADIUS)
                for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    r = item.dimensions[0]
    sag = r * (1.0 - math.cos(_CYLINDER_FOOT_ANGLE))  # rim point's height above the bottom line
    radius = FOOT_RADIUS + sag
    feet = []
    for sx in (-1, 1):
        x = centre[0] + sx * (half[0] - sag)  # inset, so it sticks out FOOT_RADIUS beyond the end
        for sy in (-1, 1):
            for sz in (-1, 1):
                y, z = sy * r * math.sin(_CYLINDER_FOOT_ANGLE), centre[2] + sz * (r - sag)
                feet.append((np.array([x, y, z]), radius))
    return feet


def far_top_edge(item: ItemSpec) -> NDArray[np.float64]:
    """Middle of the shape's top edge at its far (-x) end, in I [m]: where a finger lifts it."""
    length, _, height = item.size
    return np.array([-FOOT_RADIUS - length, 0.0, FOOT_RADIUS + height])


def pivot_weight_torque(item: ItemSpec) -> float:
    """Torque [N m] of the item's weight about its pivot edge, lying flat: what a push must
    overcome to start the flip (divide by the push's lever about the pivot for a force)."""
    com, _ = _com_and_inertia(item)
    return item.mass * _G * float(-com[0])


def item_rotation_deg(R_WI_initial: ArrayLike, R_WI_now: ArrayLike) -> float:
    """The item's rotation [deg]: the angle between its initial and current z axes (0 lying,
    90 standing). Takes 3x3 matrices or pydrake RotationMatrix."""
    z0 = _as_matrix(R_WI_initial)[:, 2]
    z1 = _as_matrix(R_WI_now)[:, 2]
    return math.degrees(math.acos(float(np.clip(z0 @ z1, -1.0, 1.0))))


def rotate_about_pivot(X_WI: RigidTransform, angle_deg: float) -> RigidTransform:
    """The item pose after a rotation of `angle_deg` about its pivot edge (I's y axis through
    its origin); positive lifts the far end, so item_rotation_deg reads |angle_deg|."""
    return X_WI @ RigidTransform(RotationMatrix.MakeYRotation(math.radians(angle_deg)))


def _as_matrix(R: ArrayLike | RotationMatrix) -> NDArray[np.float64]:
    matrix = R.matrix() if isinstance(R, RotationMatrix) else np.asarray(R, dtype=float)
    _check(matrix.shape == (3, 3), f"a rotation must be 3x3, got shape {matrix.shape}")
    return matrix


def place_item_against_fixture(
    item: ItemSpec,
    fixture: FixtureSpec,
    fixture_pose_xy_yaw: tuple[float, float, float] = DEFAULT_FIXTURE_XY_YAW,
    gap: float = 0.0,
) -> tuple[RigidTransform, RigidTransform]:
    """(X_WF, X_WI): the fixture at (x, y, yaw) on the table (z = 0) with its wall facing -x
    rotated by yaw about z, and the item resting in front of the wall, centred on it, with its
    +x side `gap` [m] from the wall's face."""
    _check(item.size[1] <= fixture.base_size[1], f"{item.name} is wider than {fixture.name}")
    _check(2.0 * FOOT_RADIUS + item.size[2] < fixture.wall_height,  # top feet included
           f"{item.name} is thicker than {fixture.name}'s wall is high")
    if item.kind == "prism":  # turning about its thin edge, its far top edge sweeps the wall
        length, _, height = item.dimensions
        _check(math.hypot(length, height) > fixture.wall_height + PRISM_WALL_CLEARANCE,
               f"{item.name}: a prism's far top edge must pass over {fixture.name}'s wall "
               f"(hypot(length, height) > wall height + {PRISM_WALL_CLEARANCE} m), or it jams "
               "against the wall before it stands")
    x, y, yaw = (float(v) for v in fixture_pose_xy_yaw)
    _check(math.isfinite(gap) and gap >= 0.0, f"gap must be finite and >= 0, got {gap}")
    X_WF = RigidTransform(RotationMatrix.MakeZRotation(yaw), [x, y, 0.0])
    return X_WF, X_WF @ RigidTransform([-gap, 0.0, 0.0])


# --- SDF and OBJ text ------------------------------------------------------------------------

def _f(value: float) -> str:
    return f"{value:.9g}"


def _vec(values: ArrayLike) -> str:
    return " ".join(_f(v) for v in np.asarray(values, dtype=float).ravel())


def _inertial(mass: float, com: NDArray[np.float64], inertia: NDArray[np.float64]) -> str:
    i = inertia
    return (f"      <inertial>\n        <pose>{_vec(com)} 0 0 0</pose>\n"
            f"        <mass>{_f(mass)}</mass>\n        <inertia>\n"
            f"          <ixx>{_f(i[0, 0])}</ixx><iyy>{_f(i[1, 1])}</iyy><izz>{_f(i[2, 2])}</izz>\n"
            f"          <ixy>{_f(i[0, 1])}</ixy><ixz>{_f(i[0, 2])}</ixz><iyz>{_f(i[1, 2])}</iyz>\n"
            "        </inertia>\n      </inertial>\n")


def _friction(mu: float) -> str:
    return (f"<drake:mu_dynamic>{_f(mu)}</drake:mu_dynamic>"
            f"<drake:mu_static>{_f(mu)}</drake:mu_static>")


def _shape(name: str, pose: str, geometry: str, rgba: tuple[float, ...], mu: float,
           extra: str = "") -> str:
    """A visual and a rigid hydroelastic collision of the same geometry."""
    return (f'      <visual name="{name}">\n        <pose>{pose}</pose>\n'
            f"        <geometry>{geometry}</geometry>\n"
            f"        <material><diffuse>{_vec(rgba)}</diffuse></material>\n      </visual>\n"
            f'      <collision name="{name}">\n        <pose>{pose}</pose>\n'
            f"        <geometry>{geometry}</geometry>\n"
            f"        <drake:proximity_properties>\n          <drake:rigid_hydroelastic/>{extra}\n"
            f"          {_friction(mu)}\n        </drake:proximity_properties>\n"
            "      </collision>\n")


def _box(name: str, centre: ArrayLike, size: ArrayLike, rgba: tuple[float, ...], mu: float) -> str:
    return _shape(name, f"{_vec(centre)} 0 0 0", f"<box><size>{_vec(size)}</size></box>", rgba, mu)


def _foot(name: str, centre: ArrayLike, radius: float, mu: float) -> str:
    """A point-contact sphere (no hydroelastic role): stable rigid-on-rigid resting contact."""
    return (f'      <collision name="{name}">\n        <pose>{_vec(centre)} 0 0 0</pose>\n'
            f"        <geometry><sphere><radius>{_f(radius)}</radius></sphere></geometry>\n"
            "        <drake:proximity_properties>\n"
            f"          <drake:point_contact_stiffness>{_f(_FOOT_STIFFNESS)}"
            "</drake:point_contact_stiffness>\n"
            f"          {_friction(mu)}\n        </drake:proximity_properties>\n"
            "      </collision>\n")


def _model(name: str, link: str, comment: str, body: str) -> str:
    return (f'<?xml version="1.0"?>\n<!-- {comment} Written by acp_drake.tasks.flip_objects. -->\n'
            f'<sdf version="1.9">\n  <model name="{name}">\n    <link name="{link}">\n'
            f"{body}    </link>\n  </model>\n</sdf>\n")


def _obj_name(item: ItemSpec) -> str:
    return f"{item.name}.obj"


def prism_obj_text(item: ItemSpec) -> str:
    """The prism's convex mesh as OBJ text, vertices in the item frame (faces wound outwards)."""
    _check(item.kind == "prism", f"{item.name} is a {item.kind}, not a prism")
    vertices = "".join(f"v {_vec(v)}\n" for v in _prism_vertices(item))
    # 1-3: far bottom, near bottom, far top at -y; 4-6 the same at +y.
    faces = ("f 1 2 3\nf 4 6 5\n"  # the -y and +y triangles
             "f 1 4 5\nf 1 5 2\n"  # bottom
             "f 1 3 6\nf 1 6 4\n"  # far (vertical) face
             "f 2 5 6\nf 2 6 3\n")  # slope
    return f"# {item.name}: right triangular prism, item frame [m]\n{vertices}{faces}"


def item_sdf_text(item: ItemSpec) -> str:
    """The item's SDF: one free link with its mass and inertia, the shape (visual and rigid
    hydroelastic collision) and its feet. A prism refers to `<name>.obj` next to the SDF."""
    com, inertia = _com_and_inertia(item)
    centre = _shape_centre(item)
    if item.kind == "box":
        shape = _box("shape", centre, item.size, item.rgba, item.mu)
    elif item.kind == "cylinder":
        r, length = item.dimensions
        geometry = f"<cylinder><radius>{_f(r)}</radius><length>{_f(length)}</length></cylinder>"
        hint = f"\n          <drake:mesh_resolution_hint>{_f(r / 3.0)}</drake:mesh_resolution_hint>"
        shape = _shape("shape", f"{_vec(centre)} 0 {_f(math.pi / 2)} 0", geometry, item.rgba,
                       item.mu, hint)
    else:
        geometry = f"<mesh><uri>{_obj_name(item)}</uri><drake:declare_convex/></mesh>"
        shape = _shape("shape", "0 0 0 0 0 0", geometry, item.rgba, item.mu)
    feet = "".join(_foot(f"foot_{k}", c, r, item.mu) for k, (c, r) in enumerate(_feet(item)))
    dims = " x ".join(f"{d:g}" for d in item.dimensions)
    comment = (f"Flip item {item.name}: {item.kind} {dims} m, {item.mass:g} kg, mu {item.mu:g}. "
               "Origin: middle of the pivot edge (bottom, +x side); +x towards the wall, z up.")
    return _model(item.name, ITEM_LINK, comment,
                  _inertial(item.mass, com, inertia) + shape + feet)


def _fixture_parts(fixture: FixtureSpec) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """(centre in F, size) of the base block and of the wall standing on its front edge."""
    bx, by, bz = fixture.base_size
    z0 = FIXTURE_FOOT_RADIUS
    wall_z = fixture.wall_height - z0 - bz
    return [(np.array([bx / 2.0, 0.0, z0 + bz / 2.0]), np.array([bx, by, bz])),
            (np.array([fixture.wall_thickness / 2.0, 0.0, z0 + bz + wall_z / 2.0]),
             np.array([fixture.wall_thickness, by, wall_z]))]


def fixture_sdf_text(fixture: FixtureSpec) -> str:
    """The fixture's SDF: one free link (uniform density over base and wall), two rigid
    hydroelastic boxes and four feet under the base. Frame F: origin on the table at the foot of
    the wall's face, centred along it; the face is F's x = 0 plane, facing -x; z up."""
    parts = _fixture_parts(fixture)
    volumes = np.array([np.prod(size) for _, size in parts])
    masses = fixture.mass * volumes / volumes.sum()
    com = sum(m * c for m, (c, _) in zip(masses, parts, strict=True)) / fixture.mass
    inertia = np.zeros((3, 3))
    for m, (c, size) in zip(masses, parts, strict=True):
        a, b, h = size
        d = c - com
        inertia += np.diag([b * b + h * h, a * a + h * h, a * a + b * b]) * m / 12
        inertia += m * (d @ d * np.eye(3) - np.outer(d, d))
    shapes = "".join(_box(name, c, size, fixture.rgba, fixture.mu)
                     for name, (c, size) in zip(("base", "wall"), parts, strict=True))
    bx, by, _ = fixture.base_size
    r = FIXTURE_FOOT_RADIUS
    corners = [(x, y) for x in (r, bx - r) for y in (-by / 2 + r, by / 2 - r)]
    feet = "".join(_foot(f"foot_{k}", (x, y, r), r, fixture.mu)
                   for k, (x, y) in enumerate(corners))
    comment = (f"Flip fixture {fixture.name}: base {_vec(fixture.base_size)} m, wall "
               f"{fixture.wall_height:g} m high, {fixture.mass:g} kg, mu {fixture.mu:g}, free. "
               "Origin: on the table at the foot of the wall's face (x = 0, facing -x); z up.")
    return _model(fixture.name, FIXTURE_LINK, comment,
                  _inertial(fixture.mass, com, inertia) + shapes + feet)


def write_item_model(item: ItemSpec, folder: Path | str) -> Path:
    """Write `<name>.sdf` (and `<name>.obj` for a prism, first) into `folder` atomically;
    returns the SDF's path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if item.kind == "prism":
        write_atomically(folder / _obj_name(item), prism_obj_text(item))
    path = folder / f"{item.name}.sdf"
    write_atomically(path, item_sdf_text(item))
    return path


def write_fixture_model(fixture: FixtureSpec, folder: Path | str) -> Path:
    """Write `<name>.sdf` of the fixture into `folder` atomically; returns its path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{fixture.name}.sdf"
    write_atomically(path, fixture_sdf_text(fixture))
    return path
