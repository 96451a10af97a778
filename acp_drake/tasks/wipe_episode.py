"""Builds one vase-wiping episode driven by the simulated kinesthetic teacher, and scores it.

Arm 0 wipes, arm 1 holds. Both admittance controllers run the teaching parameters (no
stiffness, low damping, compliant in six axes); the TeacherHand of each arm pushes on the
handle. MarkCleaner wipes mark cells by the contact physics; ObjectPush perturbs the vase in
the perturbation scenarios; each tool carries a wrist camera.
"""

from __future__ import annotations

import dataclasses as dc
import math
from pathlib import Path

import numpy as np
from pydrake.geometry import Role
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.tree import BodyIndex, RigidBody
from pydrake.systems.framework import Context, DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from acp_drake.config import AdmittanceConfig, Scenario, WipeTakeoverConfig
from acp_drake.errors import UserError
from acp_drake.policy.deploy import attach_policy, policy_camera_config
from acp_drake.station.cameras import add_wrist_cameras
from acp_drake.station.models import TOOL_MODEL_NAMES, tool_model_name
from acp_drake.station.poses import pose_transform
from acp_drake.station.station import Station, add_station
from acp_drake.systems.contact_pairs import contact_surface_between
from acp_drake.systems.mark_cleaner import MarkCleaner
from acp_drake.systems.object_push import ObjectPush
from acp_drake.systems.teacher_hand import TeacherDoneWatch, TeacherHand
from acp_drake.tasks.outcome_watch import OutcomeWatch
from acp_drake.tasks.vase import (
    is_clean_enough,
    largest_remaining_patch_bbox_cm,
    remaining_area_cm2,
)
from acp_drake.tasks.wipe import (
    VASE_MODEL,
    WipeScene,
    draw_push_force,
    draw_scene,
    foot_radius,
)
from acp_drake.tasks.wipe_teacher import (
    HoldPlan,
    VaseSurface,
    WipePlan,
    tool_rotation_facing,
    untipping_press_force,
)

WIPER, HOLDER = 0, 1
OUTCOME_PERIOD = 0.1  # a policy episode's success is checked at 10 Hz [s]


