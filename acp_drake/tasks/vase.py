"""The vase-wiping task's geometry and metrics (pure numpy and scipy, no Drake).

A vase is a solid of revolution about its own z axis with its base at z = 0; its radius profile
r(z) is a monotone cubic (PCHIP) through control radii at evenly spaced heights, so r stays
within the control radii's range and is C1 (smooth normals). A mark is a grid of cells over
(theta, z) on the vase's side; strokes of a brush make some cells dirty, and the sponge's
hydroelastic contact patch wipes them. The surface frame at (theta, z) has its z axis along the
outward normal and its x axis along increasing theta. Lengths are metres, angles radians,
points and frames in the vase frame V unless a name says otherwise (X_WV: V in world).
"""

from __future__ import annotations

import colorsys
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import PchipInterpolator
from scipy.ndimage import find_objects, label
from scipy.spatial import cKDTree

from acp_drake.cli import write_atomically

__all__ = [
    "MarkGrid",
    "VaseShape",
    "is_clean_enough",
    "largest_remaining_patch_bbox_cm",
    "make_grid",
    "make_mark",
    "mark_bounding_box",
    "random_vase",
    "remaining_area_cm2",
    "surface_frame",
    "vase_obj_text",
    "wipe_cells",
    "write_vase_obj",
]

RADIUS_RANGE = (0.045, 0.09)  # random vases' radii [m]
HEIGHT_RANGE = (0.16, 0.26)  # random vases' heights [m]
MARK_BAND = (0.35, 0.85)  # strokes lie within this fraction of the height
CELL = 0.004  # mark cell size [m], arc and height
VASE_KINDS = ("barrel", "tapered", "bulb")
MARK_SIZES = ("small", "large", "random")


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise ValueError(message)


@dataclass(frozen=True)
class VaseShape:
    """A surface of revolution: height [m] and control radii [m] at heights
    linspace(0, height, len(radii)), joined by a monotone cubic (PCHIP)."""

    height: float
    radii: tuple[float, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "height", float(self.height))
        object.__setattr__(self, "radii", tuple(float(r) for r in self.radii))
        _require(np.isfinite(self.height) and self.height > 0.0,
                 f"height must be finite and > 0, got {self.height}")
        _require(len(self.radii) >= 3, f"need at least 3 control radii, got {len(self.radii)}")
        _require(all(np.isfinite(r) and r > 0.0 for r in self.radii),
                 f"radii must be finite and > 0, got {self.radii}")

    @cached_property
    def _profile(self) -> PchipInterpolator:
        heights = np.linspace(0.0, self.height, len(self.radii))
        return PchipInterpolator(heights, np.asarray(self.radii), extrapolate=False)

    @cached_property
    def _slope_profile(self) -> PchipInterpolator:
        return self._profile.derivative()

    def _clip_z(self, z: ArrayLike) -> NDArray[np.float64]:
        return np.clip(np.asarray(z, dtype=float), 0.0, self.height)

    def radius(self, z: ArrayLike) -> NDArray[np.float64]:
        """r(z) [m], same shape as z; z is clipped to [0, height]."""
        return self._profile(self._clip_z(z))

    def slope(self, z: ArrayLike) -> NDArray[np.float64]:
        """dr/dz, same shape as z (z clipped to [0, height])."""
        return self._slope_profile(self._clip_z(z))

    def point(self, theta: ArrayLike, z: ArrayLike) -> NDArray[np.float64]:
        """Surface points (..., 3) at broadcast (theta, z)."""
        theta, z = np.broadcast_arrays(np.asarray(theta, dtype=float), self._clip_z(z))
        r = self.radius(z)
        return np.stack([r * np.cos(theta), r * np.sin(theta), z], axis=-1)

    def normal(self, theta: ArrayLike, z: ArrayLike) -> NDArray[np.float64]:
        """Outward unit normals (..., 3) at broadcast (theta, z): (cos, sin, -r') normalised."""
        theta, z = np.broadcast_arrays(np.asarray(theta, dtype=float), self._clip_z(z))
        s = self.slope(z)
        n = np.stack([np.cos(theta), np.sin(theta), -s], axis=-1)
        return n / np.sqrt(1.0 + s * s)[..., None]

    def volume(self) -> float:
        """Volume of the solid [m^3], pi * integral r(z)^2 dz (exact: Gauss on each cubic)."""
        x, w = np.polynomial.legendre.leggauss(4)  # exact for r^2, degree 6
        knots = np.linspace(0.0, self.height, len(self.radii))
        a, b = knots[:-1, None], knots[1:, None]
        z = 0.5 * (a + b) + 0.5 * (b - a) * x
        r = self.radius(z)
        return float(np.pi * np.sum(0.5 * (b - a) * w * r * r))


