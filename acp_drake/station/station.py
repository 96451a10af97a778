"""Builds the station: the plant with its arms, and per arm the sensing and control stack.

Per arm, in the diagram:
  plant reaction forces --> ForceTorqueSensor --wrench_world--> AdmittanceController (500 Hz)
  AdmittanceController --commanded pose, twist--> CartesianToJoint (differential IK)
  --> plant desired state (in-plant PD)
  plant state --> InverseDynamics (gravity compensation) --> plant actuation (feed-forward)
The admittance controller's target_pose and stiffness inputs are left for the caller to connect
(a scripted path, the teacher, or the policy through the ComplianceDecoder).
"""

from __future__ import annotations

import dataclasses as dc
import math
from collections.abc import Callable, Sequence

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet, SceneGraph
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex, WeldJoint
from pydrake.solvers import Solve
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from acp_drake.config import ArmConfig, Scenario
from acp_drake.errors import UserError
from acp_drake.station.models import (
    TOOL_MODEL_NAMES,
    arm_directives,
    make_parser,
    process_directives,
    tool_model_name,
)
from acp_drake.systems.admittance_controller import AdmittanceController
from acp_drake.systems.cartesian_to_joint import CartesianToJoint
from acp_drake.systems.force_torque_sensor import ForceTorqueSensor, SensorGeometry

UR5E_VELOCITY_LIMIT = math.pi  # rad/s, every joint
# Given both, an arm's initial joint positions must put its TCP this near its initial tool
# pose [m, rad]: a takeover records both from the same instant, so they agree to rounding.
START_POSE_TOLERANCE = (1e-3, 1e-2)


@dc.dataclass
class Arm:
    """Handles of one arm in the built diagram."""

    config: ArmConfig
    model: ModelInstanceIndex
    controller_plant: MultibodyPlant
    sensor: ForceTorqueSensor
    admittance: AdmittanceController
    diff_ik: CartesianToJoint
    q0: np.ndarray  # initial joint positions
    X_WT0: RigidTransform  # initial tool (TCP) pose


@dc.dataclass
class Station:
    """The plant, scene graph and arms added to a DiagramBuilder by `add_station`."""

    plant: MultibodyPlant
    scene_graph: SceneGraph
    arms: list[Arm]

    def arm(self, name: str) -> Arm:
        """The arm called `name`."""
        return next(a for a in self.arms if a.config.name == name)


def add_station(builder: DiagramBuilder, scenario: Scenario,
                initial_tool_poses: list[RigidTransform | None] | None = None,
                extra_directives: list | None = None,
                before_finalize: Callable[[MultibodyPlant], None] | None = None,
                initial_joint_positions: list[Sequence[float] | None] | None = None
                ) -> Station:
    """Adds the plant (environment directives + arms) and each arm's control stack.

    `initial_joint_positions[i]`, if given and not None, is where arm i starts (its TCP must
    then be at `initial_tool_poses[i]`, if that is given too). Otherwise
    `initial_tool_poses[i]`, if given and not None, is where arm i's TCP starts, its joint
    positions solved by inverse kinematics near `home_q`; without either the arm starts at
    `home_q`. A task adds its objects with `extra_directives` and may register more geometry
    in `before_finalize(plant)`.
    """
    plant, scene_graph = AddMultibodyPlant(scenario.plant_config, builder)
    parser = make_parser(plant)
    process_directives(scenario.directives + list(extra_directives or []), plant, parser)
    for arm in scenario.arms:
        process_directives(arm_directives(arm), plant, parser)
    if before_finalize is not None:
        before_finalize(plant)
    plant.Finalize()
    for arm in scenario.arms:
        _exclude_self_collisions(plant, scene_graph, arm)

    arms = []
    for i, arm_config in enumerate(scenario.arms):
        X_WT0 = None if initial_tool_poses is None else initial_tool_poses[i]
        q0 = None if initial_joint_positions is None else initial_joint_positions[i]
        arms.append(_add_arm_stack(builder, scenario, plant, arm_config, X_WT0, q0))
    return Station(plant=plant, scene_graph=scene_graph, arms=arms)


def make_controller_plant(scenario: Scenario, arm: ArmConfig) -> MultibodyPlant:
    """A plant holding only this arm, its sensor and tool (welded at its base pose): the
    controller's model for IK and gravity compensation."""
    plant = MultibodyPlant(scenario.plant_config.time_step)
    process_directives(arm_directives(arm), plant, make_parser(plant))
    plant.Finalize()
    return plant