@dc.dataclass
class WipeEpisode:
    """Handles of a built wiping episode."""

    scenario: Scenario
    scene: WipeScene
    station: Station
    cleaner: MarkCleaner
    push: ObjectPush | None
    cameras: list
    vase_body: RigidBody
    done: TeacherDoneWatch | None = None  # the wiping teacher's; None when a policy drives
    outcome: OutcomeWatch | None = None  # None when the teacher drives
    removed: set = dc.field(default_factory=set)
    _next_check: float = 0.0

    def monitor(self, root: Context) -> bool:
        """Called by the simulator after every step. True once the wiping teacher has finished
        (its last stroke lifted off) and `teacher_settle_time` has passed, or once a policy
        episode's outcome is settled (OutcomeWatch, checked at 10 Hz): the episode may end."""
        self.show_wiped_cells(root)
        if self.outcome is None:
            return self.done is not None and self.done.finished(root)
        if root.get_time() < self._next_check:
            return False
        self._next_check = root.get_time() + OUTCOME_PERIOD
        return self.outcome.finished(root, self.succeeds_now(root))

    def succeeds_now(self, root: Context) -> bool:
        """The success rule at this instant, with the sponge off the vase."""
        grid, wipes, in_contact = self.cleaning(root)
        return (not in_contact and wipes <= self.scenario.wipe.max_wipes
                and is_clean_enough(grid))

    def cleaning(self, root: Context) -> tuple:
        """(the mark grid as it stands, completed wipes, whether the sponge is on the vase)."""
        ctx = self.cleaner.GetMyContextFromRoot(root)
        grid = dc.replace(self.scene.mark, dirty=self.cleaner.dirty_grid(ctx))
        wipes = int(self.cleaner.GetOutputPort("wipes").Eval(ctx)[0])
        return grid, wipes, bool(self.cleaner.GetOutputPort("in_contact").Eval(ctx)[0] > 0.5)

    def show_wiped_cells(self, root: Context) -> None:
        """Removes the wiped cells' visual patches from the scene (the cameras and Meshcat see
        them vanish). Called from the simulator's monitor: only it may change SceneGraph's
        context from outside."""
        dirty = self.cleaner.dirty_grid(self.cleaner.GetMyContextFromRoot(root))
        # This runs every plant step, the cleaner only every cleaning period, and cleaning only
        # clears cells: while the dirty count matches the shown patches, nothing has changed.
        if np.count_nonzero(dirty) == len(self.scene.mark_geometry) - len(self.removed):
            return
        scene_graph = self.station.scene_graph
        sg_context = scene_graph.GetMyMutableContextFromRoot(root)
        source = self.station.plant.get_source_id()
        for cell, geometry in self.scene.mark_geometry.items():
            if cell not in self.removed and not dirty[cell]:
                for role in (Role.kPerception, Role.kIllustration):
                    scene_graph.RemoveRole(sg_context, source, geometry, role)
                self.removed.add(cell)

    def vase_motion(self, root: Context) -> dict:
        """vase_turn_deg (its rotation from the start pose, about any axis) and vase_shift_cm
        (its horizontal displacement)."""
        plant = self.station.plant
        X_WV = plant.EvalBodyPoseInWorld(plant.GetMyContextFromRoot(root), self.vase_body)
        X_0 = self.scene.X_WV
        turn = (X_0.rotation().inverse() @ X_WV.rotation()).ToAngleAxis().angle()
        shift = X_WV.translation()[:2] - X_0.translation()[:2]
        return {"vase_turn_deg": float(np.degrees(turn)),
                "vase_shift_cm": float(100.0 * np.linalg.norm(shift))}

    def summarize(self, root: Context) -> dict:
        """The wiping metrics and the paper's success rule."""
        grid, wipes, in_contact = self.cleaning(root)
        wipes += int(in_contact)  # a stroke still in contact at the end counts
        first_end = float(self.cleaner.GetOutputPort("first_wipe_end").Eval(
            self.cleaner.GetMyContextFromRoot(root))[0])
        peak, tripped = 0.0, False
        for arm in self.station.arms:
            a_ctx = arm.admittance.GetMyContextFromRoot(root)
            peak = max(peak, float(arm.admittance.GetOutputPort("peak_force").Eval(a_ctx)[0]))
            tripped |= bool(arm.admittance.GetOutputPort("force_violation").Eval(a_ctx)[0])
        clean = is_clean_enough(grid)
        cfg = self.scenario.wipe
        failure = None
        if tripped:
            failure = "force_limit"
        elif not clean:
            failure = "mark_left"
        elif wipes > cfg.max_wipes:
            failure = "too_many_wipes"
        return {
            "scenario": cfg.scenario,
            "remaining_mark_cm2": remaining_area_cm2(grid),
            "initial_mark_cm2": remaining_area_cm2(self.scene.mark_initial),
            "largest_patch_cm": list(largest_remaining_patch_bbox_cm(grid)),
            "wipes": wipes,
            # when the first wipe was counted, its contact off for MarkCleaner's release time
            # (None: no wipe ended): where a recovery demonstration's cut-short stroke is over
            "first_wipe_end_s": first_end if first_end >= 0.0 else None,
            # how far the vase turned and slid from its start: a vase dragged round by the
            # wiping turns the mark away from the wiping arm's reach
            **self.vase_motion(root),
            "success": failure is None,
            "failure": failure,
        }