def random_vase(rng: np.random.Generator, kind: str | None = None) -> VaseShape:
    """A random vase ("barrel", "tapered" or "bulb"; random kind if None) with 5 control radii
    within RADIUS_RANGE and a height within HEIGHT_RANGE."""
    if kind is None:
        kind = VASE_KINDS[int(rng.integers(len(VASE_KINDS)))]
    _require(kind in VASE_KINDS, f"unknown vase kind {kind!r}; expected one of {VASE_KINDS}")
    lo, hi = RADIUS_RANGE
    height = rng.uniform(*HEIGHT_RANGE)
    t = np.linspace(0.0, 1.0, 5)
    if kind == "barrel":  # widest in the middle, narrower ends
        r_bottom, r_top = rng.uniform(0.05, 0.065, size=2)
        r_mid = rng.uniform(max(r_bottom, r_top) + 0.01, 0.085)
        bulge = np.sin(np.pi * t) ** 1.5
        radii = r_bottom + (r_top - r_bottom) * t + (r_mid - 0.5 * (r_bottom + r_top)) * bulge
    elif kind == "tapered":  # nearly conical, either way up, slightly curved
        r0, r1 = rng.uniform(0.05, 0.085, size=2)
        if abs(r1 - r0) < 0.015:
            r1 = r0 + 0.015 if r0 < 0.07 else r0 - 0.015
        radii = r0 + (r1 - r0) * t ** rng.uniform(0.8, 1.25)
    else:  # bulb: a wide lower body, a neck in the upper part, a small lip
        r_body = rng.uniform(0.072, 0.088)
        r_neck = rng.uniform(0.05, 0.06)
        radii = np.array([r_body - rng.uniform(0.005, 0.015), r_body,
                          0.5 * (r_body + r_neck) + rng.uniform(0.0, 0.006), r_neck,
                          r_neck + rng.uniform(0.0, 0.008)])
    return VaseShape(height=float(height), radii=tuple(float(r) for r in np.clip(radii, lo, hi)))


def _ring_grid(shape: VaseShape, n_theta: int, n_z: int) -> tuple[NDArray, NDArray]:
    """Side-wall vertices (n_z + 1, n_theta, 3) and their outward normals."""
    theta = np.linspace(0.0, 2.0 * np.pi, n_theta, endpoint=False)
    z = np.linspace(0.0, shape.height, n_z + 1)
    tt, zz = np.meshgrid(theta, z)
    return shape.point(tt, zz), shape.normal(tt, zz)


