"""A wrist force-torque sensor read from the reaction wrench of the sensor-to-tool weld."""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce
from pydrake.systems.framework import (
    BasicVector,
    Context,
    DiscreteValues,
    LeafSystem,
    ValueProducer,
)

from acp_drake.control.wrench import compensate, reading_from_reaction


@dc.dataclass(frozen=True)
class SensorGeometry:
    """What the sensor system must know of the plant: where to read, and the tool it carries.

    `weld_index` indexes the plant's reaction-force vector (the weld whose child is the tool and
    whose child frame is the sensor's measurement frame S); `sensor_body_index` indexes the
    plant's body-pose vector; X_BS places S on that body; the tool's mass and centre of mass
    (in S) and its TCP frame T (X_ST) serve the compensation.
    """

    weld_index: int
    sensor_body_index: int
    X_BS: np.ndarray
    tool_mass: float
    p_SCm: np.ndarray
    X_ST: np.ndarray


class ForceTorqueSensor(LeafSystem):
    """Reads the weld reaction every plant step, like a real wrist sensor.

    Input ports:
      reaction_forces: the plant's reaction forces (vector of SpatialForce).
      body_poses: the plant's body poses (vector of RigidTransform), for the sensor's
        orientation in the gravity compensation.
      noise: optional 6-vector of unit white noise (e.g. Drake's RandomSource), scaled by
        `noise_std`; unconnected means no noise.
    Output ports:
      wrench_raw: the reading in the sensor frame S, the load on the sensor's tool side: the
        tool's weight, contacts and bias included. A tool pressed down on a table reads +z up.
      wrench: the compensated wrench (bias and tool weight removed) about the TCP in the tool
        frame T; about zero in free air. The controller, labels and policy use this one.
      wrench_world: the compensated wrench about the TCP, expressed in world.
      wrench_buffer: the last `buffer_size` compensated wrenches (tool frame), oldest first,
        flattened row-major (buffer_size x 6), one sample per `period`.
    The live ports are direct feedthrough of the plant's sampled reaction output (no added
    sample-and-hold delay in the 500 Hz force loop).
    """

    def __init__(self, geometry: SensorGeometry, *, period: float,
                 bias: np.ndarray | None = None, noise_std: np.ndarray | None = None,
                 buffer_size: int = 1000) -> None:
        super().__init__()
        self._geometry = geometry
        self._bias = np.zeros(6) if bias is None else np.asarray(bias, dtype=float)
        self._noise_std = np.zeros(6) if noise_std is None else np.asarray(noise_std, float)
        self._buffer_size = int(buffer_size)
        self._period = period
        self._R_BS, self._R_ST = geometry.X_BS[:3, :3].copy(), geometry.X_ST[:3, :3].copy()
        self._reaction_port = self.DeclareAbstractInputPort(
            "reaction_forces", AbstractValue.Make([SpatialForce()]))
        self._poses_port = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()]))
        self._noise_port = self.DeclareVectorInputPort("noise", 6)
        # The live outputs follow the plant's (sampled) reaction output, so they change once per
        # plant step; the rolling buffer is a discrete state sampled every `period`.
        # Buffer state: write index (1) then the ring of compensated wrenches.
        self._buffer = self.DeclareDiscreteState(1 + 6 * self._buffer_size)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._sample)
        # One reading per plant step, shared by the buffer sample and the three live ports
        # (the controller reads wrench_world at the same instants): measure() costs ~0.1 ms.
        inputs = {self.all_input_ports_ticket()}
        self._reading = self.DeclareCacheEntry(
            "reading", ValueProducer(allocate=AbstractValue.Make(np.zeros(18)).Clone,
                                     calc=self._calc_reading), inputs)
        reading = {self._reading.ticket()}
        self.DeclareVectorOutputPort("wrench_raw", 6, self._calc(0), reading)
        self.DeclareVectorOutputPort("wrench", 6, self._calc(1), reading)
        self.DeclareVectorOutputPort("wrench_world", 6, self._calc(2), reading)
        self.DeclareVectorOutputPort("wrench_buffer", 6 * self._buffer_size, self._calc_buffer,
                                     {self.discrete_state_ticket(self._buffer)})

    @property
    def period(self) -> float:
        """Sample period [s]."""
        return self._period

    @property
    def buffer_size(self) -> int:
        """Number of samples in `wrench_buffer`."""
        return self._buffer_size

    def measure(self, context: Context) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(raw in S, compensated in T about the TCP, compensated in world about the TCP)."""
        g = self._geometry
        F = self._reaction_port.Eval(context)[g.weld_index]
        raw = reading_from_reaction(np.concatenate([F.translational(), F.rotational()]))
        raw = raw + self._bias
        if self._noise_port.HasValue(context):
            raw = raw + self._noise_std * self._noise_port.Eval(context)
        R_WB = self._poses_port.Eval(context)[g.sensor_body_index].rotation().matrix()
        R_WS = R_WB @ self._R_BS
        comp = compensate(raw, self._bias, R_WS, g.tool_mass, g.p_SCm, g.X_ST)
        R_WT = R_WS @ self._R_ST
        return raw, comp, (R_WT @ comp.reshape(2, 3).T).T.ravel()

    def _sample(self, context: Context, discrete_state: DiscreteValues) -> None:
        buffer = discrete_state.get_mutable_value(self._buffer)
        index = int(buffer[0])
        buffer[1 + 6 * index:7 + 6 * index] = self._reading.Eval(context)[6:12]
        buffer[0] = (index + 1) % self._buffer_size

    def _calc_reading(self, context: Context, value: AbstractValue) -> None:
        """The cached reading: measure()'s three wrenches, concatenated (18)."""
        value.set_value(np.concatenate(self.measure(context)))

    def _calc(self, which: int):
        def calc(context: Context, output: BasicVector) -> None:
            output.SetFromVector(self._reading.Eval(context)[6 * which:6 * which + 6])
        return calc

    def _calc_buffer(self, context: Context, output: BasicVector) -> None:
        buffer = context.get_discrete_state(self._buffer).value()
        ring = buffer[1:].reshape(self._buffer_size, 6)
        output.SetFromVector(np.roll(ring, -int(buffer[0]), axis=0).ravel())
