"""Builds one item-flipping episode driven by the simulated kinesthetic teacher, and scores it.

One UR5e with the point finger. Its admittance controller runs the teaching parameters (no
stiffness, low damping, compliant in six axes, `flip.tool_force_limit` protective stop); the
TeacherHand pushes on the handle following a FlipPlan. The item and the fixture are free
bodies, written as SDF into the episode's work folder; the wrist camera is optional.
"""

from __future__ import annotations

import dataclasses as dc
import math
from pathlib import Path

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import AddModel, ModelDirective
from pydrake.systems.framework import Context, DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from acp_drake.config import AdmittanceConfig, Scenario
from acp_drake.errors import UserError
from acp_drake.policy.deploy import attach_policy, policy_camera_config
from acp_drake.station.cameras import add_wrist_cameras
from acp_drake.station.models import TOOL_MODEL_NAMES, tool_model_name
from acp_drake.station.poses import pose_transform
from acp_drake.station.station import Station, add_station
from acp_drake.systems.teacher_hand import TeacherDoneWatch, TeacherHand
from acp_drake.tasks.flip_objects import (
    FIXTURE,
    FIXTURE_LINK,
    ITEM_LINK,
    LIGHT_FIXTURE,
    TRAIN_ITEMS,
    UNSEEN_ITEMS,
    FixtureSpec,
    ItemSpec,
    item_rotation_deg,
    place_item_against_fixture,
    write_fixture_model,
    write_item_model,
)
from acp_drake.tasks.flip_teacher import (
    FINGER_RADIUS,
    FlipGeometry,
    FlipPlan,
    FlipStyle,
    draw_style,
    least_lifting_push,
)
from acp_drake.tasks.outcome_watch import OutcomeWatch

MONITOR_PERIOD = 0.02  # the monitor reads the item's pose at 50 Hz [s]
PROGRESS_DEG = 1.0  # a rise of the best rotation by this much counts as progress
DROP_PEAK_DEG = 25.0  # "dropped": the item had turned at least this far ...
DROP_FALL_DEG = 15.0  # ... and ended this much below its best
FIXTURE_LOST_M = 0.1  # a fixture pushed further than this [m] fails the trial


@dc.dataclass
class FlipScene:
    """One episode's draw: the item, the fixture, their poses and the teacher's style."""

    item: ItemSpec
    fixture: FixtureSpec
    fixture_pose: tuple[float, float, float]  # x, y, yaw of the wall's face
    gap: float  # the item's +x side from the wall [m]
    X_WF: RigidTransform
    X_WI: RigidTransform
    style: FlipStyle


def user_items(cfg) -> tuple[ItemSpec, ...]:
    """The config's own items (`flip.items`) as ItemSpecs; UserError naming a bad one."""
    specs = []
    for i, item in enumerate(cfg.items):
        try:
            specs.append(ItemSpec(item.name, item.kind, tuple(item.dimensions), item.mass,
                                  item.mu, tuple(item.rgba)))
        except ValueError as e:
            raise UserError(f"flip.items[{i}]: {e}") from None
    return tuple(specs)


def draw_flip_scene(scenario: Scenario, rng: np.random.Generator) -> FlipScene:
    """The scenario's random item (or one of the config's own), fixture, fixture pose
    (jittered), gap and teacher style."""
    cfg = scenario.flip
    items = UNSEEN_ITEMS if cfg.scenario == "unseen_items" else TRAIN_ITEMS
    items = user_items(cfg) or items
    item = items[int(rng.integers(len(items)))]
    fixture = LIGHT_FIXTURE if cfg.scenario == "unstable_fixture" else FIXTURE
    if cfg.scenario == "fixture_pose":
        pose = np.asarray(cfg.other_fixture_poses[int(rng.integers(len(cfg.other_fixture_poses)))],
                          dtype=float)
    else:
        pose = np.asarray(cfg.fixture_pose, dtype=float)
    pose = pose + np.concatenate([rng.uniform(-1, 1, 2) * cfg.position_jitter,
                                  [rng.uniform(-1, 1) * cfg.yaw_jitter]])
    gap = cfg.push_gap if cfg.scenario == "push_and_flip" else 0.0
    try:
        X_WF, X_WI = place_item_against_fixture(item, fixture, tuple(pose), gap=gap)
    except ValueError as e:  # a user's item that this fixture cannot take
        raise UserError(f"flip: {e}") from None
    style = draw_style(rng, item, cfg, light_fixture=fixture.mass < 1.0)
    # Drawn last, and only with a share: the scene as before.
    if cfg.weak_first_push_share > 0.0 and rng.uniform() < cfg.weak_first_push_share:
        weak = cfg.weak_first_push_scale * least_lifting_push(item)
        style = dc.replace(style, first_push_scale=min(1.0, weak / style.pivot_force))
    return FlipScene(item=item, fixture=fixture, fixture_pose=tuple(float(v) for v in pose),
                     gap=gap, X_WF=X_WF, X_WI=X_WI, style=style)


