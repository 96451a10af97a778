"""Configuration of the policy and its training, read from YAML with Drake's yaml_load_typed.

`PolicyConfig()` is sized for a 2-core CPU; `PolicyConfig.paper(task)` has the authors'
numbers (REFERENCE.md section 4). `for_variant` fills in what a variant implies.
"""

# No `from __future__ import annotations` here: yaml_load_typed reads the field types at run
# time.
import dataclasses as dc
import math
from pathlib import Path

import yaml
from pydrake.common.yaml import yaml_load_typed

from acp_drake.dataset.layout import DEFAULT_CAMERA_FOV_DEG, DEFAULT_CAMERA_MOUNT
from acp_drake.errors import UserError
from acp_drake.learning.spectrogram import SpectrogramConfig
from acp_drake.policy.actions import VIRTUAL_TARGET_ENCODINGS
from acp_drake.policy.interpolation import WAYPOINT_INTERPOLATIONS
from acp_drake.policy.plan_selection import PLAN_SELECTIONS

VARIANTS = ("acp", "acp_conv", "stiff", "compliant")
IMAGE_ENCODERS = ("resnet18_gn", "small_cnn", "clip_vit")
IMAGE_POOLS = ("mean", "spatial_softmax")
FORCE_ENCODERS = ("fft", "conv", "fft_conv", "none")
SPECTROGRAM_ENCODERS = ("fft", "fft_conv")  # the force encoders that read a spectrogram
TASK_ARMS = {"wipe": 2, "flip": 1}
# Uniform stiffness of the baselines [N/m]: they predict reference poses only.
BASELINE_STIFFNESS = {"stiff": 5000.0, "compliant": 500.0}
# How a trained network's plans are executed: these can change after training.
EXECUTION_FIELDS = ("execute_steps", "num_inference_steps", "waypoint_interpolation",
                    "crossfade_steps", "plan_samples", "plan_selection", "sampling_seed_offset",
                    "arm_k_high")


@dc.dataclass
class ClipConfig:
    """The CLIP ViT image tower; with `weights` set, its shape is read from the weights."""

    weights: str = ""  # path of an OpenAI-CLIP state dict (visual.* keys); "" = from scratch
    patch: int = 16
    width: int = 768
    layers: int = 12
    heads: int = 12
    output_dim: int = 512


@dc.dataclass
class UnetConfig:
    """The 1-D conditional U-Net (FiLM) of the diffusion head."""

    # Two levels by default: on a 2-core CPU a third level of 256 channels triples the cost of
    # a denoising step (8 ms instead of 2.6 ms) for the 16-waypoint horizon.
    down_dims: list[int] = dc.field(default_factory=lambda: [64, 128])
    kernel_size: int = 5
    n_groups: int = 8
    step_embed_dim: int = 128


@dc.dataclass
class TrainConfig:
    """Optimiser, schedule, EMA and bookkeeping of `python -m acp_drake.train`."""

    epochs: int = 100
    batch_size: int = 64
    lr: float = 3e-4
    weight_decay: float = 1e-6
    betas: list[float] = dc.field(default_factory=lambda: [0.95, 0.999])
    lr_schedule: str = "cosine"  # a diffusers.optimization scheduler name
    warmup_steps: int = 500
    ema_power: float = 0.75
    ema_max_decay: float = 0.9999
    val_fraction: float = 0.1  # share of the episodes held out for the validation loss
    checkpoint_every: int = 10  # epochs between checkpoints
    num_workers: int = 0
    seed: int = 0
    # Share of the training samples whose force input is swapped for that of a random sample
    # out of contact (acp_drake.policy.force_swap), so that the policy learns to keep pushing
    # from what it sees and where it is when its force reading is lost. 0, the paper's and the
    # default, swaps none. Checkpoints saved before this field existed are 0.
    force_swap_prob: float = 0.0
    # With force_swap_prob: swap only samples observed at least this long [s] after their
    # episode's first contact (acp_drake.policy.contact_height.first_contact, any arm), so
    # that the force still says when a push begins; negative, the default: any sample.
    force_swap_after_contact_s: float = -1.0
    # Leave out the samples of recovery and retry demonstrations (a first try spoiled on
    # purpose: wipe.short_first_stroke_share, flip.weak_first_push_share) observed before that
    # try was over (the episode's metrics.first_wipe_end_s or first_retry_s;
    # acp_drake.policy.deliberate_tries), so that the policy learns the recovery and not the
    # spoiled try. False, the default, trains on every sample.
    skip_deliberate_tries: bool = False


