"""Affine normalisation of the actions, pose features and force inputs, fitted on the dataset.

Actions and poses: min-max to [-1, 1] per dimension (REFERENCE.md section 4), except the 6-D
rotation entries, which already lie in [-1, 1] and are left as they are; the actions' position
columns can be given a least half-width (`PolicyConfig.action_position_halfspan`). Force: per
channel (and per spectrogram frequency bin) mean and standard deviation. The parameters are
buffers, so they travel in the policy's state dict.
"""

from __future__ import annotations

import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn

from acp_drake.policy.actions import (
    action_position_mask,
    action_rotation_mask,
    pose_features_rotation_mask,
)
from acp_drake.policy.config import SPECTROGRAM_ENCODERS, PolicyConfig
from acp_drake.policy.features import force_input_shape

RANGE_EPS = 1e-4  # a dimension that varies less than this is only centred
STD_EPS = 1e-3
# One episode that alone widens a range by more than this is reported before training: a single
# stray demonstration (an item tumbling away, the hand chasing it across the table) once
# squeezed every other episode's positions into a third to a fifth of [-1, 1] and ruined a policy.
WIDENING_FACTOR = 1.5


def _stat_shape(config: PolicyConfig) -> tuple[int, ...]:
    """Shape of the force statistics (arms, ...) broadcastable over one sample's force."""
    if config.force_encoder in SPECTROGRAM_ENCODERS:
        c, bins, _ = force_input_shape(config)
        return (config.n_arms, c, bins, 1)  # per channel and frequency bin
    if config.force_encoder == "conv":
        return (config.n_arms, 1, 6)
    return (config.n_arms,)


def _force_stat_shapes(config: PolicyConfig) -> dict[str, tuple[int, ...]]:
    """The force inputs' keys and their statistics' shapes: 'force', and for fft_conv
    'force_recent' (per arm and wrench channel, as the conv encoder's)."""
    shapes = {"force": _stat_shape(config)}
    if config.force_encoder == "fft_conv":
        shapes["force_recent"] = (config.n_arms, 1, 6)
    return shapes


def minmax(values: NDArray, identity: NDArray[np.bool_],
           min_span: NDArray | None = None) -> tuple[NDArray, NDArray]:
    """(scale, offset) mapping each column of values (N, D) to [-1, 1]; identity columns kept.
    A column whose range is narrower than its `min_span` (D,) gets that width instead, centred
    on the range's middle."""
    lo, hi = values.min(axis=0), values.max(axis=0)
    if min_span is not None:
        widen = 0.5 * np.maximum(min_span - (hi - lo), 0.0)
        lo, hi = lo - widen, hi + widen
    span = hi - lo
    flat = span < RANGE_EPS
    scale = np.where(flat, 1.0, 2.0 / np.where(flat, 1.0, span))
    offset = np.where(flat, -0.5 * (lo + hi), -1.0 - lo * scale)
    return np.where(identity, 1.0, scale), np.where(identity, 0.0, offset)


def widened_ranges(values: NDArray, groups: NDArray, identity: NDArray[np.bool_],
                   factor: float = WIDENING_FACTOR,
                   min_span: NDArray | None = None) -> list[tuple[int, int, float]]:
    """(group, column, ratio) wherever one group of rows (an episode) alone makes a column's
    min-max range more than `factor` times what the other groups span: min-max normalisation
    then leaves the others that much less of [-1, 1]. values (N, D), groups (N,) of ints;
    ranges narrower than `min_span` (D,), as `minmax` widens them, count as that wide."""
    ids = np.unique(groups)
    if len(ids) < 3:
        return []
    lo = np.stack([values[groups == g].min(axis=0) for g in ids])  # (G, D)
    hi = np.stack([values[groups == g].max(axis=0) for g in ids])
    least = np.zeros(values.shape[1]) if min_span is None else np.asarray(min_span, float)
    found = []
    for d in np.flatnonzero(~identity):
        lo_order, hi_order = np.argsort(lo[:, d]), np.argsort(hi[:, d])
        span = max(hi[hi_order[-1], d] - lo[lo_order[0], d], least[d])
        for g in {int(lo_order[0]), int(hi_order[-1])}:
            rest_lo = lo[lo_order[1], d] if lo_order[0] == g else lo[lo_order[0], d]
            rest_hi = hi[hi_order[-2], d] if hi_order[-1] == g else hi[hi_order[-1], d]
            rest = max(rest_hi - rest_lo, least[d], RANGE_EPS)
            if span > factor * rest:
                found.append((int(ids[g]), int(d), float(span / rest)))
    return sorted(found)