@dc.dataclass
class FlipEpisode:
    """Handles of a built flipping episode, and the simulator's monitor of it.

    Monitor state (updated by `monitor` at MONITOR_PERIOD): `rotation_deg` (the item's turn
    from its initial orientation, flip_objects.item_rotation_deg), `max_rotation_deg`,
    `last_progress_time` (when the best rotation last rose by PROGRESS_DEG).
    """

    scenario: Scenario
    scene: FlipScene
    station: Station
    item_body: object
    fixture_body: object
    hand: TeacherHand | None  # None when a policy drives the arm
    cameras: list
    rotation_deg: float = 0.0
    max_rotation_deg: float = 0.0
    last_progress_time: float = 0.0
    first_retry_time: float | None = None  # when the teacher first backed off to try again
    done: TeacherDoneWatch | None = None  # None when a policy drives the arm
    outcome: OutcomeWatch | None = None  # None when the teacher drives the arm
    _progress_mark: float = 0.0
    _next_check: float = 0.0

    def monitor(self, root: Context) -> bool:
        """Called by the simulator after every step; reads the item's pose at 50 Hz. True once
        the teacher has finished and `teacher_settle_time` has passed, or once a policy
        episode's outcome is settled (OutcomeWatch): the episode may end."""
        t = root.get_time()
        if t < self._next_check:
            return False
        self._next_check = t + MONITOR_PERIOD
        self._update(root)
        if self.outcome is not None:
            return self.outcome.finished(root, self.stands())
        return self.done is not None and self.done.finished(root)

    def stands(self) -> bool:
        """Whether the item stands flipped now: turned past success_deg, not over onto its
        other face (overturn_deg)."""
        cfg = self.scenario.flip
        return cfg.success_deg < self.rotation_deg < cfg.overturn_deg

    def _update(self, root: Context) -> None:
        plant = self.station.plant
        ctx = plant.GetMyContextFromRoot(root)
        R = plant.EvalBodyPoseInWorld(ctx, self.item_body).rotation()
        self.rotation_deg = item_rotation_deg(self.scene.X_WI.rotation(), R)
        self.max_rotation_deg = max(self.max_rotation_deg, self.rotation_deg)
        if self.max_rotation_deg >= self._progress_mark + PROGRESS_DEG:
            self._progress_mark = self.max_rotation_deg
            self.last_progress_time = root.get_time()
        if self.hand is not None and self.first_retry_time is None:
            state = self.hand.GetOutputPort("plan_state").Eval(
                self.hand.GetMyContextFromRoot(root))
            if state[FlipPlan.RETRIES] >= 1:
                self.first_retry_time = root.get_time()

    def summarize(self, root: Context) -> dict:
        """The flipping metrics and the success rule (the item stands flipped at the end).

        failure: None, "force_limit" (the protective stop), "fixture_lost" (the fixture was
        pushed off by more than FIXTURE_LOST_M), "overturned" (turned past overturn_deg, over
        onto its other face), "dropped" (the item had turned past
        DROP_PEAK_DEG and fell back), "stuck" (no progress for `stuck_time` at the end),
        "timeout" (still turning when the episode ended) or, with `teacher_must_finish`,
        "unfinished" (turned, but the teacher had not let go when the episode ended)."""
        self._update(root)
        cfg = self.scenario.flip
        plant = self.station.plant
        ctx = plant.GetMyContextFromRoot(root)
        X_WF = plant.EvalBodyPoseInWorld(ctx, self.fixture_body)
        moved = float(np.linalg.norm(X_WF.translation() - self.scene.X_WF.translation()))
        arm = self.station.arms[0]
        tripped = bool(arm.admittance.GetOutputPort("force_violation").Eval(
            arm.admittance.GetMyContextFromRoot(root))[0])
        success = self.stands()
        failure = None
        if tripped:
            failure = "force_limit"
        elif moved > FIXTURE_LOST_M:
            failure = "fixture_lost"
        elif self.rotation_deg >= cfg.overturn_deg:
            failure = "overturned"
        elif not success:
            if (self.max_rotation_deg > DROP_PEAK_DEG
                    and self.rotation_deg < self.max_rotation_deg - DROP_FALL_DEG):
                failure = "dropped"
            elif root.get_time() - self.last_progress_time > cfg.stuck_time:
                failure = "stuck"
            else:
                failure = "timeout"
        elif self.done is not None and cfg.teacher_must_finish:
            self.done.finished(root)  # notes a finish since the monitor's last look
            if self.done.done_time is None:
                failure = "unfinished"
        summary = {
            "scenario": cfg.scenario,
            "item": self.scene.item.name,
            "rotation_deg": self.rotation_deg,
            "max_rotation_deg": self.max_rotation_deg,
            "fixture_displacement_m": moved,
            "success": failure is None,
            "failure": failure,
        }
        if self.hand is not None:  # the teacher's style of this episode
            # first_retry_s: when the teacher first backed off from a lost item to try again
            # (None: never), where a retry demonstration's weak first push is over
            summary.update(teacher_force_N=self.scene.style.pivot_force,
                           teacher_speed_mps=self.scene.style.pivot_speed,
                           first_retry_s=self.first_retry_time)
        return summary