def build_wipe_episode(builder: DiagramBuilder, scenario: Scenario, workdir: Path,
                       policy=None) -> WipeEpisode:
    """Adds the vase scene, the cleaner and the perturbation, and what drives the arms: the
    teacher (both arms in teaching mode) or, given a loaded `policy`, that policy through the
    evaluation controller (REFERENCE.md section 3)."""
    cfg = scenario.wipe
    if len(scenario.arms) != 2:
        raise UserError("the wipe task (teacher or policy) needs two arms "
                        "(diagrams/wipe_bimanual.yaml)")
    takeover = cfg.takeover if cfg.takeover.active() else None
    if takeover is not None and policy is not None:
        raise UserError("wipe.takeover starts a teacher episode where a policy left off; a "
                        "policy run starts from the task's own start")
    rng = np.random.default_rng(scenario.random_seed)
    scene = draw_scene(cfg, rng)
    # The teacher's homes, and where the tools start unless the teacher takes over.
    start_poses = tool_start_poses(scene)
    if takeover is not None:
        _continue_from(scene, takeover)
    for i, arm in enumerate(scenario.arms):
        preset = AdmittanceConfig.teaching if policy is None else AdmittanceConfig.evaluation
        controller = preset(two_arms=True, holding=i == HOLDER)
        controller.force_limit = cfg.tool_force_limit
        controller.period = arm.admittance.period
        arm.admittance = controller
    station = add_station(builder, scenario, extra_directives=scene.directives(workdir, cfg),
                          before_finalize=scene.add_mark_geometry,
                          initial_tool_poses=start_poses if takeover is None else [
                              pose_transform(takeover.wiper_pose),
                              pose_transform(takeover.holder_pose)],
                          initial_joint_positions=None if takeover is None else [
                              takeover.wiper_q or None, takeover.holder_q or None])
    plant = station.plant
    vase_body = plant.GetBodyByName(VASE_MODEL, plant.GetModelInstanceByName(VASE_MODEL))
    plant.SetDefaultFloatingBaseBodyPose(vase_body, scene.X_WV)
    surface = VaseSurface(scene.shape, int(vase_body.index()))

    tools = []
    for arm in station.arms:
        model = plant.GetModelInstanceByName(tool_model_name(arm.config))
        body = plant.GetBodyByName(TOOL_MODEL_NAMES[arm.config.tool], model)
        p_BT = plant.GetFrameByName("tcp", model).GetFixedPoseInBodyFrame().translation()
        tools.append((body, p_BT))

    cleaner = builder.AddNamedSystem("mark_cleaner", MarkCleaner(
        scene.mark, sponge_geometries=plant.GetCollisionGeometriesForBody(tools[WIPER][0]),
        vase_geometries=plant.GetCollisionGeometriesForBody(vase_body),
        sponge_body_index=int(tools[WIPER][0].index()), vase_body_index=int(vase_body.index()),
        period=cfg.cleaning_period, pressure_threshold=cfg.pressure_threshold,
        speed_threshold=cfg.speed_threshold, on_force=cfg.contact_on_force,
        off_force=cfg.contact_off_force))
    wiper_sensor = station.arms[WIPER].sensor
    builder.Connect(plant.get_contact_results_output_port(), cleaner.GetInputPort(
        "contact_results"))
    builder.Connect(plant.get_body_poses_output_port(), cleaner.GetInputPort("body_poses"))
    builder.Connect(plant.get_body_spatial_velocities_output_port(),
                    cleaner.GetInputPort("body_spatial_velocities"))
    builder.Connect(wiper_sensor.GetOutputPort("wrench_world"),
                    cleaner.GetInputPort("wrench_world"))

    done = None
    if policy is None:
        wiper_hand = _add_teacher(builder, scene, station, surface, cleaner, tools, cfg,
                                  home=start_poses[WIPER].translation(),
                                  takeover=takeover)
        done = TeacherDoneWatch(wiper_hand, WipePlan.DONE, scenario.teacher_settle_time)
    push = _add_perturbation(builder, scenario, station, scene, int(vase_body.index()),
                             tools[WIPER], rng)
    camera = cfg.camera if policy is None else policy_camera_config(cfg.camera, policy)
    cameras = add_wrist_cameras(builder, station, camera)
    if policy is not None:
        attach_policy(builder, station, cameras, policy, seed=scenario.random_seed)
    outcome = None if policy is None else OutcomeWatch(station.arms, scenario.policy_settle_time)
    return WipeEpisode(scenario=scenario, scene=scene, station=station, cleaner=cleaner,
                       push=push, cameras=cameras, vase_body=vase_body, done=done, outcome=outcome)