def vase_obj_text(shape: VaseShape, n_theta: int = 48, n_z: int = 24,
                  normals: bool = True) -> str:
    """The solid vase as a closed, outward-facing triangle mesh in Wavefront OBJ: side wall
    (n_theta x n_z quads), flat bottom and top discs (fans around a centre vertex)."""
    # 48 x 24 keeps every random vase's facets within 0.5 mm of the true surface (chord
    # 0.19 mm, profile 0.3 mm). Each rigid triangle under a sponge becomes a contact polygon,
    # i.e. a contact-solver constraint: 96 x 40 had 2.4x the polygons for 0.16 mm.
    # Drake's rigid hydroelastic Mesh needs a closed surface; vertex normals only shade it
    # (each rim vertex is shared by wall and disc, with a separate normal index per face).
    _require(n_theta >= 3 and n_z >= 1, f"need n_theta >= 3, n_z >= 1, got {n_theta}, {n_z}")
    wall, wall_n = _ring_grid(shape, n_theta, n_z)
    vertices = np.concatenate([wall.reshape(-1, 3), [[0.0, 0.0, 0.0], [0.0, 0.0, shape.height]]])
    bottom, top = len(vertices) - 2, len(vertices) - 1
    vnormals = np.concatenate([wall_n.reshape(-1, 3), [[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]]])

    i = np.arange(n_theta)
    i1 = (i + 1) % n_theta
    j = np.arange(n_z)[:, None]
    a, b = j * n_theta + i, j * n_theta + i1  # ring j at angles i, i + 1
    c, d = b + n_theta, a + n_theta  # ring j + 1
    # (theta, z) increase along (b - a, d - a): e_theta x e_z is outward, so a-b-c, a-c-d.
    wall_faces = np.concatenate([np.stack([a, b, c], -1), np.stack([a, c, d], -1)]).reshape(-1, 3)
    top_ring = n_z * n_theta
    bottom_faces = np.stack([np.full(n_theta, bottom), i1, i], -1)
    top_faces = np.stack([np.full(n_theta, top), top_ring + i, top_ring + i1], -1)
    faces = np.concatenate([wall_faces, bottom_faces, top_faces]) + 1  # OBJ is 1-based
    # Normal indices: the wall's vertices use their own; a disc's face uses the disc's.
    face_normals = np.concatenate([wall_faces + 1, np.full((2 * n_theta, 3), 0)])
    face_normals[len(wall_faces):len(wall_faces) + n_theta] = bottom + 1
    face_normals[len(wall_faces) + n_theta:] = top + 1

    lines = [f"# acp_drake vase: height {shape.height:.6f} m, radii {list(shape.radii)}",
             "o vase"]
    lines += [f"v {x:.7f} {y:.7f} {z:.7f}" for x, y, z in vertices]
    if normals:
        lines += [f"vn {x:.6f} {y:.6f} {z:.6f}" for x, y, z in vnormals]
        lines += [f"f {p}//{m} {q}//{n} {r}//{o}"
                  for (p, q, r), (m, n, o) in zip(faces, face_normals, strict=True)]
    else:
        lines += [f"f {p} {q} {r}" for p, q, r in faces]
    return "\n".join(lines) + "\n"


def write_vase_obj(shape: VaseShape, path: str | Path, **mesh_options) -> Path:
    """Write vase_obj_text(shape, **mesh_options) to `path` atomically (temp file + rename)."""
    path = Path(path)
    write_atomically(path, vase_obj_text(shape, **mesh_options))
    return path


@dataclass(eq=False)
class MarkGrid:
    """Mark cells on a regular (theta, z) grid over [theta0, theta1] x [z0, z1]; cell arrays
    are (n_z, n_theta): rows go up in z, columns along increasing theta."""

    theta0: float
    theta1: float
    z0: float
    z1: float
    cell: float  # nominal cell size [m] (arc at the grid's reference radius, and height)
    theta: NDArray[np.float64]  # (n_theta,) cell-centre angles
    z: NDArray[np.float64]  # (n_z,) cell-centre heights
    width: NDArray[np.float64]  # (n_z,) a cell's arc length per row [m]
    length: NDArray[np.float64]  # (n_z,) a cell's length along the profile per row [m]
    centers: NDArray[np.float64]  # (n_z, n_theta, 3) surface points, vase frame
    normals: NDArray[np.float64]  # (n_z, n_theta, 3) outward unit normals, vase frame
    area: NDArray[np.float64]  # (n_z, n_theta) [m^2], arc length x length
    dirty: NDArray[np.bool_]  # (n_z, n_theta)
    rgba: tuple[float, float, float, float] = (0.1, 0.1, 0.4, 1.0)
    theta_centre: float = 0.0  # the direction the mark faces (the wiping arm's side)
    brush_width: float = 0.0  # [m]
    strokes: tuple[NDArray[np.float64], ...] = field(default=())  # centre lines (N, 2) (theta, z)

    @property
    def shape(self) -> tuple[int, int]:
        return self.dirty.shape

    @property
    def dtheta(self) -> float:
        return (self.theta1 - self.theta0) / self.dirty.shape[1]

    @property
    def dz(self) -> float:
        return (self.z1 - self.z0) / self.dirty.shape[0]