@dc.dataclass
class PolicyConfig:
    """The whole policy: observations, encoders, fusion, diffusion head, training."""

    variant: str = "acp"  # acp | acp_conv | stiff | compliant
    task: str = "wipe"
    n_arms: int = 2  # from the dataset: 2 for wipe, 1 for flip
    n_cameras: int = 2  # one wrist camera per arm
    horizon: int = 16  # predicted waypoints, `obs_dt` apart (halved by each U-Net level)
    execute_steps: int = 8  # waypoints executed before re-planning (receding horizon)
    # Between waypoints (acp_drake.policy.interpolation): "pose" interpolates the reference
    # pose and the virtual target and holds k, as the authors' code does; "force" interpolates
    # k and the spring force k (virtual - reference), which then never exceeds the waypoints'.
    waypoint_interpolation: str = "pose"
    # Waypoints over which a new plan is cross-faded from the one it replaces (0: at once).
    crossfade_steps: int = 0
    # Plans sampled at each re-plan, of which one is executed (acp_drake.policy.
    # plan_selection): "coherent", the one nearest the plan it replaces (backward coherence),
    # "consensus", the one nearest the others, or "coherent_consensus", the least sum of the
    # two. 1, the paper's and the default, samples one.
    # Checkpoints saved before these fields existed are 1.
    plan_samples: int = 1
    plan_selection: str = "coherent"
    # Added to the episode seed that seeds the sampling noise (ACPPolicy.reseed): another
    # offset draws other plans in the same scene, which measures what the sampler's chance
    # alone changes. Checkpoints saved before this field existed are 0.
    sampling_seed_offset: int = 0
    obs_dt: float = 0.1  # observation and waypoint spacing [s] (10 Hz)
    n_obs_images: int = 2  # frames at t, t - image_stride obs_dt, ...
    # Ticks between the frames of the image history: 1 (the authors') gives frames 0.1 s
    # apart; 5 with 3 frames shows the last second. Checkpoints saved before this field
    # existed are 1.
    image_stride: int = 1
    n_obs_poses: int = 3  # poses at t, t - obs_dt, t - 2 obs_dt
    absolute_pose_obs: bool = True  # add the current pose in world to the relative history
    image_size: list[int] = dc.field(default_factory=lambda: [96, 96])  # camera [h, w]
    # The wrist camera's field of view [deg] and mount on its tool (x, y, z [m], roll, pitch,
    # yaw [rad]; WristCameraConfig) in the training data, from the store: a policy runs with
    # them. Checkpoints saved before these fields existed used the defaults.
    camera_fov_deg: float = DEFAULT_CAMERA_FOV_DEG
    camera_mount: list[float] = dc.field(default_factory=lambda: list(DEFAULT_CAMERA_MOUNT))
    crop_size: list[int] = dc.field(default_factory=lambda: [88, 88])  # random (train) / centre
    encoder_input_size: list[int] = dc.field(default_factory=lambda: [88, 88])  # resized to
    image_encoder: str = "resnet18_gn"  # resnet18_gn | small_cnn | clip_vit
    # How a CNN backbone's last feature map becomes a token: "mean" (global average pooling)
    # or "spatial_softmax" (where each of `spatial_keypoints` learned keypoints sits, as
    # Diffusion Policy's ResNets; small_cnn then keeps its last layer at stride 1, an 8 x 8 map
    # at 64 px), whose coordinates say where things are outright. CLIP ignores it.
    # Checkpoints saved before this field existed are "mean".
    image_pool: str = "mean"
    spatial_keypoints: int = 32
    # Stage widths of the ResNet-18s (image and FFT force encoders); smaller for quick tests.
    resnet_widths: list[int] = dc.field(default_factory=lambda: [64, 128, 256, 512])
    clip: ClipConfig = dc.field(default_factory=ClipConfig)
    # fft | conv | none, set from the variant (acp: fft, acp_conv: conv), or fft_conv for an
    # acp that also sees the newest conv_samples beside the spectrogram: two force tokens per
    # arm, the last second's spectrogram and the last 32 ms's convolution (an experiment, README
    # "Item flipping"). Checkpoints saved before fft_conv existed are unchanged.
    force_encoder: str = "fft"
    spectrogram: SpectrogramConfig = dc.field(default_factory=SpectrogramConfig)
    # Stem of the FFT encoder's ResNet-18: "imagenet" (its standard 7x7 stride-2 convolution
    # and max-pool, the first convolution made a CoordConv) or "small" (3x3 stride 1 and
    # max-pool: finer stages on the 30 x 17 input, about 3x the cost).
    fft_stem: str = "imagenet"
    conv_samples: int = 32  # newest wrench samples seen by the causal convolution
    conv_channels: int = 64
    conv_output_dim: int = 768
    d_model: int = 256  # token width of the fusion transformer
    n_heads: int = 4
    fusion_layers: int = 1
    dropout: float = 0.0
    unet: UnetConfig = dc.field(default_factory=UnetConfig)
    num_train_timesteps: int = 50
    num_inference_steps: int = 8
    beta_schedule: str = "squaredcos_cap_v2"
    # What the U-Net predicts: "epsilon" (the noise; the paper's choice) or "sample" (the clean
    # actions, which a small model on a small budget learns far sooner).
    prediction_type: str = "epsilon"
    k_high: float = 5000.0  # stiffness across the compliant direction [N/m]
    # ACP's k_high per arm when it runs, in the order of the arms [N/m]; empty (the default)
    # executes every arm with k_high. The labels do not use k_high, so it may change after
    # training. Checkpoints saved before this field existed have none.
    arm_k_high: list[float] = dc.field(default_factory=list)
    # How an ACP action holds the virtual target (acp_drake.policy.actions): "observed"
    # (relative to the observed pose, as the authors' code), "offset" (relative to the
    # waypoint's reference pose) or "force" (the spring force k (vt - ref) in the reference
    # frame). Checkpoints saved before this field existed are "observed".
    virtual_target_encoding: str = "observed"
    # Least half-width [m] of the range that the normaliser maps to [-1, 1] for each position
    # column of the actions (acp_drake.policy.actions.action_position_mask), centred on the
    # demonstrations' mid-range. DDIM clips its estimate of the clean actions to [-1, 1], so a
    # range no wider than the demonstrations' forbids any motion beyond theirs (a sideways
    # slip the teacher never made). 0, the paper's min-max and the default, keeps the
    # demonstrations' range. Checkpoints saved before this field existed are 0.
    action_position_halfspan: float = 0.0
    # Weight of an auxiliary loss, in training only, that regresses from camera 0's newest
    # frame token how far the first arm's first contact lies above it (acp_drake.policy.
    # contact_height; the shipped wiping policies use 0.03, README "Vase wiping"). 0, the
    # paper's and the default, leaves it out. Checkpoints saved before this field existed are 0.
    contact_height_weight: float = 0.0
    train: TrainConfig = dc.field(default_factory=TrainConfig)

    @property
    def predicts_stiffness(self) -> bool:
        """ACP variants predict a virtual target and k; the baselines reference poses only."""
        return self.variant in ("acp", "acp_conv")

    @property
    def image_history_ticks(self) -> int:
        """Ticks of frames the deployed policy keeps to draw its image history from."""
        return (self.n_obs_images - 1) * self.image_stride + 1

    @property
    def action_dim_per_arm(self) -> int:
        """19 numbers (reference 9, virtual target 9, k) or 9 for the baselines."""
        return 19 if self.predicts_stiffness else 9

    @property
    def action_dim(self) -> int:
        """Numbers per waypoint, all arms."""
        return self.n_arms * self.action_dim_per_arm

    @property
    def uniform_stiffness(self) -> float | None:
        """The baselines' stiffness in every direction [N/m]; None for ACP."""
        return BASELINE_STIFFNESS.get(self.variant)

    @property
    def decoder_k_highs(self) -> list[float]:
        """Each arm's ComplianceDecoder k_high: a baseline's uniform k, `arm_k_high`, or
        k_high for every arm."""
        if self.uniform_stiffness:
            return [self.uniform_stiffness] * self.n_arms
        return [float(k) for k in self.arm_k_high] or [self.k_high] * self.n_arms

    @classmethod
    def paper(cls, task: str = "wipe", variant: str = "acp") -> "PolicyConfig":
        """The authors' sizes: CLIP ViT-B/16 at 224 px, widths [256, 512, 1024], 16 DDIM steps,
        batch 128, 300 epochs, warm-up 2000 steps; 32 waypoints for wiping, 16 for flipping."""
        config = cls(task=task, horizon=32 if task == "wipe" else 16, execute_steps=12,
                     image_size=[224, 224], crop_size=[212, 212], encoder_input_size=[224, 224],
                     image_encoder="clip_vit", d_model=768, n_heads=8,
                     unet=UnetConfig(down_dims=[256, 512, 1024]), num_inference_steps=16,
                     train=TrainConfig(epochs=300, batch_size=128, warmup_steps=2000))
        return config.for_variant(variant)

    def for_variant(self, variant: str) -> "PolicyConfig":
        """A copy for `variant`: acp uses the FFT force encoder (with the convolution beside it
        if it is given fft_conv), acp_conv the causal convolution; the baselines keep the force
        encoder they are given (FFT by default)."""
        if variant not in VARIANTS:
            raise UserError(f"unknown variant {variant!r}; expected one of {', '.join(VARIANTS)}")
        acp = "fft_conv" if self.force_encoder == "fft_conv" else "fft"
        force = {"acp": acp, "acp_conv": "conv"}.get(variant, self.force_encoder)
        return dc.replace(self, variant=variant, force_encoder=force)

    def for_task(self, task: str) -> "PolicyConfig":
        """A copy with the arms and cameras of `task` (wipe: two, flip: one)."""
        if task not in TASK_ARMS:
            raise UserError(f"unknown task {task!r}; expected one of {', '.join(TASK_ARMS)}")
        return dc.replace(self, task=task, n_arms=TASK_ARMS[task], n_cameras=TASK_ARMS[task])

    def validate(self) -> "PolicyConfig":
        """Raise a UserError on inconsistent settings; return self."""
        checks = [
            (self.variant in VARIANTS, f"variant must be one of {VARIANTS}"),
            (self.image_encoder in IMAGE_ENCODERS, f"image_encoder must be one of "
                                                   f"{IMAGE_ENCODERS}"),
            (self.image_pool in IMAGE_POOLS, f"image_pool must be one of {IMAGE_POOLS}"),
            (len(self.camera_mount) == 6, "camera_mount needs 6 numbers (x, y, z, roll, pitch, "
                                          "yaw)"),
            (0.0 < self.camera_fov_deg < 180.0, "camera_fov_deg must be in (0, 180)"),
            (self.spatial_keypoints > 0, "spatial_keypoints must be positive"),
            (self.force_encoder in FORCE_ENCODERS, f"force_encoder must be one of "
                                                   f"{FORCE_ENCODERS}"),
            (self.horizon > 0 and self.horizon % 2 ** (len(self.unet.down_dims) - 1) == 0,
             "horizon must be a positive multiple of 2^(levels of the U-Net - 1)"),
            (0 < self.execute_steps <= self.horizon, "execute_steps must be in [1, horizon]"),
            (0 <= self.crossfade_steps <= self.horizon, "crossfade_steps must be in [0, horizon]"),
            (self.waypoint_interpolation in WAYPOINT_INTERPOLATIONS,
             f"waypoint_interpolation must be one of {WAYPOINT_INTERPOLATIONS}"),
            (self.plan_samples >= 1, "plan_samples must be >= 1"),
            (len(self.arm_k_high) in (0, self.n_arms)
             and all(math.isfinite(k) and k > 0.0 for k in self.arm_k_high),
             "arm_k_high needs one positive stiffness per arm (or none)"),
            (not self.arm_k_high or self.predicts_stiffness,
             "arm_k_high is for ACP variants (a baseline's stiffness is uniform)"),
            (self.sampling_seed_offset >= 0, "sampling_seed_offset must be >= 0"),
            (self.plan_selection in PLAN_SELECTIONS,
             f"plan_selection must be one of {PLAN_SELECTIONS}"),
            (self.n_arms > 0 and self.n_cameras >= 0, "n_arms must be > 0, n_cameras >= 0"),
            (self.n_obs_images >= 1 and self.n_obs_poses >= 1, "need at least one image and "
                                                               "one pose of history"),
            (self.image_stride >= 1, "image_stride must be >= 1"),
            (len(self.image_size) == 2 and len(self.crop_size) == 2
             and len(self.encoder_input_size) == 2, "image sizes are [height, width]"),
            (all(c <= s for c, s in zip(self.crop_size, self.image_size, strict=True)),
             "crop_size must not exceed image_size"),
            (self.d_model % self.n_heads == 0, "d_model must be a multiple of n_heads"),
            (len(self.resnet_widths) == 4 and min(self.resnet_widths) > 0,
             "resnet_widths must be four positive widths"),
            (self.obs_dt > 0.0, "obs_dt must be > 0"),
            (self.fft_stem in ("imagenet", "small"), "fft_stem must be imagenet or small"),
            (self.virtual_target_encoding in VIRTUAL_TARGET_ENCODINGS,
             f"virtual_target_encoding must be one of {VIRTUAL_TARGET_ENCODINGS}"),
            (self.prediction_type in ("epsilon", "sample"), "prediction_type must be epsilon "
                                                           "or sample"),
            (0 < self.num_inference_steps <= self.num_train_timesteps,
             "num_inference_steps must be in [1, num_train_timesteps]"),
            (self.contact_height_weight >= 0.0, "contact_height_weight must be >= 0"),
            (self.action_position_halfspan >= 0.0, "action_position_halfspan must be >= 0"),
            (self.contact_height_weight == 0.0 or self.n_cameras > 0,
             "contact_height_weight needs a camera"),
            (0.0 <= self.train.val_fraction < 1.0, "train.val_fraction must be in [0, 1)"),
            (0.0 <= self.train.force_swap_prob < 1.0, "train.force_swap_prob must be in [0, 1)"),
            (self.train.force_swap_prob == 0.0 or self.force_encoder != "none",
             "train.force_swap_prob needs a force encoder"),
            (self.train.force_swap_prob == 0.0 or self.force_encoder != "fft_conv",
             "train.force_swap_prob is not implemented for the fft_conv force encoder"),
            (self.train.epochs >= 0 and self.train.batch_size > 0, "train.epochs >= 0 and "
                                                                   "train.batch_size > 0"),
        ]
        for ok, message in checks:
            if not ok:
                raise UserError(f"policy config: {message}")
        return self


def config_from_dict(data: dict) -> PolicyConfig:
    """A PolicyConfig from `dataclasses.asdict` output (e.g. a checkpoint's record)."""
    if "virtual_target_encoding" not in data:  # saved before the field: the original encoding
        data = dict(data, virtual_target_encoding="observed")
    return yaml_load_typed(schema=PolicyConfig, data=yaml.safe_dump(data),
                           defaults=PolicyConfig())


def load_policy_config(filename: Path | None = None, base: PolicyConfig | None = None,
                       ) -> PolicyConfig:
    """`base` (default: PolicyConfig()) overridden by the YAML file, if any; bad files are a
    UserError."""
    base = PolicyConfig() if base is None else base
    if filename is None:
        return base
    filename = Path(filename)
    if not filename.is_file():
        raise UserError(f"config file not found: {filename}")
    try:
        text = filename.read_text()
        if not text.strip():
            return base
        return yaml_load_typed(schema=PolicyConfig, data=text, defaults=base)
    except (RuntimeError, ValueError, TypeError, AssertionError, yaml.YAMLError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise UserError(f"bad config {filename}: {first}") from None
