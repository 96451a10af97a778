"""Configuration dataclasses of a scenario, read from the YAML files under `diagrams/`.

A scenario follows Drake's `examples/hardware_sim` pattern: one `Scenario` dataclass with
documented fields and defaults, loaded by `yaml_load_typed` from a file and optionally overridden
by a YAML snippet (`--scenario_text`). Drake's own config structs (`MultibodyPlantConfig`,
`SimulatorConfig`, `VisualizationConfig`, `ModelDirective`, `Transform`) are used where they fit.
"""

# No `from __future__ import annotations` here: yaml_load_typed reads the field types at run
# time.
import dataclasses as dc
import math
from pathlib import Path

import numpy as np
from pydrake.common.schema import Transform
from pydrake.common.yaml import yaml_load_typed
from pydrake.multibody.parsing import ModelDirective
from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.analysis import SimulatorConfig
from pydrake.visualization import VisualizationConfig

from acp_drake.control.compliance import validate_stiffness
from acp_drake.dataset.layout import DEFAULT_CAMERA_FOV_DEG, DEFAULT_CAMERA_MOUNT
from acp_drake.errors import UserError

REPO_ROOT = Path(__file__).resolve().parent.parent
MODELS_DIR = REPO_ROOT / "models"
DIAGRAMS_DIR = REPO_ROOT / "diagrams"

TOOLS = ("sponge", "finger")
TASKS = ("wipe", "flip")


@dc.dataclass
class ForceTorqueSensorConfig:
    """The simulated wrist force-torque sensor."""

    # Sample period [s]; must be a multiple of the plant time step (one sample per step is the
    # plant rate, >= 1 kHz with the default 1 ms step).
    period: float = 0.001
    # Constant offset added to the raw reading: fx fy fz [N], tx ty tz [N m], sensor frame.
    bias: list[float] = dc.field(default_factory=lambda: [0.0] * 6)
    # Standard deviation of the white noise added to the raw reading, same units and order.
    noise_std: list[float] = dc.field(default_factory=lambda: [0.05] * 3 + [0.002] * 3)
    # Length of the rolling window of compensated wrenches kept for the force encoders [s].
    buffer_duration: float = 1.0


@dc.dataclass
class AdmittanceConfig:
    """The 500 Hz admittance law M a + D v + K (x - x_target) = f_ext (REFERENCE.md section 3).

    The defaults are the evaluation set for one arm; `teaching()` and `evaluation()` give the
    published parameter sets.
    """

    period: float = 0.002
    # "translation": 3-D compliant translation, rotation tracked stiffly; "6d": rotation too.
    mode: str = "translation"
    mass: float = 0.1  # virtual mass [kg]
    damping: float = 10.0  # translational damping [N s/m]
    rotational_inertia: float = 0.001  # [kg m^2], "6d" mode only
    rotational_damping: float = 0.3  # [N m s/rad], "6d" mode only
    rotational_stiffness: float = 50.0  # [N m/rad], "6d" mode only
    spring_force_clamp: float = 50.0  # the spring force |K (x - x_target)| is clamped here [N]
    # Protective stop: a compensated force above this [N] freezes the arm and flags the episode.
    force_limit: float = 60.0
    # The stop (and the peak-force figure) watch the force through a first-order low-pass of
    # this time constant [s], as a robot's protective stop does: a single-sample contact spike
    # does not trip it. 0 watches the raw force.
    force_filter_tau: float = 0.01
    # Anti-windup: the command stays within these of the measured TCP pose [m], [rad] (0: off).
    max_tracking_error: float = 0.02
    max_tracking_angle: float = 0.15

    @classmethod
    def evaluation(cls, *, two_arms: bool = False, holding: bool = False) -> "AdmittanceConfig":
        """The controller used when a policy runs (REFERENCE.md section 3)."""
        return cls(mass=0.2 if holding else 0.1, damping=20.0 if two_arms else 10.0,
                   spring_force_clamp=50.0)

    @classmethod
    def teaching(cls, *, two_arms: bool = False, holding: bool = False) -> "AdmittanceConfig":
        """Kinesthetic teaching: no stiffness, low damping, compliant in all six axes."""
        damping = (20.0 if holding else 4.0) if two_arms else 3.5
        return cls(mode="6d", mass=0.2 if holding else 0.1, damping=damping,
                   rotational_stiffness=0.0, spring_force_clamp=15.0)


