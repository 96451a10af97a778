"""A physical perturbation: push a free body with a force once a condition holds."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ContactResults, ExternallyAppliedSpatialForce
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

# trigger(time, body_poses, wrench_world, contact_results): whether the push begins now
Trigger = Callable[[float, list, np.ndarray, ContactResults], bool]


class ObjectPush(LeafSystem):
    """Applies `force_W` [N] at the body's origin for `duration` seconds, starting the first
    time `trigger(t, body_poses, wrench_world, contact_results)` is true (checked every
    `period`).

    Input ports: body_poses and contact_results (the plant's), wrench_world (a sensor's
    compensated wrench; with the contact results, for triggers such as "after contact").
    Output ports: applied_force (for the plant's applied_spatial_force input), push_time (1:
    when the push began, -1 before).
    """

    def __init__(self, body_index: int, force_W: np.ndarray, duration: float,
                 trigger: Trigger, period: float = 0.01) -> None:
        super().__init__()
        self._body, self._force = body_index, np.asarray(force_W, dtype=float)
        self._duration, self._trigger = duration, trigger
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()]))
        self._wrench = self.DeclareVectorInputPort("wrench_world", 6)
        self._contacts = self.DeclareAbstractInputPort(
            "contact_results", AbstractValue.Make(ContactResults()))
        self._start = self.DeclareDiscreteState([-1.0])
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareAbstractOutputPort(
            "applied_force", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc_force, {self.discrete_state_ticket(self._start), self.time_ticket()})
        self.DeclareVectorOutputPort(
            "push_time", 1, lambda c, o: o.SetFromVector(c.get_discrete_state(self._start)
                                                          .value()),
            {self.discrete_state_ticket(self._start)})

    @property
    def force_W(self) -> np.ndarray:
        """The push's force [N, world], as applied while it lasts."""
        return self._force.copy()

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        if context.get_discrete_state(self._start).value()[0] >= 0.0:
            return
        t = context.get_time()
        if self._trigger(t, self._poses.Eval(context), self._wrench.Eval(context),
                         self._contacts.Eval(context)):
            discrete_state.set_value(self._start, [t])

    def _calc_force(self, context: Context, output: AbstractValue) -> None:
        start = context.get_discrete_state(self._start).value()[0]
        pushing = start >= 0.0 and context.get_time() < start + self._duration
        force = ExternallyAppliedSpatialForce()
        force.body_index = self._body
        force.p_BoBq_B = np.zeros(3)
        force.F_Bq_W = SpatialForce(np.zeros(3), self._force if pushing else np.zeros(3))
        output.set_value([force])
