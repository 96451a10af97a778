"""The simulated kinesthetic teacher's hand on one arm's handle (paper section III-B)."""

from __future__ import annotations

import dataclasses as dc
from typing import Protocol

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from acp_drake.control.hand import HandTarget, hand_wrench


class HandObservation(Protocol):
    """What a plan sees each tick (privileged: the whole scene)."""

    time: float
    X_WT: RigidTransform  # the tool (TCP) pose
    V_WT: np.ndarray  # the TCP's spatial velocity [w; v]
    contact_force_W: np.ndarray  # the compensated wrench_world force of this arm's sensor
    body_poses: list  # every plant body's pose (privileged knowledge of the scene)
    task_info: np.ndarray  # task-specific extra input (e.g. the remaining mark cells)


class HandPlan(Protocol):
    """A teacher's script: a pure step function over a small state vector."""

    state_size: int

    def initial_state(self) -> np.ndarray:
        """The plan's state at t = 0 (phase indices, timers...)."""

    def step(self, state: np.ndarray, obs: HandObservation) -> tuple[np.ndarray, HandTarget]:
        """The next state and the hand's target for this tick."""


class _Observation:
    __slots__ = ("time", "X_WT", "V_WT", "contact_force_W", "body_poses", "task_info")


class TeacherHand(LeafSystem):
    """Pushes on the handle so that the admittance-controlled arm (zero stiffness, low damping)
    follows the plan, as a person's hand does in kinesthetic teaching.

    Input ports: body_poses, body_spatial_velocities (the plant's), wrench_world (this arm's
    compensated sensor wrench), task_info (optional vector for the plan).
    Output ports: hand_wrench [force, torque] in world, for the admittance controller's
    hand_wrench input (the hand acts on the robot side of the sensor: the sensor never feels
    it); plan_state (the plan's state vector, e.g. for logging the phase).
    """

    def __init__(self, plan: HandPlan, *, tool_body_index: int, p_BT: np.ndarray,
                 period: float, task_info_size: int = 0) -> None:
        super().__init__()
        self._plan = plan
        self._body = int(tool_body_index)
        self._p_BT = np.asarray(p_BT, dtype=float)
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()]))
        self._velocities = self.DeclareAbstractInputPort(
            "body_spatial_velocities", AbstractValue.Make([SpatialVelocity()]))
        self._wrench = self.DeclareVectorInputPort("wrench_world", 6)
        self._task_info = self.DeclareVectorInputPort("task_info", max(task_info_size, 1))
        n = plan.state_size
        self._state = self.DeclareDiscreteState(np.concatenate([plan.initial_state(),
                                                                np.zeros(6)]))
        self._n = n
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        tickets = {self.discrete_state_ticket(self._state)}
        self.DeclareVectorOutputPort("hand_wrench", 6, self._calc_wrench, tickets)
        self.DeclareVectorOutputPort("plan_state", n, self._calc_plan_state, tickets)

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        X_WB = self._poses.Eval(context)[self._body]
        V_WB = self._velocities.Eval(context)[self._body]
        obs = _Observation()
        obs.time = context.get_time()
        obs.X_WT = X_WB @ RigidTransform(self._p_BT)
        p_BT_W = X_WB.rotation() @ self._p_BT
        w, v = V_WB.rotational(), V_WB.translational()
        obs.V_WT = np.concatenate([w, v + np.cross(w, p_BT_W)])
        obs.contact_force_W = self._wrench.Eval(context)[:3]
        obs.body_poses = self._poses.Eval(context)
        obs.task_info = (self._task_info.Eval(context) if self._task_info.HasValue(context)
                         else np.zeros(0))
        state = context.get_discrete_state(self._state).value()
        plan_state, target = self._plan.step(state[:self._n].copy(), obs)
        wrench = hand_wrench(target, obs.X_WT.translation(), obs.X_WT.rotation().matrix(),
                             obs.V_WT[3:], obs.V_WT[:3])
        discrete_state.set_value(self._state, np.concatenate([plan_state, wrench]))

    def _calc_wrench(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._state).value()[self._n:])

    def _calc_plan_state(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._state).value()[:self._n])


@dc.dataclass
class TeacherDoneWatch:
    """Whether a teacher episode may end: its plan's phase (state entry 0) has reached
    `done_phase`, and `settle_time` [s] has passed since (negative: never end early)."""

    hand: TeacherHand
    done_phase: int
    settle_time: float
    done_time: float | None = None  # when the plan reached done_phase

    def finished(self, root: Context) -> bool:
        """Called from the simulator's monitor with the root context."""
        t = root.get_time()
        if self.done_time is None:
            state = self.hand.GetOutputPort("plan_state").Eval(self.hand.GetMyContextFromRoot(root))
            if int(state[0]) == self.done_phase:
                self.done_time = t
            return False
        return self.settle_time >= 0.0 and t >= self.done_time + self.settle_time