@dc.dataclass
class DiffIkConfig:
    """Differential inverse kinematics from the commanded tool pose to joint positions."""

    # Fraction of the UR5e's joint velocity limits (pi rad/s) that the IK may use.
    velocity_limit_fraction: float = 0.8


@dc.dataclass
class ArmConfig:
    """One UR5e with its wrist sensor and tool."""

    name: str = "ur5e"
    base_pose: Transform = dc.field(default_factory=Transform)
    # A posture near which the initial configuration is solved by inverse kinematics [rad]:
    # elbow up, tool pointing down, reaching along the base's +x axis.
    home_q: list[float] = dc.field(
        default_factory=lambda: [math.pi, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2,
                                 0.0])
    tool: str = "sponge"
    sensor: ForceTorqueSensorConfig = dc.field(default_factory=ForceTorqueSensorConfig)
    admittance: AdmittanceConfig = dc.field(default_factory=AdmittanceConfig)
    diff_ik: DiffIkConfig = dc.field(default_factory=DiffIkConfig)


@dc.dataclass
class ScriptedPathConfig:
    """A scripted compliant press-and-slide on the table, for the station's own demo.

    The tool starts above `start`, descends to the surface, presses with `press_force` along
    -z (encoded as a virtual target below the surface with low stiffness `k_press` along z),
    slides by `slide` while pressing, and lifts off.
    """

    start: list[float] = dc.field(default_factory=lambda: [0.5, 0.12, 0.0])
    slide: list[float] = dc.field(default_factory=lambda: [0.0, -0.24, 0.0])
    approach_height: float = 0.08
    # Height of the TCP above the surface when the tool just touches it [m] (the finger's TCP
    # is its tip sphere's centre).
    tcp_height: float = 0.0
    press_force: float = 8.0
    k_press: float = 500.0
    k_high: float = 5000.0
    approach_duration: float = 2.0
    press_duration: float = 1.0
    slide_duration: float = 4.0
    lift_duration: float = 1.5
    # Random jitter of `start` (uniform, per axis, metres) drawn from the scenario's seed.
    start_jitter: float = 0.02
    # Optional full 3x3 stiffness during the slide (row-major, 9 numbers); empty = decoded from
    # the virtual target as the policy's output would be.
    stiffness_override: list[float] = dc.field(default_factory=list)


@dc.dataclass
class WristCameraConfig:
    """A task's wrist cameras: one RgbdSensor on each arm's tool."""

    enabled: bool = True
    size: list[int] = dc.field(default_factory=lambda: [96, 96])  # width, height [px]
    fov_deg: float = DEFAULT_CAMERA_FOV_DEG  # vertical field of view
    fps: float = 10.0  # the policy's observation rate
    # Where the camera sits on its tool: x, y, z [m] and roll, pitch, yaw [rad] of the camera
    # frame (it looks along its +z, image rows along its +y) in the tool body's frame. The
    # default is 6 cm off the tool axis on the tool's +x side (the sponge's long side, which
    # the wiping teacher keeps up), 4 cm out, tilted to look at the TCP, with the image's down
    # along the tool's -x. A policy runs with the mount it was trained on.
    mount: list[float] = dc.field(default_factory=lambda: list(DEFAULT_CAMERA_MOUNT))


WIPE_SCENARIOS = ("train", "small_mark", "large_mark", "perturb_before_contact",
                  "perturb_after_contact")


@dc.dataclass
class WipeTakeoverConfig:
    """Where a teacher episode starts when it takes over from a wiping policy (`collect
    --takeover-from`, acp_drake.dataset.wipe_takeover): the wiping and holding tools' (TCP)
    poses and the vase's at that moment, each [x, y, z, qw, qx, qy, qz] in world, the arms'
    joint positions, and the mark cells still dirty (flat indices into the seed's mark grid,
    row-major). The scene (vase shape, mark as drawn, teacher's style) is still the seed's.
    Empty: the task's own start."""

    time: float = 0.0  # when the teacher took over, in the policy's episode [s] (a record)
    reason: str = ""  # why (a record): mark_left or no_touch (acp_drake.dataset.wipe_takeover)
    wiper_pose: list[float] = dc.field(default_factory=list)
    holder_pose: list[float] = dc.field(default_factory=list)
    vase_pose: list[float] = dc.field(default_factory=list)
    # The arms' six joint positions then [rad], where the episode starts them: inverse
    # kinematics from a tool pose alone may pick another branch (the wiping arm's wrist
    # flipped). Empty: solved from the tool pose near the arm's home_q.
    wiper_q: list[float] = dc.field(default_factory=list)
    holder_q: list[float] = dc.field(default_factory=list)
    dirty_cells: list[int] = dc.field(default_factory=list)

    def active(self) -> bool:
        """Whether the episode starts from a takeover."""
        return bool(self.wiper_pose or self.holder_pose or self.vase_pose)