def make_grid(shape: VaseShape, theta_range: tuple[float, float], z_range: tuple[float, float],
              cell: float = CELL) -> MarkGrid:
    """A clean grid covering at least theta_range x z_range (grown evenly to whole cells, kept
    within [0, height]); dtheta = cell / r at the middle height."""
    (ta, tb), (za, zb) = sorted(map(float, theta_range)), sorted(map(float, z_range))
    _require(cell > 0.0 and np.isfinite(cell), f"cell must be finite and > 0, got {cell}")
    _require(tb - ta < 2.0 * np.pi, "theta_range must span less than a full turn")
    za, zb = max(za, 0.0), min(zb, shape.height)
    _require(zb > za, f"z_range {z_range} does not overlap the vase [0, {shape.height}]")
    n_z = max(1, int(np.ceil((zb - za) / cell - 1e-9)))
    n_z = max(1, min(n_z, int(np.floor(shape.height / cell))))
    z0 = 0.5 * (za + zb) - 0.5 * n_z * cell
    z0 = float(np.clip(z0, 0.0, shape.height - n_z * cell))
    dtheta = cell / float(shape.radius(0.5 * (za + zb)))
    n_theta = max(1, int(np.ceil((tb - ta) / dtheta - 1e-9)))
    theta0 = 0.5 * (ta + tb) - 0.5 * n_theta * dtheta

    theta = theta0 + (np.arange(n_theta) + 0.5) * dtheta
    z = z0 + (np.arange(n_z) + 0.5) * cell
    width = shape.radius(z) * dtheta
    length = cell * np.sqrt(1.0 + shape.slope(z) ** 2)
    tt, zz = np.meshgrid(theta, z)
    return MarkGrid(
        theta0=theta0, theta1=theta0 + n_theta * dtheta, z0=z0, z1=z0 + n_z * cell, cell=cell,
        theta=theta, z=z, width=width, length=length,
        centers=shape.point(tt, zz), normals=shape.normal(tt, zz),
        area=np.outer(width * length, np.ones(n_theta)), dirty=np.zeros((n_z, n_theta), bool),
        theta_centre=0.5 * (ta + tb),
    )


def _bezier(control: NDArray[np.float64], n: int = 400) -> NDArray[np.float64]:
    """n points (n, 2) along the cubic Bezier curve with control points (4, 2)."""
    t = np.linspace(0.0, 1.0, n)[:, None]
    basis = np.concatenate([(1 - t) ** 3, 3 * t * (1 - t) ** 2, 3 * t ** 2 * (1 - t), t ** 3], 1)
    return basis @ control


def _random_rgba(rng: np.random.Generator) -> tuple[float, float, float, float]:
    """A dark-ish saturated colour (HSV value 0.3-0.6, saturation 0.7-1), opaque."""
    r, g, b = colorsys.hsv_to_rgb(rng.uniform(), rng.uniform(0.7, 1.0), rng.uniform(0.3, 0.6))
    return (r, g, b, 1.0)