def _continue_from(scene: WipeScene, takeover: WipeTakeoverConfig) -> None:
    """The scene where a policy left off: the vase where it stood then, and only the mark cells
    it left (the cameras and the metrics see no others)."""
    cells = np.asarray(takeover.dirty_cells, dtype=int)
    if cells.size and cells.max() >= scene.mark.dirty.size:
        raise UserError(f"wipe.takeover.dirty_cells: cell {int(cells.max())} is outside this "
                        f"seed's mark grid of {scene.mark.dirty.size} cells")
    dirty = np.zeros(scene.mark.dirty.shape, dtype=bool)
    dirty.flat[cells] = True
    scene.mark.dirty = dirty
    scene.mark_initial = dc.replace(scene.mark, dirty=dirty.copy())
    scene.X_WV = pose_transform(takeover.vase_pose)


def _hold_spot(scene: WipeScene, takeover: WipeTakeoverConfig | None) -> tuple[float, float]:
    """(vase angle, height) the holding hand holds: the side facing its arm at mid height, or,
    taking over, where the hand was (its TCP in the vase frame)."""
    if takeover is None:
        yaw = scene.X_WV.rotation().ToRollPitchYaw().yaw_angle()
        return math.pi / 2 - yaw, 0.45 * scene.shape.height
    p_V = scene.X_WV.inverse() @ np.asarray(takeover.holder_pose[:3])
    return math.atan2(p_V[1], p_V[0]), float(np.clip(p_V[2], 0.0, scene.shape.height))


def _add_teacher(builder, scene: WipeScene, station: Station, surface: VaseSurface,
                 cleaner: MarkCleaner, tools: list, cfg, home: np.ndarray,
                 takeover: WipeTakeoverConfig | None) -> TeacherHand:
    """Each arm's teacher hand (wiping or holding plan) on its handle; no stiffness. The
    wiping hand goes `home` when done. Returns the wiping arm's hand."""
    plant = station.plant
    hold_theta, hold_z = _hold_spot(scene, takeover)
    plans = [
        WipePlan(surface, scene.mark, force=untipping_press_force(
                     scene.press_force, scene.shape, scene.mark, cfg.vase_mass,
                     foot_radius(scene.shape)), speed=scene.stroke_speed,
                 max_strokes=cfg.max_strokes, start_time=cfg.wiper_start_time,
                 first_stroke_reach=scene.first_stroke_reach,
                 return_offset=cfg.return_stroke_offset,
                 on_force=cfg.contact_on_force,
                 off_force=cfg.contact_off_force,
                 home=home),
        HoldPlan(surface, theta=hold_theta, z=hold_z,
                 force=cfg.hold_force, on_force=cfg.contact_on_force,
                 calm=cfg.calm_hold_touch, lead=cfg.hold_touch_lead,
                 slow_zone=cfg.hold_touch_slow_zone, grips=takeover is not None),
    ]
    hands = []
    for i, arm in enumerate(station.arms):
        body, p_BT = tools[i]
        hand = builder.AddNamedSystem(f"{arm.config.name}_teacher_hand", TeacherHand(
            plans[i], tool_body_index=int(body.index()), p_BT=p_BT,
            period=arm.config.admittance.period, task_info_size=scene.mark.dirty.size))
        builder.Connect(plant.get_body_poses_output_port(), hand.GetInputPort("body_poses"))
        builder.Connect(plant.get_body_spatial_velocities_output_port(),
                        hand.GetInputPort("body_spatial_velocities"))
        builder.Connect(arm.sensor.GetOutputPort("wrench_world"),
                        hand.GetInputPort("wrench_world"))
        builder.Connect(cleaner.GetOutputPort("dirty"), hand.GetInputPort("task_info"))
        builder.Connect(hand.GetOutputPort("hand_wrench"),
                        arm.admittance.GetInputPort("hand_wrench"))
        pose0 = np.concatenate([arm.X_WT0.translation(),
                                arm.X_WT0.rotation().ToQuaternion().wxyz()])
        builder.Connect(builder.AddSystem(ConstantVectorSource(pose0)).get_output_port(),
                        arm.admittance.GetInputPort("target_pose"))
        builder.Connect(builder.AddSystem(ConstantVectorSource(np.zeros(9))).get_output_port(),
                        arm.admittance.GetInputPort("stiffness"))
        hands.append(hand)
    return hands[WIPER]