def stray_episodes(config: PolicyConfig, action: NDArray, pose: NDArray,
                   episode: NDArray) -> list[tuple[str, int, int, float]]:
    """(key, episode, column, ratio) of the episodes that alone widen an action or pose
    column's range (widened_ranges): action (N, H, D), pose (N, P), episode (N,) per sample."""
    h, d = action.shape[1:]
    checks = (("action", action.reshape(-1, d), np.repeat(episode, h),
               action_rotation_mask(config.n_arms, config.action_dim_per_arm),
               action_min_span(config)),
              ("pose", pose, episode, pose_features_rotation_mask(
                  config.n_arms, config.n_obs_poses, config.absolute_pose_obs), None))
    return [(key, g, col, ratio) for key, values, groups, identity, least in checks
            for g, col, ratio in widened_ranges(values, groups, identity, min_span=least)]


def action_min_span(config: PolicyConfig) -> NDArray:
    """Least width (action_dim,) of each action column's normalised range: twice
    `action_position_halfspan` for the position columns, 0 elsewhere."""
    mask = action_position_mask(config.n_arms, config.action_dim_per_arm,
                                config.virtual_target_encoding)
    return np.where(mask, 2.0 * config.action_position_halfspan, 0.0)


class Normalizer(nn.Module):
    """x_normalised = x * scale + offset for the keys 'action', 'pose', 'force' (and, for
    fft_conv, 'force_recent')."""

    def __init__(self, config: PolicyConfig) -> None:
        super().__init__()
        pose_dim = len(pose_features_rotation_mask(config.n_arms, config.n_obs_poses,
                                                   config.absolute_pose_obs))
        shapes = {"action": (config.action_dim,), "pose": (pose_dim,),
                  **_force_stat_shapes(config)}
        for key, shape in shapes.items():
            self.register_buffer(f"{key}_scale", torch.ones(shape))
            self.register_buffer(f"{key}_offset", torch.zeros(shape))
        self._config = config

    def fit(self, action: NDArray, pose: NDArray, force: NDArray | None = None,
            force_recent: NDArray | None = None) -> Normalizer:
        """Fit on training samples: action (N, H, D), pose (N, P), force (N, arms, ...) and,
        for fft_conv, force_recent (N, arms, conv_samples, 6)."""
        cfg = self._config
        a_scale, a_offset = minmax(action.reshape(-1, action.shape[-1]),
                                   action_rotation_mask(cfg.n_arms, cfg.action_dim_per_arm),
                                   action_min_span(cfg))
        p_scale, p_offset = minmax(pose, pose_features_rotation_mask(
            cfg.n_arms, cfg.n_obs_poses, cfg.absolute_pose_obs))
        self._set("action", a_scale, a_offset)
        self._set("pose", p_scale, p_offset)
        given = {"force": force, "force_recent": force_recent}
        for key, shape in _force_stat_shapes(cfg).items():
            values = given[key]
            if values is None or cfg.force_encoder == "none":
                continue
            axes = tuple(i for i, n in enumerate((values.shape[0],) + shape) if n == 1 or i == 0)
            mean = values.mean(axis=axes, keepdims=True)[0]
            std = np.maximum(values.std(axis=axes, keepdims=True)[0], STD_EPS)
            self._set(key, 1.0 / std, -mean / std)
        return self

    def _set(self, key: str, scale: NDArray, offset: NDArray) -> None:
        getattr(self, f"{key}_scale").copy_(torch.as_tensor(scale, dtype=torch.float32))
        getattr(self, f"{key}_offset").copy_(torch.as_tensor(offset, dtype=torch.float32))

    def normalize(self, key: str, x: torch.Tensor) -> torch.Tensor:
        """x * scale + offset (broadcast over leading batch and time axes)."""
        return x * getattr(self, f"{key}_scale") + getattr(self, f"{key}_offset")

    def unnormalize(self, key: str, x: torch.Tensor) -> torch.Tensor:
        """The inverse of `normalize`."""
        return (x - getattr(self, f"{key}_offset")) / getattr(self, f"{key}_scale")

    def summary(self) -> dict[str, list]:
        """The parameters as nested lists (recorded in checkpoints for people to read)."""
        return {name: buf.tolist() for name, buf in self.named_buffers()}
