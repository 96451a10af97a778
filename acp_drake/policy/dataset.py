"""Training samples from a zarr store in the project's dataset layout (see `collect`/`label`).

Samples lie on the policy's 10 Hz grid of each episode, t = t0 + k obs_dt. One sample holds:
  images: the `n_obs_images` camera frames at or before t, t - s obs_dt, ... (s: `image_stride`;
    oldest first; before the episode's start: the first frame);
  poses: the measured tool poses at t, t - obs_dt, t - 2 obs_dt (before the episode's start:
    the first pose);
  force: the newest wrench samples of a 1 kHz grid ending at t (the last 1 s for the
    spectrogram, the last 32 for the causal convolution, both for fft_conv), zero before the
    recording starts, as in the simulated sensor's buffer;
  action: `horizon` waypoints at t + j obs_dt (j = 1..horizon; past the end: the last label)
    from the reference pose (= measured pose), virtual-target and stiffness labels, relative to
    the pose at t;
  contact_height (only with `contact_height_weight` > 0): the first arm's first-contact
    height above its height at t [m], and 1 if t comes before that contact, else 0;
  force_swap_ok (only with `train.force_swap_prob` > 0): whether t lies at least
    `train.force_swap_after_contact_s` after the episode's first contact (any arm), or any t
    where that is negative: the samples whose force the augmentation may swap.
With `train.skip_deliberate_tries`, a demonstration whose first try the teacher spoiled on
purpose has no samples before that try was over (acp_drake.policy.deliberate_tries).
Train and validation samples come from disjoint episodes (`split_episodes`).
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from numpy.typing import NDArray

from acp_drake.dataset.layout import recorded_camera
from acp_drake.errors import UserError
from acp_drake.policy.actions import encode_actions, pose_features
from acp_drake.policy.config import PolicyConfig
from acp_drake.policy.contact_height import (
    contact_height_targets,
    first_contact,
    first_contact_height,
)
from acp_drake.policy.deliberate_tries import is_deliberate_try, recovery_start
from acp_drake.policy.features import force_inputs, force_window

FORMAT = "acp_drake.dataset"
EPISODE = re.compile(r"^episode_\d{4}$")
TIME_TOL = 1e-6  # a sample stamped within this of t counts as "at t" [s]


@dataclass
class ArmData:
    """One arm's recordings in one episode."""

    time: NDArray[np.float64]  # (N,) pose times
    pose: NDArray[np.float64]  # (N, 7)
    virtual_target: NDArray[np.float64] | None  # (N, 7) label
    stiffness: NDArray[np.float64] | None  # (N,) label
    wrench: NDArray[np.float32]  # (L, 6) on the 1 kHz grid starting at `wrench_origin`
    wrench_origin: float


@dataclass
class Episode:
    """One episode's arms and cameras."""

    name: str
    arms: list[ArmData]
    camera_time: list[NDArray[np.float64]]
    camera_rgb: list[NDArray[np.uint8]]  # (F, H, W, 3) per camera
    # where training starts: recovery_start for a deliberate try, with
    # train.skip_deliberate_tries; -inf (every sample) otherwise
    train_from: float = -math.inf


def open_store(path: str | Path, task: str | None = None):
    """The store's root group, checked to be an acp_drake dataset (of `task`); else UserError."""
    import zarr

    path = Path(path)
    if not path.exists():
        raise UserError(f"dataset not found: {path}")
    try:
        root = zarr.open_group(str(path), mode="r")
    except Exception as exc:  # any unreadable store is a problem with the user's input
        raise UserError(f"{path}: not a zarr store ({type(exc).__name__})") from None
    attrs = dict(root.attrs)
    if attrs.get("format") != FORMAT:
        raise UserError(f"{path}: not an acp_drake dataset (root attribute format is "
                        f"{attrs.get('format')!r})")
    if task is not None and attrs.get("task") != task:
        raise UserError(f"{path}: a {attrs.get('task')!r} dataset, not {task!r}")
    return root


def episode_names(root) -> list[str]:
    """The store's episodes, sorted; episodes flagged unsuccessful are left out."""
    names = sorted(k for k in root.group_keys() if EPISODE.match(k))
    return [n for n in names if root[n].attrs.get("success", True) is not False]


# Attributes that say how or when a store was made, not what it holds: the same collection
# command rerun, by another commit or in another folder, gives the same fingerprint.
PROVENANCE_KEYS = frozenset({"code_version", "machine", "wall_time_s", "real_time_factor",
                             "collect", "collection"})


def _without_provenance(value):
    """`value` with PROVENANCE_KEYS dropped from its mappings, at any depth."""
    if isinstance(value, dict):
        return {k: _without_provenance(v) for k, v in value.items() if k not in PROVENANCE_KEYS}
    if isinstance(value, list | tuple):
        return [_without_provenance(v) for v in value]
    return value