@dc.dataclass
class WipeTaskConfig:
    """The bimanual vase-wiping task (paper section IV-B, REFERENCE.md section 5)."""

    # train: random marks of one to five wipes (demonstrations); the others are the paper's
    # test scenarios.
    scenario: str = "small_mark"
    vase_position: list[float] = dc.field(default_factory=lambda: [0.52, 0.0])
    position_jitter: float = 0.03  # uniform, per axis [m]
    yaw_jitter: float = 3.1416  # uniform [rad]
    vase_mass: float = 2.0  # [kg]: a ceramic vase; lighter ones tip over under the wiping drag
    vase_mu: float = 0.6
    # Cleaning: a mark cell is wiped where the sponge's hydroelastic pressure exceeds this [Pa]
    # while the sponge slides over the vase faster than `speed_threshold` [m/s].
    pressure_threshold: float = 300.0
    speed_threshold: float = 0.005
    cleaning_period: float = 0.01
    # Contact on/off thresholds of a wipe stroke (compensated sensor force) [N].
    contact_on_force: float = 0.8
    contact_off_force: float = 0.3
    # The sponge breaks above this force [N]: the trial fails (the arm's protective stop).
    tool_force_limit: float = 30.0
    max_wipes: int = 3  # success: clean within this many wipes
    # Perturbation scenarios: a horizontal push on the vase [N] for `push_duration` [s].
    push_force: float = 12.0
    push_duration: float = 0.25
    # The teacher: pressing force range [N] and stroke speed range [m/s] (drawn per episode).
    press_force: list[float] = dc.field(default_factory=lambda: [3.0, 8.0])
    hold_force: float = 6.0
    # The holding hand's way in from its standoff, 6 cm off the vase. False: its hold spring
    # is set at once and pulls it across the gap (about 1 m/s, 17 N on arrival). True: it
    # moves in at the pace below until its sponge touches, and only then holds (with the
    # defaults, its contact comes about 1.1 s later). The shipped wiping policies'
    # demonstrations set true with a 3 cm lead and no slow zone (README "Shipped policies").
    calm_hold_touch: bool = False
    # A calm touch leads the hand by this much [m] (the approach's lead: about 0.1 m/s), and
    # by the wiping touch's 2 mm within `hold_touch_slow_zone` of the vase [m] (0: never).
    hold_touch_lead: float = 0.005
    hold_touch_slow_zone: float = 0.02
    # The wiping hand leaves its start pose this long after the episode starts [s]. A wait
    # at the start taught the policy to stay there: its observations do not change while it
    # waits, so nothing tells the policy when to go.
    wiper_start_time: float = 0.0
    stroke_speed: list[float] = dc.field(default_factory=lambda: [0.03, 0.06])
    max_strokes: int = 5
    # Recovery demonstrations: in this share of the episodes (drawn per episode) the teacher's
    # first stroke stops part-way across the mark, its sponge covering `short_first_stroke_reach`
    # (a range, drawn) of the dirty cells' arc, so that a second stroke wipes what the first
    # left. Without them almost every demonstration cleans its mark in one stroke and goes home,
    # and a policy whose one stroke leaves part of the mark has never seen a stroke again.
    # 0: every first stroke spans the mark. The share is drawn after the scene's other draws:
    # a share above 0 leaves the vase, its pose, the mark, force and speed as they are for the
    # seed (not the perturbation scenarios' push, drawn after it).
    short_first_stroke_share: float = 0.0
    short_first_stroke_reach: list[float] = dc.field(default_factory=lambda: [0.0, 0.4])
    # Back and forth: above 0, every teacher stroke runs half this much [m] below the height
    # the mark asks for and comes back without lifting as far above it, so that one wipe
    # cleans a band this much taller than a stroke's 4.4 cm (meant to forgive a policy's
    # error in height; an ACP trained on 0.03 did far worse, README "Vase wiping"). 0: one
    # way, then lift.
    return_stroke_offset: float = 0.0
    # Your own vase: a surface of revolution of this height [m] through these radii [m] at
    # evenly spaced heights, bottom to top (at least 3), instead of a random one. Empty: random.
    vase_height: float = 0.22
    vase_radii: list[float] = dc.field(default_factory=list)
    camera: WristCameraConfig = dc.field(default_factory=WristCameraConfig)
    takeover: WipeTakeoverConfig = dc.field(default_factory=WipeTakeoverConfig)