def _exclude_self_collisions(plant: MultibodyPlant, scene_graph: SceneGraph,
                             arm: ArmConfig) -> None:
    """The arm's own links, sensor and tool never collide with each other."""
    geometries = []
    for name in (arm.name, f"{arm.name}_ft_sensor", tool_model_name(arm)):
        model = plant.GetModelInstanceByName(name)
        for body_index in plant.GetBodyIndices(model):
            geometries += plant.GetCollisionGeometriesForBody(plant.get_body(body_index))
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeWithin(GeometrySet(geometries)))


def _sensor_geometry(plant: MultibodyPlant, arm: ArmConfig) -> SensorGeometry:
    """Locates the sensor-to-tool weld and the tool's inertia and TCP in the sensor frame."""
    tool_model = plant.GetModelInstanceByName(tool_model_name(arm))
    tool_body = plant.GetBodyByName(TOOL_MODEL_NAMES[arm.tool], tool_model)
    weld = next(plant.get_joint(j) for j in plant.GetJointIndices()
                if isinstance(plant.get_joint(j), WeldJoint)
                and plant.get_joint(j).child_body().index() == tool_body.index())
    X_BS = weld.frame_on_child().GetFixedPoseInBodyFrame()
    context = plant.CreateDefaultContext()
    X_ST = plant.GetFrameByName("tcp", tool_model).CalcPose(context, weld.frame_on_child())
    p_BCm = tool_body.CalcCenterOfMassInBodyFrame(context)
    return SensorGeometry(
        weld_index=int(weld.index()),
        sensor_body_index=int(tool_body.index()),
        X_BS=X_BS.GetAsMatrix4(),
        tool_mass=tool_body.default_mass(),
        p_SCm=X_BS.inverse() @ p_BCm,
        X_ST=X_ST.GetAsMatrix4(),
    )


def solve_initial_configuration(controller_plant: MultibodyPlant, arm: ArmConfig,
                                X_WT: RigidTransform) -> np.ndarray:
    """Joint positions placing the TCP at X_WT, as close as possible to `home_q`."""
    tcp = controller_plant.GetFrameByName("tcp")
    ik = InverseKinematics(controller_plant)
    q = ik.q()
    ik.AddPositionConstraint(tcp, [0, 0, 0], controller_plant.world_frame(),
                             X_WT.translation() - 1e-4, X_WT.translation() + 1e-4)
    ik.AddOrientationConstraint(tcp, RollPitchYaw(0, 0, 0).ToRotationMatrix(),
                                controller_plant.world_frame(), X_WT.rotation(), 1e-3)
    home = np.asarray(arm.home_q)
    ik.prog().AddQuadraticErrorCost(np.eye(6), home, q)
    ik.prog().SetInitialGuess(q, home)
    result = Solve(ik.prog())
    if not result.is_success():
        raise UserError(f"arm {arm.name!r}: the initial tool pose {X_WT.translation()} is out "
                        "of reach (inverse kinematics failed)")
    return result.GetSolution(q)


def tool_pose_at(controller_plant: MultibodyPlant, q: Sequence[float]) -> RigidTransform:
    """The TCP's pose in world with the arm at joint positions `q`."""
    ctx = controller_plant.CreateDefaultContext()
    controller_plant.SetPositions(ctx, np.asarray(q, dtype=float))
    return controller_plant.GetFrameByName("tcp").CalcPoseInWorld(ctx)


def _start_configuration(controller_plant: MultibodyPlant, arm: ArmConfig,
                         X_WT0: RigidTransform | None,
                         q0: Sequence[float] | None) -> tuple[np.ndarray, RigidTransform]:
    """The arm's starting joint positions and TCP pose: the joints if given (their TCP checked
    against X_WT0, if given), else IK to X_WT0 near home_q, else home_q."""
    if q0 is None:
        if X_WT0 is None:
            q0 = np.asarray(arm.home_q, dtype=float)
            return q0, tool_pose_at(controller_plant, q0)
        return solve_initial_configuration(controller_plant, arm, X_WT0), X_WT0
    q0 = np.asarray(q0, dtype=float)
    if q0.shape != (controller_plant.num_positions(),):
        raise UserError(f"arm {arm.name!r}: {q0.size} initial joint positions for "
                        f"{controller_plant.num_positions()} joints")
    X_WTq = tool_pose_at(controller_plant, q0)
    if X_WT0 is not None:
        gap = np.linalg.norm(X_WTq.translation() - X_WT0.translation())
        turn = (X_WTq.rotation().inverse() @ X_WT0.rotation()).ToAngleAxis().angle()
        if gap > START_POSE_TOLERANCE[0] or turn > START_POSE_TOLERANCE[1]:
            raise UserError(f"arm {arm.name!r}: its initial joint positions put the tool "
                            f"{1000 * gap:.1f} mm and {np.degrees(turn):.1f} deg from its "
                            "initial tool pose")
    return q0, X_WTq