def _directives(scene: FlipScene, workdir: Path) -> list[ModelDirective]:
    sdfs = [(write_item_model(scene.item, workdir), scene.item.name),
            (write_fixture_model(scene.fixture, workdir), scene.fixture.name)]
    return [ModelDirective(add_model=AddModel(file=f"file://{Path(path).resolve()}", name=name))
            for path, name in sdfs]


def tool_rotation(scene: FlipScene) -> np.ndarray:
    """The finger points down; the tool's x axis (the wrist camera's side) points away from the
    wall, so that the camera looks past the finger at the item and the wall."""
    x_wall = scene.X_WI.rotation().matrix()[:, 0]
    x = -np.array([x_wall[0], x_wall[1], 0.0]) / math.hypot(x_wall[0], x_wall[1])
    z = np.array([0.0, 0.0, -1.0])
    return np.column_stack([x, np.cross(z, x), z])


def _start_pose(scene: FlipScene, R_tool: np.ndarray) -> RigidTransform:
    """Above and behind the item's far end."""
    geometry = FlipGeometry.of(scene.item, scene.style.offset)
    x_I = scene.X_WI.rotation().matrix()[:, 0]
    p = scene.X_WI @ geometry.contact - (FINGER_RADIUS + 0.03) * x_I + [0.0, 0.0, 0.06]
    return RigidTransform(RotationMatrix(R_tool), p)


def _finger_ignores_feet(station: Station, tool_body, item_body) -> None:
    """The finger touches the item's shape only, never its feet: the feet are point-contact
    spheres (1e6 N/m) for a stable rest on the table and the wall, and a finger pressed into
    one gets stiff point contact whose force spikes trip the protective stop."""
    inspector = station.scene_graph.model_inspector()
    feet = [g for g in station.plant.GetCollisionGeometriesForBody(item_body)
            if "foot" in inspector.GetName(g)]
    finger = station.plant.GetCollisionGeometriesForBody(tool_body)
    station.scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeBetween(GeometrySet(finger), GeometrySet(feet)))