@dc.dataclass
class FlipItemConfig:
    """A user's flip item (acp_drake.tasks.flip_objects.ItemSpec): kind box (dimensions
    length, width, thickness), prism (length, width, height) or cylinder (radius, length) [m],
    mass [kg] and friction coefficient."""

    name: str = "my_item"
    kind: str = "box"
    dimensions: list[float] = dc.field(default_factory=lambda: [0.08, 0.05, 0.025])
    mass: float = 0.1
    mu: float = 0.5
    rgba: list[float] = dc.field(default_factory=lambda: [0.8, 0.6, 0.2, 1.0])


@dc.dataclass
class FlipTakeoverConfig:
    """Where a teacher episode starts when it takes over from a policy that lost the item
    (`collect --takeover-from`, acp_drake.dataset.takeover): the tool's (TCP), the item's and
    the fixture's poses at that moment, each [x, y, z, qw, qx, qy, qz] in world, and the arm's
    joint positions. The scene (item, fixture, teacher's style) is still the seed's, and the
    item's rotation is still measured from where it lay. Empty: the task's own start."""

    time: float = 0.0  # when the policy lost the item, in its own episode [s] (a record)
    tool_pose: list[float] = dc.field(default_factory=list)
    item_pose: list[float] = dc.field(default_factory=list)
    fixture_pose: list[float] = dc.field(default_factory=list)
    # The arm's six joint positions then [rad], where the episode starts it (as the wiping
    # takeover's wiper_q). Empty: solved from tool_pose near the arm's home_q.
    arm_q: list[float] = dc.field(default_factory=list)

    def active(self) -> bool:
        """Whether the episode starts from a takeover."""
        return bool(self.tool_pose or self.item_pose or self.fixture_pose)


FLIP_SCENARIOS = ("train_items", "unseen_items", "push_and_flip", "fixture_pose",
                  "unstable_fixture")


@dc.dataclass
class FlipTaskConfig:
    """The item-flipping task (paper section IV-A, REFERENCE.md section 5)."""

    # train_items: the 15+ training items; the others are the paper's test scenarios.
    scenario: str = "train_items"
    # Where the fixture's wall face stands on the table (x, y [m], yaw [rad]), and jitter.
    fixture_pose: list[float] = dc.field(default_factory=lambda: [0.6, 0.0, 0.0])
    position_jitter: float = 0.02
    yaw_jitter: float = 0.15
    # fixture_pose scenario: two other fixture poses (x, y, yaw), one drawn per episode.
    other_fixture_poses: list[list[float]] = dc.field(default_factory=lambda: [
        [0.55, 0.12, 0.35], [0.66, -0.1, -0.3]])
    push_gap: float = 0.05  # push_and_flip: the item starts this far from the wall [m]
    success_deg: float = 70.0
    # An item turned past this at the end has gone over onto its other face instead of standing
    # against the fixture: the trial fails as "overturned" (standing items end at 78-115).
    overturn_deg: float = 150.0
    stuck_time: float = 3.0  # no rotation progress for this long while pivoting: stuck [s]
    tool_force_limit: float = 30.0
    # The teacher (drawn per episode): the push into the far face towards the pivot [N], the
    # finger's speed along the arc [m/s], the push that slides the item to the wall
    # (push_and_flip) [N]; it lets go when the item has turned by `release_deg`, at once or,
    # with a `release_rest_time` [s], after it has held the item (pushing, no longer dragging)
    # until it has turned less than a degree for that long. A wedge stands only once its
    # centre of mass has passed over its thin edge (tan = 2 length / height: 81.5-84 degrees
    # for the built-in ones) and comes to rest against the wall's top at about 85-88.
    pivot_force: list[float] = dc.field(default_factory=lambda: [2.0, 15.0])
    pivot_speed: list[float] = dc.field(default_factory=lambda: [0.03, 0.07])
    slide_force: list[float] = dc.field(default_factory=lambda: [3.0, 5.0])
    release_deg: float = 85.0
    release_rest_time: float = 0.0
    # A teacher episode that ends before the teacher has let go (the time limit reached
    # mid-task) still counts as a success if the item stands turned at the end: the shim,
    # which this finger cannot push past its tipping angle, is pushed to about 78 degrees,
    # backed off from (it falls back) and pushed up again until the limit. True: such an
    # episode fails ("unfinished"), so `collect` keeps only demonstrations the teacher
    # finished. The shipped flipping policies were trained without it (README "Item flipping").
    teacher_must_finish: bool = False
    contact_on_force: float = 1.0  # the touch phase ends above this sensor force [N]
    # Retry demonstrations: in this share of the episodes (drawn per episode, after the scene's
    # other draws, so a share above 0 leaves the item, poses and style as they are for the same
    # seed) the teacher's first push is `weak_first_push_scale` times the least push whose
    # friction lifts the item (flip_teacher.least_lifting_push; below 1, too weak to tip it),
    # so that it makes no progress, backs off and tries again with its usual retry push, as a
    # person would: the demonstrations then show what follows a first press that does not tip
    # the item. 0: every first push is the drawn one.
    weak_first_push_share: float = 0.0
    weak_first_push_scale: float = 0.5
    # Your own items: when given, one of them is drawn per episode instead of the scenario's
    # item set (the fixture and its pose still follow the scenario).
    items: list[FlipItemConfig] = dc.field(default_factory=list)
    camera: WristCameraConfig = dc.field(default_factory=WristCameraConfig)
    # A teacher episode that starts where a policy lost the item (recovery demonstrations).
    takeover: FlipTakeoverConfig = dc.field(default_factory=FlipTakeoverConfig)


