"""Wipes mark cells where the sponge's hydroelastic contact patch presses and slides."""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import GeometryId
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.plant import ContactResults
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from acp_drake.systems.contact_pairs import contact_surface_between
from acp_drake.tasks.vase import MarkGrid, wipe_cells


class MarkCleaner(LeafSystem):
    """Tracks the mark's dirty cells and the wipe strokes of the wiping sponge.

    Every `period` it reads the plant's contact results and, for the hydroelastic contact
    between the sponge and the vase, wipes the cells under faces whose pressure exceeds
    `pressure_threshold` while the sponge slides faster than `speed_threshold` (vase.wipe_cells).
    A wipe is one contact stroke: contact on (sponge-vase contact patch and sensor force above
    `on_force`) to off (force below `off_force`, or no patch, for `release_time` seconds, so
    that chatter does not count as strokes).

    Input ports: contact_results, body_poses, body_spatial_velocities (the plant's),
    wrench_world (the wiping arm's compensated sensor wrench).
    Output ports: dirty (n_cells flags, 1 = dirty, the grid's row-major order), wipes (1: the
    number of completed strokes; a stroke in progress counts once it ends), in_contact (1),
    first_wipe_end (1: the time [s] the first stroke was counted as ended; -1 before).
    """

    def __init__(self, mark: MarkGrid, *, sponge_geometries: list[GeometryId],
                 vase_geometries: list[GeometryId], sponge_body_index: int,
                 vase_body_index: int, period: float, pressure_threshold: float,
                 speed_threshold: float, on_force: float, off_force: float,
                 release_time: float = 0.2) -> None:
        super().__init__()
        self._mark = mark
        self._sponge = set(sponge_geometries)
        self._vase = set(vase_geometries)
        self._sponge_body, self._vase_body = int(sponge_body_index), int(vase_body_index)
        self._pressure, self._speed = pressure_threshold, speed_threshold
        self._on, self._off = on_force, off_force
        self._contacts = self.DeclareAbstractInputPort(
            "contact_results", AbstractValue.Make(ContactResults()))
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()]))
        self._velocities = self.DeclareAbstractInputPort(
            "body_spatial_velocities", AbstractValue.Make([SpatialVelocity()]))
        self._wrench = self.DeclareVectorInputPort("wrench_world", 6)
        self._n = int(mark.dirty.size)
        self._release_time = release_time
        # State: dirty flags, wipes, in_contact, time the contact force fell below off_force,
        # time the first wipe was counted.
        self._state = self.DeclareDiscreteState(
            np.concatenate([mark.dirty.ravel().astype(float), [0.0, 0.0, -1.0, -1.0]]))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        tickets = {self.discrete_state_ticket(self._state)}
        n = self._n
        self.DeclareVectorOutputPort("dirty", n, self._slice(0, n), tickets)
        self.DeclareVectorOutputPort("wipes", 1, self._slice(n, n + 1), tickets)
        self.DeclareVectorOutputPort("in_contact", 1, self._slice(n + 1, n + 2), tickets)
        self.DeclareVectorOutputPort("first_wipe_end", 1, self._slice(n + 3, n + 4), tickets)

    @property
    def mark(self) -> MarkGrid:
        """The mark grid (geometry of the cells; the dirty flags live in the context)."""
        return self._mark

    def dirty_grid(self, context: Context) -> np.ndarray:
        """The (n_z, n_theta) dirty flags in `context`."""
        values = context.get_discrete_state(self._state).value()[:self._n]
        return values.reshape(self._mark.dirty.shape) > 0.5

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        state = context.get_discrete_state(self._state).value().copy()
        force = float(np.linalg.norm(self._wrench.Eval(context)[:3]))
        n, t = self._n, context.get_time()
        in_contact = state[n + 1] > 0.5
        # A stroke needs the sponge's contact patch on the vase, not just a sensor force: the
        # tool's own inertia and the approach's ringing read as force in free air.
        faces = self._pressing_faces(context)
        touching = faces is not None
        if force > self._on and touching:
            state[n + 1], state[n + 2] = 1.0, -1.0
        elif in_contact and (force < self._off or not touching):
            if state[n + 2] < 0.0:
                state[n + 2] = t  # the release starts
            elif t - state[n + 2] >= self._release_time:
                state[n + 1], state[n + 2] = 0.0, -1.0
                if state[n] == 0.0:
                    state[n + 3] = t
                state[n] += 1.0
        elif in_contact:
            state[n + 2] = -1.0
        if faces is not None:
            # A working copy: the dirty flags live in the context, not in the shared grid.
            grid = dc.replace(self._mark, dirty=self.dirty_grid(context).copy())
            X_WV = self._poses.Eval(context)[self._vase_body].GetAsMatrix4()
            wipe_cells(grid, X_WV, *faces, self._pressure, self._speed)
            state[:self._n] = grid.dirty.ravel()
        discrete_state.set_value(self._state, state)

    def _pressing_faces(self, context: Context):
        surface = contact_surface_between(self._contacts.Eval(context), self._sponge,
                                          self._vase)
        if surface is None:
            return None
        n = surface.num_faces()
        centroids = np.array([surface.centroid(f) for f in range(n)])
        areas = np.array([surface.area(f) for f in range(n)])
        field = surface.tri_e_MN() if surface.is_triangle() else surface.poly_e_MN()
        pressures = np.array([field.EvaluateCartesian(f, centroids[f]) for f in range(n)])
        speeds = self._sliding_speeds(context, centroids)
        return centroids, pressures, speeds, areas

    def _sliding_speeds(self, context: Context, points_W: np.ndarray) -> np.ndarray:
        """Speed of the sponge relative to the vase at each point [m/s]."""
        poses, velocities = self._poses.Eval(context), self._velocities.Eval(context)

        def velocity_at(body: int) -> np.ndarray:
            V = velocities[body]
            r = points_W - poses[body].translation()
            return V.translational() + np.cross(V.rotational(), r)

        return np.linalg.norm(velocity_at(self._sponge_body) - velocity_at(self._vase_body),
                              axis=1)

    def _slice(self, start: int, stop: int):
        def calc(context: Context, output: BasicVector) -> None:
            output.SetFromVector(context.get_discrete_state(self._state).value()[start:stop])
        return calc