def fingerprint(root, names: list[str]) -> str:
    """SHA-256 of the root attributes and, per episode, its name, attributes and array shapes,
    less PROVENANCE_KEYS: it changes whenever the data a training run saw changes (seeds,
    scenes, the teacher's measured outcome to the last bit, labels' parameters), not when the
    same data are recollected by other code or at another speed."""
    root_attrs = _without_provenance(dict(root.attrs))
    digest = hashlib.sha256(json.dumps(root_attrs, sort_keys=True, default=str).encode())
    for name in names:
        group = root[name]
        shapes = {p: list(a.shape) for p, a in group.members(max_depth=None)
                  if hasattr(a, "shape")}
        record = [name, _without_provenance(dict(group.attrs)), sorted(shapes.items())]
        digest.update(json.dumps(record, sort_keys=True, default=str).encode())
    return digest.hexdigest()


def split_episodes(names: list[str], val_fraction: float, seed: int,
                   ) -> tuple[list[str], list[str]]:
    """(train, validation) episode names, a seeded shuffle; at least one validation episode
    when val_fraction > 0 and there are two or more episodes."""
    order = [names[i] for i in np.random.default_rng(seed).permutation(len(names))]
    n_val = int(round(val_fraction * len(names)))
    if val_fraction > 0.0 and len(names) >= 2:
        n_val = min(max(n_val, 1), len(names) - 1)
    return sorted(order[n_val:]), sorted(order[:n_val])


def _wrench_grid(time: NDArray, wrench: NDArray, origin: float, end: float,
                 rate: float) -> NDArray[np.float32]:
    """The wrench on the grid origin + i / rate up to `end`: linear interpolation, zero before
    the first sample, the last sample after the end."""
    n = int(np.ceil((end - origin) * rate)) + 2
    grid = origin + np.arange(n) / rate
    return np.stack([np.interp(grid, time, wrench[:, c], left=0.0) for c in range(6)],
                    axis=-1).astype(np.float32)


def load_episode(root, name: str, config: PolicyConfig, need_labels: bool,
                 path: str = "") -> Episode:
    """Read one episode into memory; a missing array or label is a UserError."""
    group = root[name]
    rate = config.spectrogram.sample_rate
    window = max(config.spectrogram.n_samples, config.conv_samples) / rate
    arms = []
    try:
        for i in range(config.n_arms):
            arm = group[f"robot{i}"]
            time = np.asarray(arm["time"][...], dtype=float)
            labelled = "stiffness" in arm and "virtual_target" in arm
            if need_labels and not (labelled and "labels" in group.attrs):
                raise UserError(f"{path}: {name} has no compliance labels; run "
                                "`python -m acp_drake.label` on the store first")
            origin = time[0] - window
            arms.append(ArmData(
                time=time, pose=np.asarray(arm["pose"][...], dtype=float),
                virtual_target=np.asarray(arm["virtual_target"][...], float) if labelled else None,
                stiffness=np.asarray(arm["stiffness"][...], float) if labelled else None,
                wrench=_wrench_grid(np.asarray(arm["wrench_time"][...], float),
                                    np.asarray(arm["wrench"][...], float), origin, time[-1],
                                    rate),
                wrench_origin=origin))
        times = [np.asarray(group[f"camera{c}/time"][...], float)
                 for c in range(config.n_cameras)]
        rgb = [np.asarray(group[f"camera{c}/rgb"][...]) for c in range(config.n_cameras)]
    except KeyError as exc:
        raise UserError(f"{path}: {name} lacks {exc}") from None
    for c, frames in enumerate(rgb):
        if frames.shape[1:3] != tuple(config.image_size) or len(frames) == 0:
            raise UserError(f"{path}: {name}/camera{c} has frames {frames.shape[1:3]}, the "
                            f"policy expects {tuple(config.image_size)} (height, width)")
    if config.n_cameras:  # a policy runs with one camera: its episodes must share it
        fov_deg, mount = recorded_camera(root[name].attrs)
        if (not np.allclose(mount, config.camera_mount)
                or not np.isclose(fov_deg, config.camera_fov_deg)):
            raise UserError(f"{path}: {name} was recorded with camera mount {mount} and field "
                            f"of view {fov_deg} deg, the policy's are "
                            f"{list(config.camera_mount)} and {config.camera_fov_deg} deg")
    attrs = dict(group.attrs)
    train_from = -math.inf
    if config.train.skip_deliberate_tries and is_deliberate_try(
            attrs.get("objects", {}).get("teacher", {})):
        train_from = recovery_start(attrs, f"{path}: {name}")
    return Episode(name=name, arms=arms, camera_time=times, camera_rgb=rgb,
                   train_from=train_from)