def build_flip_episode(builder: DiagramBuilder, scenario: Scenario, workdir: Path,
                       policy=None) -> FlipEpisode:
    """Adds the item and fixture and what drives the arm: the teacher's hand (teaching mode) or,
    given a loaded `policy`, that policy through the evaluation controller."""
    cfg = scenario.flip
    if len(scenario.arms) != 1 or scenario.arms[0].tool != "finger":
        raise UserError("the flip task (teacher or policy) needs one arm with the finger "
                        "(diagrams/flip.yaml)")
    rng = np.random.default_rng(scenario.random_seed)
    scene = draw_flip_scene(scenario, rng)
    arm_config = scenario.arms[0]
    controller = (AdmittanceConfig.teaching() if policy is None
                  else AdmittanceConfig.evaluation())
    controller.force_limit = cfg.tool_force_limit
    controller.period = arm_config.admittance.period
    arm_config.admittance = controller
    R_tool = tool_rotation(scene)
    takeover = cfg.takeover if cfg.takeover.active() else None
    if takeover is not None and policy is not None:
        raise UserError("flip.takeover starts a teacher episode where a policy lost the item; "
                        "a policy run starts from the task's own start")
    X_WT0 = _start_pose(scene, R_tool) if takeover is None else pose_transform(
        takeover.tool_pose)
    station = add_station(builder, scenario, extra_directives=_directives(scene, workdir),
                          initial_tool_poses=[X_WT0],
                          initial_joint_positions=[None if takeover is None
                                                   else takeover.arm_q or None])
    plant = station.plant
    item_body = plant.GetBodyByName(ITEM_LINK, plant.GetModelInstanceByName(scene.item.name))
    fixture_body = plant.GetBodyByName(FIXTURE_LINK,
                                       plant.GetModelInstanceByName(scene.fixture.name))
    plant.SetDefaultFloatingBaseBodyPose(
        item_body, scene.X_WI if takeover is None else pose_transform(takeover.item_pose))
    plant.SetDefaultFloatingBaseBodyPose(
        fixture_body, scene.X_WF if takeover is None else pose_transform(takeover.fixture_pose))

    arm = station.arms[0]
    tool_model = plant.GetModelInstanceByName(tool_model_name(arm.config))
    tool_body = plant.GetBodyByName(TOOL_MODEL_NAMES[arm.config.tool], tool_model)
    _finger_ignores_feet(station, tool_body, item_body)
    hand = None
    if policy is None:
        hand = _add_teacher(builder, scene, station, arm, cfg, tool_body, item_body,
                            fixture_body, R_tool)
    camera = cfg.camera if policy is None else policy_camera_config(cfg.camera, policy)
    cameras = add_wrist_cameras(builder, station, camera)
    if policy is not None:
        attach_policy(builder, station, cameras, policy, seed=scenario.random_seed)
    done = None if hand is None else TeacherDoneWatch(hand, FlipPlan.DONE,
                                                      scenario.teacher_settle_time)
    outcome = None if policy is None else OutcomeWatch(station.arms, scenario.policy_settle_time)
    return FlipEpisode(scenario=scenario, scene=scene, station=station, item_body=item_body,
                       fixture_body=fixture_body, hand=hand, cameras=cameras, done=done,
                       outcome=outcome)


def _add_teacher(builder, scene: FlipScene, station: Station, arm, cfg, tool_body, item_body,
                 fixture_body, R_tool) -> TeacherHand:
    """The teacher's hand on the handle, following a FlipPlan; the arm has no stiffness."""
    plant = station.plant
    tool_model = plant.GetModelInstanceByName(tool_model_name(arm.config))
    p_BT = plant.GetFrameByName("tcp", tool_model).GetFixedPoseInBodyFrame().translation()
    plan = FlipPlan(scene.item, scene.style, item_body_index=int(item_body.index()),
                    fixture_body_index=int(fixture_body.index()),
                    R_WI0=scene.X_WI.rotation().matrix(), p_WI0=scene.X_WI.translation(),
                    slide_first=cfg.scenario == "push_and_flip", release_deg=cfg.release_deg,
                    release_rest_time=cfg.release_rest_time, on_force=cfg.contact_on_force,
                    tool_rotation=R_tool, lost_at=np.asarray(cfg.takeover.tool_pose[:3])
                    if cfg.takeover.active() else None)
    hand = builder.AddNamedSystem(f"{arm.config.name}_teacher_hand", TeacherHand(
        plan, tool_body_index=int(tool_body.index()), p_BT=p_BT,
        period=arm.config.admittance.period))
    builder.Connect(plant.get_body_poses_output_port(), hand.GetInputPort("body_poses"))
    builder.Connect(plant.get_body_spatial_velocities_output_port(),
                    hand.GetInputPort("body_spatial_velocities"))
    builder.Connect(arm.sensor.GetOutputPort("wrench_world"), hand.GetInputPort("wrench_world"))
    builder.Connect(hand.GetOutputPort("hand_wrench"), arm.admittance.GetInputPort("hand_wrench"))
    pose0 = np.concatenate([arm.X_WT0.translation(), arm.X_WT0.rotation().ToQuaternion().wxyz()])
    builder.Connect(builder.AddSystem(ConstantVectorSource(pose0)).get_output_port(),
                    arm.admittance.GetInputPort("target_pose"))
    builder.Connect(builder.AddSystem(ConstantVectorSource(np.zeros(9))).get_output_port(),
                    arm.admittance.GetInputPort("stiffness"))

    return hand