@dc.dataclass
class MeshcatMarkersConfig:
    """Meshcat markers of the compliance state of each arm."""

    period: float = 1.0 / 30.0
    ellipsoid_scale: float = 0.05  # ellipsoid radius [m] drawn for a stiffness of `k_ref`
    k_ref: float = 5000.0


@dc.dataclass
class Scenario:
    """Everything needed to build and run one station diagram."""

    task: str = "wipe"
    # Seeds the diagram's random context (sensor noise) and the scenario's own randomisation.
    random_seed: int = 0
    simulation_duration: float = 10.0
    # A teacher episode ends this long [s] after the teacher's script has finished (the item
    # released and the finger withdrawn, or the last wipe lifted off), once the scene has had
    # time to settle; the metrics are read then. Negative: always simulate the whole duration.
    teacher_settle_time: float = 1.0
    # A policy episode ends once its outcome is settled: a protective stop has tripped, or the
    # task's success condition (the item stands; the vase is clean and the sponge off it) has
    # held this long [s]. Negative: always simulate the whole duration.
    policy_settle_time: float = 2.0
    plant_config: MultibodyPlantConfig = dc.field(default_factory=lambda: MultibodyPlantConfig(
        time_step=0.001,
        contact_model="hydroelastic_with_fallback",
        discrete_contact_approximation="lagged",
    ))
    simulator_config: SimulatorConfig = dc.field(default_factory=lambda: SimulatorConfig(
        target_realtime_rate=0.0, publish_every_time_step=False))
    # The environment (tables, objects) as Drake model directives; arms are added from `arms`.
    directives: list[ModelDirective] = dc.field(default_factory=list)
    arms: list[ArmConfig] = dc.field(default_factory=lambda: [ArmConfig()])
    script: ScriptedPathConfig = dc.field(default_factory=ScriptedPathConfig)
    visualization: VisualizationConfig = dc.field(default_factory=lambda: VisualizationConfig(
        publish_contacts=True, publish_inertia=False, publish_proximity=False))
    markers: MeshcatMarkersConfig = dc.field(default_factory=MeshcatMarkersConfig)
    # What drives the arms: "scripted" (the station's press-and-slide demo), "teacher" (the
    # task's simulated kinesthetic teacher; needs a task section such as `wipe`), or the path of
    # a trained policy: a shipped variant (acp, acp_conv, stiff, compliant: policies/<task>/
    # <variant>.pt) or the path of a checkpoint (`python -m acp_drake.train`), run in the task's
    # scene.
    policy: str = "scripted"
    wipe: WipeTaskConfig = dc.field(default_factory=WipeTaskConfig)
    flip: FlipTaskConfig = dc.field(default_factory=FlipTaskConfig)

    def validate(self) -> "Scenario":
        """Check values a YAML file can get wrong; raise UserError naming the first problem."""
        if self.task not in TASKS:
            raise UserError(f"unknown task {self.task!r} (choose from {', '.join(TASKS)})")
        if not self.arms:
            raise UserError("scenario has no arms")
        names = [arm.name for arm in self.arms]
        if len(set(names)) != len(names):
            raise UserError(f"arm names must be unique, got {names}")
        dt = self.plant_config.time_step
        if not dt > 0:
            raise UserError(f"plant_config.time_step must be positive (a discrete plant), got {dt}")
        if self.simulation_duration <= 0:
            raise UserError(f"simulation_duration must be positive, got {self.simulation_duration}")
        if not 0 <= self.random_seed < 2 ** 32:  # Drake's RandomGenerator takes 32 bits
            raise UserError(f"the random seed must be an integer in [0, 2^32), got "
                            f"{self.random_seed}")
        _validate_physical(self.wipe, "wipe", positive=(
            "vase_mass", "tool_force_limit", "cleaning_period", "hold_force", "vase_height"),
            non_negative=("vase_mu", "pressure_threshold", "speed_threshold", "push_force",
                          "push_duration", "position_jitter", "yaw_jitter",
                          "contact_off_force"), counts=("max_wipes", "max_strokes"))
        _validate_physical(self.flip, "flip", positive=("tool_force_limit", "stuck_time",
                                                        "release_deg", "contact_on_force"),
                           non_negative=("push_gap", "position_jitter", "yaw_jitter"), counts=())
        if not self.wipe.contact_off_force < self.wipe.contact_on_force:
            raise UserError(f"wipe.contact_off_force must be below wipe.contact_on_force, got "
                            f"{self.wipe.contact_off_force} and {self.wipe.contact_on_force}")
        for arm in self.arms:
            _validate_arm(arm, dt)
        if self.script.stiffness_override:
            _validated_stiffness(self.script.stiffness_override, "script.stiffness_override")
        from acp_drake.policy.shipped import VARIANTS, policy_file  # (an import cycle)

        if self.policy not in ("scripted", "teacher") and not policy_file(
                self.policy, self.task).is_file():  # a missing shipped one says how to train it
            raise UserError(f"unknown policy {self.policy!r} (choose scripted, teacher, a "
                            f"shipped variant ({', '.join(VARIANTS)}) or the path of a policy "
                            "checkpoint)")
        if self.wipe.scenario not in WIPE_SCENARIOS:
            raise UserError(f"unknown wipe scenario {self.wipe.scenario!r} (choose from "
                            f"{', '.join(WIPE_SCENARIOS)})")
        if self.wipe.hold_touch_lead <= 0:
            raise UserError(f"wipe.hold_touch_lead must be positive, got "
                            f"{self.wipe.hold_touch_lead}")
        if self.wipe.hold_touch_slow_zone < 0:
            raise UserError(f"wipe.hold_touch_slow_zone must not be negative, got "
                            f"{self.wipe.hold_touch_slow_zone}")
        if self.wipe.wiper_start_time < 0:
            raise UserError(f"wipe.wiper_start_time must not be negative, got "
                            f"{self.wipe.wiper_start_time}")
        if not 0.0 <= self.wipe.return_stroke_offset <= 0.044:
            raise UserError(f"wipe.return_stroke_offset must be in [0, 0.044] m (at most the "
                            f"band a stroke cleans), got {self.wipe.return_stroke_offset}")
        if not 0.0 <= self.wipe.short_first_stroke_share <= 1.0:
            raise UserError(f"wipe.short_first_stroke_share must be in [0, 1], got "
                            f"{self.wipe.short_first_stroke_share}")
        reach = self.wipe.short_first_stroke_reach
        if len(reach) != 2 or not 0.0 <= reach[0] <= reach[1] < 1.0:
            raise UserError(f"wipe.short_first_stroke_reach needs two shares 0 <= low <= high < 1, "
                            f"got {reach}")
        for name in ("press_force", "stroke_speed"):  # the teacher's draws, [N] and [m/s]
            low_high = getattr(self.wipe, name)
            if len(low_high) != 2 or not 0.0 < low_high[0] <= low_high[1] < math.inf:
                raise UserError(f"wipe.{name} needs two numbers 0 < low <= high, got "
                                f"{low_high}")
        if self.flip.scenario not in FLIP_SCENARIOS:
            raise UserError(f"unknown flip scenario {self.flip.scenario!r} (choose from "
                            f"{', '.join(FLIP_SCENARIOS)})")
        if not 0.0 <= self.flip.weak_first_push_share <= 1.0:
            raise UserError(f"flip.weak_first_push_share must be in [0, 1], got "
                            f"{self.flip.weak_first_push_share}")
        if not 0.0 < self.flip.weak_first_push_scale <= 1.0:
            raise UserError(f"flip.weak_first_push_scale must be in (0, 1], got "
                            f"{self.flip.weak_first_push_scale}")
        if not 0.0 <= self.flip.release_rest_time < math.inf:
            raise UserError(f"flip.release_rest_time must be finite and not negative, got "
                            f"{self.flip.release_rest_time}")
        if not 0.0 < self.flip.success_deg < self.flip.overturn_deg <= 180.0:
            raise UserError(f"flip needs 0 < success_deg < overturn_deg <= 180 degrees, got "
                            f"{self.flip.success_deg} and {self.flip.overturn_deg}")
        _validate_takeover(self.flip.takeover, "flip.takeover",
                           ("tool_pose", "item_pose", "fixture_pose"))
        _validate_takeover(self.wipe.takeover, "wipe.takeover",
                           ("wiper_pose", "holder_pose", "vase_pose"))
        for where, q in (("flip.takeover.arm_q", self.flip.takeover.arm_q),
                         ("wipe.takeover.wiper_q", self.wipe.takeover.wiper_q),
                         ("wipe.takeover.holder_q", self.wipe.takeover.holder_q)):
            if q and (len(q) != 6 or not all(math.isfinite(float(v)) for v in q)):
                raise UserError(f"{where} needs the arm's 6 joint positions [rad] (finite "
                                f"numbers) or none, got {q}")
        if any(int(c) != c or c < 0 for c in self.wipe.takeover.dirty_cells):
            raise UserError("wipe.takeover.dirty_cells must be cell indices (integers, not "
                            "negative)")
        for name in ("press_force", "k_press", "k_high"):
            if getattr(self.script, name) <= 0:
                raise UserError(f"script.{name} must be positive")
        for task in TASKS:
            _validate_camera(getattr(self, task).camera, f"{task}.camera")
        return self


