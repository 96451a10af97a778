"""The names and constants of the demonstration dataset: the contract between `collect`/`label`
and the policy's training (the README's "Datasets" section shows the same layout).

PATH.zarr is a zarr v3 group in a local directory.
  root attrs: {"format": "acp_drake.dataset", "version": 1, "task": "wipe" | "flip"}
  episode_NNNN/   (group, 4 digits, 0-based, contiguous for successful episodes)
    attrs: task, scenario, seed, success (bool), metrics (dict: the task's episode.summarize
           fields), summary (the full `run --summary` dict), n_arms, duration_s,
           robot_rate_hz (500), wrench_rate_hz (1000), camera_fps, camera_size [w, h],
           camera_fov_deg and camera_mount (the WristCameraConfig's; absent in stores
           recorded before they were: the defaults),
           objects (dict describing the vase/mark or item/fixture), code_version,
           labels (absent until labelled; then the LabelConfig fields + code version)
    robot{i}/time           (N,)    float64  seconds, 500 Hz
    robot{i}/pose           (N, 7)  float64  measured tool (TCP) pose in world: position,
                                             quaternion w x y z
    robot{i}/command_pose   (N, 7)  float64  the admittance controller's commanded pose
    robot{i}/hand_wrench    (N, 6)  float64  the teacher's hand wrench in world (analysis only,
                                             never a policy input)
    robot{i}/wrench_time    (M,)    float64  seconds, >= 1 kHz
    robot{i}/wrench         (M, 6)  float64  compensated wrench (tool weight and bias removed),
                                             tool frame, force then torque
    robot{i}/stiffness      (N,)    float64  label, written by `python -m acp_drake.label`
    robot{i}/virtual_target (N, 7)  float64  label, same convention as pose
    camera{i}/rgb           (F, H, W, 3) uint8, chunks (1, H, W, 3), compressed
    camera{i}/time          (F,)    float64  seconds
Arm i: 0 = the wiping arm (wipe) or the single arm (flip); 1 = the holding arm (wipe).
Camera i is the wrist camera of arm i.

Beyond the contract (readers may ignore them): episode attrs `arm_names` and `collect` (the
collection run and attempt that produced the episode), and root attr `collection` (the failed
attempts of each collection run, so that a rerun resumes without redoing them), and root attr
`merged_from` (the stores that `dataset merge` joined, with their episode counts).
"""

from __future__ import annotations

import math
import re

FORMAT = "acp_drake.dataset"
VERSION = 1

EPISODE_PREFIX = "episode_"
EPISODE_RE = re.compile(r"^episode_(\d{4})$")
TEMP_PREFIX = ".tmp_"  # temporary groups and files inside a store; readers skip them

# Per-arm streams at the robot rate (N samples) and at the sensor rate (M samples).
ROBOT_TIME, POSE, COMMAND_POSE, HAND_WRENCH = "time", "pose", "command_pose", "hand_wrench"
WRENCH_TIME, WRENCH = "wrench_time", "wrench"
STIFFNESS, VIRTUAL_TARGET = "stiffness", "virtual_target"
RGB, CAMERA_TIME = "rgb", "time"

# name -> trailing shape, for the arrays every episode has
ROBOT_ARRAYS = {ROBOT_TIME: (), POSE: (7,), COMMAND_POSE: (7,), HAND_WRENCH: (6,)}
WRENCH_ARRAYS = {WRENCH_TIME: (), WRENCH: (6,)}
LABEL_ARRAYS = {STIFFNESS: (), VIRTUAL_TARGET: (7,)}

EPISODE_ATTRS = ("task", "scenario", "seed", "success", "metrics", "summary", "n_arms",
                 "duration_s", "robot_rate_hz", "wrench_rate_hz", "camera_fps", "camera_size",
                 "objects", "code_version")
LABELS_ATTR = "labels"
# The wrist camera (WristCameraConfig's default field of view [deg] and mount on the tool: x, y,
# z [m], roll, pitch, yaw [rad]); stores recorded before their attrs named it used these.
DEFAULT_CAMERA_FOV_DEG = 100.0
DEFAULT_CAMERA_MOUNT = (0.06, 0.0, 0.04, -0.64, 0.0, math.pi / 2)
COLLECTION_ATTR = "collection"

ROW_CHUNK = 16384  # samples per chunk of the low-dimensional streams


def recorded_camera(attrs) -> tuple[float, list[float]]:
    """(camera_fov_deg, camera_mount) of an episode's attributes, the defaults where the store
    predates them."""
    return (float(attrs.get("camera_fov_deg", DEFAULT_CAMERA_FOV_DEG)),
            [float(v) for v in attrs.get("camera_mount", DEFAULT_CAMERA_MOUNT)])


def recorded_setup(attrs) -> tuple[int, list[int], float, list[float]]:
    """(n_arms, camera_size, camera_fov_deg, camera_mount) of an episode's attributes: what every
    episode of a store must share, since one policy trains on it."""
    return (int(attrs["n_arms"]), list(attrs["camera_size"]), *recorded_camera(attrs))


def episode_name(index: int) -> str:
    """`episode_NNNN` of a 0-based index."""
    if not 0 <= index <= 9999:
        raise ValueError(f"episode index must be in [0, 9999], got {index}")
    return f"{EPISODE_PREFIX}{index:04d}"


def robot_group(arm: int) -> str:
    """The group of arm `arm`'s streams."""
    return f"robot{arm}"


def camera_group(arm: int) -> str:
    """The group of arm `arm`'s wrist camera."""
    return f"camera{arm}"