def make_mark(shape: VaseShape, rng: np.random.Generator, size: str = "small",
              theta_centre: float = 0.0, cell: float = CELL, margin: float = 0.01) -> MarkGrid:
    """A random mark of cubic-Bezier strokes (one brush, 5-10 mm wide) on the side facing
    theta_centre, within MARK_BAND of the height; the grid covers it with `margin` [m].

    size: "small" (1-2 strokes painted within about 3 x 3 cm: one wipe), "large" (2-4 strokes
    within about 6 x 6 cm: several wipes) or "random" (1-4 strokes within 2.2-7.5 cm of arc by
    2.2-6.5 cm of height: one to about five wipes, for demonstrations).
    """
    _require(size in MARK_SIZES, f"unknown mark size {size!r}; expected one of {MARK_SIZES}")
    brush = rng.uniform(0.005, 0.010)
    if size == "small":
        extent, n_strokes = rng.uniform(0.022, 0.030, size=2), int(rng.integers(1, 3))
    elif size == "large":
        extent, n_strokes = rng.uniform(0.055, 0.065, size=2), int(rng.integers(2, 5))
    else:
        extent = np.array([rng.uniform(0.022, 0.075), rng.uniform(0.022, 0.065)])
        n_strokes = int(rng.integers(1, 5))
    band_lo, band_hi = MARK_BAND[0] * shape.height, MARK_BAND[1] * shape.height
    extent[1] = min(extent[1], band_hi - band_lo)
    half = 0.5 * (extent - brush)  # the centre lines' box; the brush paints brush/2 beyond
    z_c = rng.uniform(band_lo + 0.5 * extent[1], band_hi - 0.5 * extent[1])
    theta_c = theta_centre + rng.uniform(-0.15, 0.15)
    box_centre = np.array([0.0, z_c])

    # Stroke centre lines in a chart (u, v) = (arc length from theta_c at that height, z).
    strokes_uv = []
    for k in range(n_strokes):
        direction = rng.uniform(0.0, np.pi)
        d = np.array([np.cos(direction), np.sin(direction)])
        # Stagger strokes across the box so that several strokes cover more of it.
        offset = np.array([-d[1], d[0]]) * half.min() * ((k + 0.5) / n_strokes - 0.5) * 1.6
        mid = box_centre + offset + rng.uniform(-0.2, 0.2, size=2) * half
        reach = 0.9 * np.min(half / np.maximum(np.abs(d), 1e-9))
        ends = mid + np.outer([-1.0, 1.0], d) * reach
        inner = box_centre + rng.uniform(-1.0, 1.0, size=(2, 2)) * half
        control = np.clip(np.array([ends[0], inner[0], inner[1], ends[1]]),
                          box_centre - half, box_centre + half)
        strokes_uv.append(_bezier(control))
    samples_uv = np.concatenate(strokes_uv)

    def to_theta(uv: NDArray[np.float64]) -> NDArray[np.float64]:
        return theta_c + uv[:, 0] / shape.radius(uv[:, 1])

    r_min = float(np.min(shape.radius(np.linspace(z_c - extent[1], z_c + extent[1], 32))))
    reach_u = (np.abs(samples_uv[:, 0]).max() + 0.5 * brush + margin) / r_min
    v_lo, v_hi = samples_uv[:, 1].min(), samples_uv[:, 1].max()
    grid = make_grid(shape, (theta_c - reach_u, theta_c + reach_u),
                     (v_lo - 0.5 * brush - margin, v_hi + 0.5 * brush + margin), cell)

    # Dirty: cells within brush/2 of a centre line (in the chart), plus every cell that a centre
    # line passes through (so a stroke always leaves a mark).
    tt, zz = np.meshgrid(grid.theta, grid.z)
    cells_uv = np.stack([shape.radius(zz) * (tt - theta_c), zz], -1).reshape(-1, 2)
    dist, _ = cKDTree(samples_uv).query(cells_uv, distance_upper_bound=0.5 * brush)
    dirty = (dist <= 0.5 * brush).reshape(grid.shape)
    col = np.floor((to_theta(samples_uv) - grid.theta0) / grid.dtheta).astype(int)
    row = np.floor((samples_uv[:, 1] - grid.z0) / grid.dz).astype(int)
    inside = (row >= 0) & (row < grid.shape[0]) & (col >= 0) & (col < grid.shape[1])
    dirty[row[inside], col[inside]] = True

    grid.dirty = dirty
    grid.rgba = _random_rgba(rng)
    grid.theta_centre = float(theta_centre)
    grid.brush_width = float(brush)
    grid.strokes = tuple(np.stack([to_theta(s), s[:, 1]], -1) for s in strokes_uv)
    return grid


def wipe_cells(grid: MarkGrid, X_WV: ArrayLike, contact_points_W: ArrayLike,
               pressures: ArrayLike, sliding_speeds: ArrayLike, face_areas: ArrayLike,
               pressure_threshold: float, speed_threshold: float) -> NDArray[np.bool_]:
    """Wipe the dirty cells under the sliding, pressing part of the contact patch; update
    grid.dirty and return the (n_z, n_theta) mask of the cells this call wiped.

    A contact face (centroid p_W, area A) wipes a cell when its hydroelastic pressure [Pa]
    exceeds pressure_threshold (a light touch leaves the mark), the sponge slides over the vase
    there faster than speed_threshold [m/s] (pressing in place does not rub the mark off), and
    the centroid lies within (cell + sqrt(A)) / 2 of the cell's centre (3-D distance: the
    face's and the cell's footprints overlap). sliding_speeds: (F,) or a scalar.
    """
    X = np.asarray(X_WV, dtype=float)
    _require(X.shape == (4, 4), f"X_WV must be a 4x4 transform, got shape {X.shape}")
    p = np.asarray(contact_points_W, dtype=float).reshape(-1, 3)
    n_faces = len(p)
    pressure = np.broadcast_to(np.asarray(pressures, dtype=float), (n_faces,))
    speed = np.broadcast_to(np.asarray(sliding_speeds, dtype=float), (n_faces,))
    area = np.broadcast_to(np.asarray(face_areas, dtype=float), (n_faces,))
    wiped = np.zeros(grid.shape, dtype=bool)
    active = (pressure > pressure_threshold) & (speed > speed_threshold) & (area >= 0.0)
    active &= np.all(np.isfinite(p), axis=1)
    dirty_idx = np.flatnonzero(grid.dirty)
    if not np.any(active) or dirty_idx.size == 0:
        return wiped
    p, reach = p[active], 0.5 * (grid.cell + np.sqrt(area[active]))
    cells_W = grid.centers.reshape(-1, 3)[dirty_idx] @ X[:3, :3].T + X[:3, 3]
    pairs = cKDTree(cells_W).sparse_distance_matrix(
        cKDTree(p), max_distance=float(reach.max()), output_type="ndarray")
    hit = pairs["i"][pairs["v"] < reach[pairs["j"]]]
    wiped.flat[dirty_idx[hit]] = True
    grid.dirty &= ~wiped
    return wiped