def tool_start_poses(scene: WipeScene) -> list[RigidTransform]:
    """Each tool starts 12 cm off the vase, facing the spot its hand goes to first."""
    R_WV = scene.X_WV.rotation().matrix()
    yaw = math.atan2(R_WV[1, 0], R_WV[0, 0])
    spots = [(scene.mark.theta_centre, 0.6 * scene.shape.height),
             (math.pi / 2 - yaw, 0.45 * scene.shape.height)]
    poses = []
    for theta, z in spots:
        p = scene.X_WV @ scene.shape.point(theta, z)
        n = R_WV @ scene.shape.normal(theta, z)
        R = tool_rotation_facing(n, np.array([0.0, 0.0, 1.0]))
        poses.append(RigidTransform(RotationMatrix(R), p + 0.12 * n))
    return poses


def _add_perturbation(builder, scenario, station, scene, vase_index, wiper_tool, rng):
    """The perturbation scenarios: push the vase just before the wiping sponge touches it, or
    0.6 s after it first does."""
    cfg = scenario.wipe
    if cfg.scenario not in ("perturb_before_contact", "perturb_after_contact"):
        return None
    force = draw_push_force(cfg, rng)
    body, p_BT = wiper_tool
    shape = scene.shape
    plant = station.plant
    sponge = plant.GetCollisionGeometriesForBody(body)
    vase = plant.GetCollisionGeometriesForBody(plant.get_body(BodyIndex(vase_index)))
    contact_since = [None]  # the trigger's memory: when the sponge first touched (one episode)

    def before_contact(t, poses, wrench, contacts) -> bool:
        X_WT = poses[int(body.index())] @ RigidTransform(p_BT)
        p_V = poses[vase_index].inverse() @ X_WT.translation()
        gap = math.hypot(p_V[0], p_V[1]) - float(shape.radius(p_V[2]))
        return t > 1.5 and gap < 0.03 and np.linalg.norm(wrench[:3]) < cfg.contact_on_force

    def after_contact(t, poses, wrench, contacts) -> bool:
        # Contact is the sponge's patch on the vase with the sensor above the contact force,
        # as MarkCleaner counts a stroke: the arms' start and a re-plan's jerk read more than
        # that force in free air, and with the sensor alone the push came before contact.
        if np.linalg.norm(wrench[:3]) > cfg.contact_on_force:
            if contact_since[0] is None and contact_surface_between(contacts, sponge, vase):
                contact_since[0] = t
            return contact_since[0] is not None and t - contact_since[0] > 0.6
        return False

    trigger = before_contact if cfg.scenario == "perturb_before_contact" else after_contact
    push = builder.AddNamedSystem("vase_push", ObjectPush(
        BodyIndex(vase_index), force, cfg.push_duration, trigger))
    builder.Connect(plant.get_body_poses_output_port(), push.GetInputPort("body_poses"))
    builder.Connect(plant.get_contact_results_output_port(),
                    push.GetInputPort("contact_results"))
    builder.Connect(station.arms[WIPER].sensor.GetOutputPort("wrench_world"),
                    push.GetInputPort("wrench_world"))
    builder.Connect(push.GetOutputPort("applied_force"),
                    plant.get_applied_spatial_force_input_port())
    return push