def _joined(parts: list[NDArray], empty_shape: tuple[int, ...], dtype) -> NDArray:
    """The per-episode arrays `parts` concatenated as `dtype`; an empty array of `empty_shape`
    when there are none."""
    return (np.concatenate(parts).astype(dtype, copy=False) if parts
            else np.zeros(empty_shape, dtype))


def at_or_before(times: NDArray, queries: NDArray) -> NDArray[np.int64]:
    """Index of the last sample stamped at or before each query (the first one if none)."""
    idx = np.searchsorted(times, queries + TIME_TOL, side="right") - 1
    return np.clip(idx, 0, len(times) - 1)


class ACPDataset(torch.utils.data.Dataset):
    """Samples of `episodes` for `config` (see the module doc); items are the model's inputs
    ('image', 'pose', 'force') and the unnormalised 'action' (horizon, action_dim)."""

    def __init__(self, episodes: list[Episode], config: PolicyConfig) -> None:
        self.config = config
        self.episodes = episodes
        dt, cfg = config.obs_dt, config
        index, actions, poses, frames, wrench_end, heights = [], [], [], [], [], []
        since_contact = []
        self.skipped_samples = 0  # left out as deliberate tries (train.skip_deliberate_tries)
        for e, episode in enumerate(episodes):
            lead = episode.arms[0].time
            ticks = np.arange(int(np.floor((lead[-1] - lead[0]) / dt + TIME_TOL)) + 1)
            t = lead[0] + dt * ticks
            kept = t >= episode.train_from - TIME_TOL
            self.skipped_samples += int((~kept).sum())
            ticks, t = ticks[kept], t[kept]
            if len(t) == 0:
                continue
            index.append(np.stack([np.full(len(t), e), ticks], axis=-1))
            past = t[:, None] - dt * np.arange(cfg.n_obs_poses)[::-1]
            future = np.minimum(t[:, None] + dt * np.arange(1, cfg.horizon + 1), lead[-1])
            arm_actions, arm_poses, arm_end = [], [], []
            for arm in episode.arms:
                i_past, i_future = at_or_before(arm.time, past), at_or_before(arm.time, future)
                observed = arm.pose[i_past[:, -1]]
                labels = {}
                if cfg.predicts_stiffness:
                    labels = {"virtual": arm.virtual_target[i_future], "k": arm.stiffness[i_future],
                              "encoding": cfg.virtual_target_encoding}
                arm_actions.append(encode_actions(arm.pose[i_future], observed, **labels))
                arm_poses.append(pose_features(arm.pose[i_past], cfg.absolute_pose_obs))
                arm_end.append(np.rint((t - arm.wrench_origin) * cfg.spectrogram.sample_rate))
            rate = cfg.spectrogram.sample_rate
            touches = [arm.wrench_origin + i / rate for arm in episode.arms
                       if (i := first_contact(arm.wrench, rate)) is not None]
            since_contact.append(t - min(touches) if touches else np.full(len(t), -np.inf))
            if cfg.contact_height_weight > 0.0:
                arm = episode.arms[0]
                contact = first_contact_height(arm.time, arm.pose, arm.wrench,
                                               arm.wrench_origin, cfg.spectrogram.sample_rate)
                now = arm.pose[at_or_before(arm.time, t), 2]
                heights.append(np.stack(contact_height_targets(contact, t, now), axis=-1))
            actions.append(np.concatenate(arm_actions, axis=-1))
            poses.append(np.concatenate(arm_poses, axis=-1))
            wrench_end.append(np.stack(arm_end, axis=-1).astype(np.int64))
            frame_t = t[:, None] - dt * cfg.image_stride * np.arange(cfg.n_obs_images)[::-1]
            frames.append(np.stack([at_or_before(ct, frame_t) for ct in episode.camera_time],
                                   axis=1) if episode.camera_time else
                          np.zeros((len(t), 0, cfg.n_obs_images), np.int64))
        # No samples at all (no episodes, or every one left out) gives an empty dataset.
        self._index = _joined(index, (0, 2), np.int64)
        # (n, horizon, action_dim)
        self.actions = _joined(actions, (0, cfg.horizon, cfg.action_dim), np.float32)
        self.pose_features = _joined(poses, (0, 0), np.float32)  # (n, P)
        self._frames = _joined(frames, (0, cfg.n_cameras, cfg.n_obs_images), np.int64)
        self._wrench_end = _joined(wrench_end, (0, cfg.n_arms), np.int64)  # (n, arms)
        # (n, 2): the auxiliary contact-height target [m] and whether it applies
        self.contact_height = (np.concatenate(heights).astype(np.float32) if heights
                               else None)
        self._window = force_window(cfg)
        # (n,) seconds since the episode's first contact (-inf: none); see force_swap_ok
        self.since_contact = np.concatenate(since_contact) if since_contact else np.zeros(0)

    def __len__(self) -> int:
        return len(self._index)

    def sample_episodes(self) -> NDArray[np.int64]:
        """(n,) the index into `episodes` of each sample."""
        return self._index[:, 0]

    def sample_origin(self, i: int) -> tuple[int, float]:
        """(episode index, time [s]) of sample i: the observation its actions are planned from."""
        e, tick = self._index[i]
        return int(e), float(self.episodes[e].arms[0].time[0] + self.config.obs_dt * tick)

    def raw_force(self, i: int) -> NDArray[np.float32]:
        """Sample i's wrench windows (arms, window, 6), oldest first."""
        episode = self.episodes[self._index[i, 0]]
        return np.stack([arm.wrench[end - self._window + 1:end + 1] for arm, end in
                         zip(episode.arms, self._wrench_end[i], strict=True)])

    def __getitem__(self, i: int) -> dict[str, NDArray]:
        episode = self.episodes[self._index[i, 0]]
        images = np.stack([rgb[idx] for rgb, idx in zip(episode.camera_rgb, self._frames[i],
                                                          strict=True)]) \
            if episode.camera_rgb else np.zeros((0, self.config.n_obs_images,
                                                 *self.config.image_size, 3), np.uint8)
        item = {"image": np.ascontiguousarray(np.moveaxis(images, -1, 2)),
                "pose": self.pose_features[i], "action": self.actions[i]}
        if self.config.force_encoder != "none":
            item.update(force_inputs(self.raw_force(i), self.config))
        if self.contact_height is not None:
            item["contact_height"] = self.contact_height[i]
        if self.config.train.force_swap_prob > 0.0:
            item["force_swap_ok"] = self.swappable(i)
        return item

    def swappable(self, i: int) -> bool:
        """Whether the force-swap augmentation may swap sample i's force (see the module doc)."""
        after = self.config.train.force_swap_after_contact_s
        return bool(after < 0.0 or self.since_contact[i] >= after)

    def force_samples(self, max_samples: int, seed: int) -> dict[str, NDArray[np.float32]]:
        """Force inputs ('force' and, for fft_conv, 'force_recent'; each (n, arms, ...)) of up
        to `max_samples` random samples, for fitting the normaliser; {} without force."""
        if self.config.force_encoder == "none" or len(self) == 0:
            return {}
        rng = np.random.default_rng(seed)
        picks = rng.choice(len(self), size=min(max_samples, len(self)), replace=False)
        inputs = [force_inputs(self.raw_force(int(i)), self.config) for i in picks]
        return {key: np.stack([x[key] for x in inputs]) for key in inputs[0]}