def remaining_area_cm2(grid: MarkGrid) -> float:
    """Total area of the dirty cells [cm^2]."""
    return float(np.sum(grid.area[grid.dirty]) * 1e4)


def _patches_cm(grid: MarkGrid) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per 8-connected dirty patch: its bounding box (arc width, height) [cm] (K, 2) and its
    area [cm^2] (K,)."""
    labels, count = label(grid.dirty, structure=np.ones((3, 3), dtype=int))
    if count == 0:
        return np.zeros((0, 2)), np.zeros(0)
    areas = np.bincount(labels.ravel(), weights=grid.area.ravel(), minlength=count + 1)[1:]
    boxes = np.zeros((count, 2))
    row_top = np.concatenate([[0.0], np.cumsum(grid.length)])
    for k, (rows, cols) in enumerate(find_objects(labels)):  # one slice pair per patch
        n_cols = cols.stop - cols.start
        boxes[k] = (n_cols * grid.width[rows].max(), row_top[rows.stop] - row_top[rows.start])
    return boxes * 100.0, areas * 1e4


def largest_remaining_patch_bbox_cm(grid: MarkGrid) -> tuple[float, float]:
    """(arc width, height) [cm] of the bounding box of the largest-area 8-connected dirty patch;
    (0, 0) when clean."""
    boxes, areas = _patches_cm(grid)
    if len(areas) == 0:
        return (0.0, 0.0)
    w, h = boxes[int(np.argmax(areas))]
    return (float(w), float(h))


def is_clean_enough(grid: MarkGrid, max_patch_cm: tuple[float, float] = (1.0, 1.0)) -> bool:
    """The paper's success rule: every remaining 8-connected dirty patch fits within
    max_patch_cm (arc width, height) [cm]."""
    boxes, _ = _patches_cm(grid)
    limit = np.asarray(max_patch_cm, dtype=float) + 1e-9
    return bool(np.all(boxes <= limit))


def mark_bounding_box(grid: MarkGrid) -> tuple[float, float, float, float] | None:
    """(theta_min, theta_max, z_min, z_max) of the dirty cells' outer edges, for planning
    strokes; None when clean."""
    rows, cols = np.nonzero(grid.dirty)
    if rows.size == 0:
        return None
    return (grid.theta0 + cols.min() * grid.dtheta, grid.theta0 + (cols.max() + 1) * grid.dtheta,
            grid.z0 + rows.min() * grid.dz, grid.z0 + (rows.max() + 1) * grid.dz)


def surface_frame(shape: VaseShape, theta: ArrayLike, z: ArrayLike) -> NDArray[np.float64]:
    """Pose X_VS (..., 4, 4) of the surface frame: origin on the surface, z axis the outward
    normal, x axis along increasing theta (horizontal), y = z x x (up the profile)."""
    theta = np.asarray(theta, dtype=float)
    n = shape.normal(theta, z)
    x = np.stack([-np.sin(theta), np.cos(theta), np.zeros_like(theta)], -1)
    x = np.broadcast_to(x, n.shape)
    y = np.cross(n, x)
    X = np.zeros(n.shape[:-1] + (4, 4))
    X[..., :3, 0], X[..., :3, 1], X[..., :3, 2] = x, y, n
    X[..., :3, 3] = shape.point(theta, z)
    X[..., 3, 3] = 1.0
    return X