def _validate_physical(task: WipeTaskConfig | FlipTaskConfig, where: str, *,
                       positive: tuple[str, ...], non_negative: tuple[str, ...],
                       counts: tuple[str, ...]) -> None:
    """A task's masses, forces, times and counts: finite and of the right sign (a zero mass
    would stop the plant at its first step with an inertia error, far from the YAML key)."""
    for name in positive:
        value = getattr(task, name)
        if not (math.isfinite(value) and value > 0):
            raise UserError(f"{where}.{name} must be finite and > 0, got {value}")
    for name in non_negative:
        value = getattr(task, name)
        if not (math.isfinite(value) and value >= 0):
            raise UserError(f"{where}.{name} must be finite and >= 0, got {value}")
    for name in counts:
        value = getattr(task, name)
        if value < 1:
            raise UserError(f"{where}.{name} must be at least 1, got {value}")


def _validate_takeover(takeover: FlipTakeoverConfig | WipeTakeoverConfig, where: str,
                       poses: tuple[str, ...]) -> None:
    """An active takeover needs every one of its `poses` as a pose list."""
    if not takeover.active():
        return
    for name in poses:
        pose = getattr(takeover, name)
        if len(pose) != 7 or not all(math.isfinite(float(v)) for v in pose) \
                or not math.hypot(*pose[3:]) > 1e-6:
            raise UserError(f"{where}.{name} needs x, y, z [m] and a quaternion qw, qx, qy, "
                            f"qz (7 finite numbers, the quaternion not zero), got {pose}")