def store_layout(root, name: str) -> dict:
    """What an episode implies for the policy: n_arms, n_cameras, image_size [h, w] and the
    wrist camera's camera_fov_deg and camera_mount."""
    group = root[name]
    n_arms = sum(1 for k in group.group_keys() if re.match(r"^robot\d+$", k))
    n_cameras = sum(1 for k in group.group_keys() if re.match(r"^camera\d+$", k))
    size = list(group["camera0/rgb"].shape[1:3]) if n_cameras else None
    fov_deg, mount = recorded_camera(group.attrs)
    return {"n_arms": int(group.attrs.get("n_arms", n_arms)), "n_cameras": n_cameras,
            "image_size": size, "camera_fov_deg": fov_deg, "camera_mount": mount}


def load_dataset(path: str | Path, config: PolicyConfig, seed: int,
                 ) -> tuple[ACPDataset, ACPDataset, dict]:
    """(train, validation, info) from the store at `path`; info records the path, fingerprint
    and episode split. Errors in the store are a UserError."""
    root = open_store(path, config.task)
    names = episode_names(root)
    if len(names) < 2:
        raise UserError(f"{path}: {len(names)} successful episode(s); training needs at least 2 "
                        "(one is held out for the validation loss)")
    train_names, val_names = split_episodes(names, config.train.val_fraction, seed)
    need = config.predicts_stiffness

    def load(which: list[str]) -> list[Episode]:
        return [load_episode(root, n, config, need, str(path)) for n in which]

    info = {"path": str(Path(path).resolve()), "fingerprint": fingerprint(root, names),
            "train_episodes": train_names, "val_episodes": val_names,
            # the evaluation refuses these seeds, even when the store is gone
            "episode_seeds": [int(root[n].attrs["seed"]) for n in names
                              if root[n].attrs.get("seed") is not None]}
    return ACPDataset(load(train_names), config), ACPDataset(load(val_names), config), info