def _add_arm_stack(builder: DiagramBuilder, scenario: Scenario, plant: MultibodyPlant,
                   arm: ArmConfig, X_WT0: RigidTransform | None,
                   q0: Sequence[float] | None = None) -> Arm:
    model = plant.GetModelInstanceByName(arm.name)
    controller_plant = make_controller_plant(scenario, arm)
    q0, X_WT0 = _start_configuration(controller_plant, arm, X_WT0, q0)
    plant.SetDefaultPositions(model, q0)

    sensor_cfg = arm.sensor
    sensor = builder.AddNamedSystem(f"{arm.name}_ft_sensor", ForceTorqueSensor(
        _sensor_geometry(plant, arm), period=sensor_cfg.period, bias=np.array(sensor_cfg.bias),
        noise_std=np.array(sensor_cfg.noise_std),
        buffer_size=round(sensor_cfg.buffer_duration / sensor_cfg.period)))
    builder.Connect(plant.get_reaction_forces_output_port(),
                    sensor.GetInputPort("reaction_forces"))
    builder.Connect(plant.get_body_poses_output_port(), sensor.GetInputPort("body_poses"))
    if any(s > 0 for s in sensor_cfg.noise_std):
        from pydrake.common import RandomDistribution
        from pydrake.systems.primitives import RandomSource
        noise = builder.AddNamedSystem(f"{arm.name}_ft_noise", RandomSource(
            RandomDistribution.kGaussian, 6, sensor_cfg.period))
        builder.Connect(noise.get_output_port(), sensor.GetInputPort("noise"))

    pose0 = np.concatenate([X_WT0.translation(), X_WT0.rotation().ToQuaternion().wxyz()])
    admittance = builder.AddNamedSystem(f"{arm.name}_admittance",
                                        AdmittanceController(arm.admittance, pose0))
    builder.Connect(sensor.GetOutputPort("wrench_world"), admittance.GetInputPort("wrench_world"))
    tcp = builder.AddNamedSystem(f"{arm.name}_tcp_pose", TcpPose(plant, arm))
    builder.Connect(plant.get_body_poses_output_port(), tcp.get_input_port())
    builder.Connect(tcp.get_output_port(), admittance.GetInputPort("measured_pose"))

    v_max = arm.diff_ik.velocity_limit_fraction * UR5E_VELOCITY_LIMIT * np.ones(6)
    diff_ik = builder.AddNamedSystem(f"{arm.name}_cartesian_to_joint", CartesianToJoint(
        controller_plant, "tcp", period=arm.admittance.period, q0=q0, velocity_limits=v_max))
    builder.Connect(admittance.GetOutputPort("commanded_pose"),
                    diff_ik.GetInputPort("commanded_pose"))
    builder.Connect(admittance.GetOutputPort("commanded_velocity"),
                    diff_ik.GetInputPort("commanded_velocity"))
    builder.Connect(diff_ik.GetOutputPort("desired_state"),
                    plant.get_desired_state_input_port(model))

    gravity = builder.AddNamedSystem(f"{arm.name}_gravity_compensation", InverseDynamics(
        controller_plant, InverseDynamics.InverseDynamicsMode.kGravityCompensation))
    builder.Connect(plant.get_state_output_port(model),
                    gravity.get_input_port_estimated_state())
    builder.Connect(gravity.get_output_port_generalized_force(),
                    plant.get_actuation_input_port(model))
    return Arm(config=arm, model=model, controller_plant=controller_plant, sensor=sensor,
               admittance=admittance, diff_ik=diff_ik, q0=q0, X_WT0=X_WT0)


class TcpPose(LeafSystem):
    """The measured TCP pose [x y z qw qx qy qz] of one arm's tool, from the plant's body
    poses."""

    def __init__(self, plant: MultibodyPlant, arm: ArmConfig) -> None:
        super().__init__()
        model = plant.GetModelInstanceByName(tool_model_name(arm))
        body = plant.GetBodyByName(TOOL_MODEL_NAMES[arm.tool], model)
        self._body = int(body.index())
        self._X_BT = plant.GetFrameByName("tcp", model).GetFixedPoseInBodyFrame()
        self._poses = self.DeclareAbstractInputPort("body_poses",
                                                    AbstractValue.Make([RigidTransform()]))
        self.DeclareVectorOutputPort("pose", 7, self._calc)

    def _calc(self, context, output) -> None:
        X_WT = self._poses.Eval(context)[self._body] @ self._X_BT
        output.SetFromVector(np.concatenate([X_WT.translation(),
                                             X_WT.rotation().ToQuaternion().wxyz()]))