def _validate_camera(camera: WristCameraConfig, where: str) -> None:
    if len(camera.size) != 2 or min(camera.size) < 1:
        raise UserError(f"{where}.size needs a positive width and height, got {camera.size}")
    if not 0.0 < camera.fov_deg < 180.0:
        raise UserError(f"{where}.fov_deg must be in (0, 180), got {camera.fov_deg}")
    if not camera.fps > 0:
        raise UserError(f"{where}.fps must be positive, got {camera.fps}")
    if len(camera.mount) != 6 or not all(math.isfinite(float(v)) for v in camera.mount):
        raise UserError(f"{where}.mount needs 6 finite numbers (x, y, z [m], roll, pitch, yaw "
                        f"[rad]), got {camera.mount}")


def _validate_arm(arm: ArmConfig, plant_dt: float) -> None:
    where = f"arm {arm.name!r}"
    if arm.tool not in TOOLS:
        raise UserError(f"{where}: unknown tool {arm.tool!r} (choose from {', '.join(TOOLS)})")
    if len(arm.home_q) != 6:
        raise UserError(f"{where}: home_q needs 6 joint angles, got {len(arm.home_q)}")
    adm = arm.admittance
    if adm.mode not in ("translation", "6d"):
        raise UserError(f"{where}: admittance.mode must be 'translation' or '6d', got {adm.mode!r}")
    for name in ("mass", "rotational_inertia"):
        if not getattr(adm, name) > 0:
            raise UserError(f"{where}: admittance.{name} must be positive, got "
                            f"{getattr(adm, name)}")
    for name in ("damping", "rotational_damping", "rotational_stiffness", "spring_force_clamp",
                 "force_limit", "force_filter_tau", "max_tracking_error", "max_tracking_angle"):
        if getattr(adm, name) < 0:
            raise UserError(f"{where}: admittance.{name} must not be negative, got "
                            f"{getattr(adm, name)}")
    if adm.period <= 0 or not _is_multiple(adm.period, plant_dt):
        raise UserError(f"{where}: admittance.period must be a positive multiple of the plant "
                        f"time step {plant_dt}, got {adm.period}")
    sensor = arm.sensor
    if sensor.period <= 0 or not _is_multiple(sensor.period, plant_dt):
        raise UserError(f"{where}: sensor.period must be a positive multiple of the plant time "
                        f"step {plant_dt}, got {sensor.period}")
    if len(sensor.bias) != 6 or len(sensor.noise_std) != 6:
        raise UserError(f"{where}: sensor.bias and sensor.noise_std need 6 numbers each")
    if min(sensor.noise_std) < 0:
        raise UserError(f"{where}: sensor.noise_std must not be negative")
    if sensor.buffer_duration < sensor.period:
        raise UserError(f"{where}: sensor.buffer_duration must hold at least one sample")
    if not 0 < arm.diff_ik.velocity_limit_fraction <= 1:
        raise UserError(f"{where}: diff_ik.velocity_limit_fraction must be in (0, 1]")


def _is_multiple(period: float, dt: float) -> bool:
    ratio = period / dt
    return abs(ratio - round(ratio)) < 1e-6 and round(ratio) >= 1


def _validated_stiffness(values: list[float], name: str) -> np.ndarray:
    K = np.asarray(values, dtype=float)
    if K.size != 9:
        raise UserError(f"{name} needs 9 numbers (a row-major 3x3 matrix), got {K.size}")
    try:
        return validate_stiffness(K.reshape(3, 3))
    except ValueError as e:
        raise UserError(f"{name}: {e}") from None


def default_scenario_file(task: str, bimanual: bool = False) -> Path:
    """The scenario YAML that `--task` selects when no `--scenario_file` is given; `bimanual`:
    the two-arm wiping station that the wipe teacher and wipe policies need."""
    if task not in TASKS:
        raise UserError(f"unknown task {task!r} (choose from {', '.join(TASKS)})")
    if task == "wipe" and bimanual:
        return DIAGRAMS_DIR / "wipe_bimanual.yaml"
    return DIAGRAMS_DIR / f"{task}.yaml"


def load_scenario(*, filename: Path | None = None, scenario_name: str | None = None,
                  scenario_text: str = "{}") -> Scenario:
    """Read a scenario from `filename` (optionally its top-level key `scenario_name`), then
    apply the YAML snippet `scenario_text` on top; validate it. Raises UserError."""
    scenario = Scenario()
    if filename is not None and not Path(filename).is_file():
        raise UserError(f"scenario file not found: {filename}")
    if filename is not None:
        scenario = _load_onto(scenario, str(filename),
                              dict(filename=str(filename), child_name=scenario_name))
    return apply_scenario_text(scenario, scenario_text)


def apply_scenario_text(scenario: Scenario, scenario_text: str) -> Scenario:
    """`scenario` with the YAML snippet `scenario_text` applied on top, validated. Raises
    UserError."""
    return _load_onto(scenario, "--scenario_text", dict(data=scenario_text)).validate()


def _load_onto(scenario: Scenario, where: str, source: dict) -> Scenario:
    """yaml_load_typed of `source` with `scenario` as the defaults; a one-line UserError."""
    try:
        return yaml_load_typed(schema=Scenario, defaults=scenario, **source)
    except Exception as e:  # yaml_load_typed raises RuntimeError / yaml errors on bad input
        text = str(e).strip()
        first_line = text.splitlines()[0] if text else type(e).__name__
        raise UserError(f"malformed scenario ({where}): {first_line}") from None
