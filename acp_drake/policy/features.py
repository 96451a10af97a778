"""Raw observations -> the model's inputs (numpy), shared by the dataset and the deployed policy
so that training and the simulation see exactly the same features.

A raw observation is a dict:
  images: (cameras, T_img, H, W, 3 or 4) uint8, oldest first (RGBA from Drake is accepted);
  poses:  (arms, T_pose, 7) world tool poses [x y z qw qx qy qz], oldest first;
  force:  per arm, either the log spectrogram (arms, 6, bins, frames) or a wrench window
          (arms, N, 6), compensated, tool frame, oldest first (N >= what the encoder needs;
          the fft_conv encoder, which also sees the newest samples, needs the window).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from acp_drake.learning.spectrogram import spectrogram, spectrogram_shape
from acp_drake.policy.actions import pose_features
from acp_drake.policy.config import SPECTROGRAM_ENCODERS, PolicyConfig

__all__ = ["force_input", "force_input_shape", "force_inputs", "force_window", "model_inputs"]


def force_input_shape(config: PolicyConfig) -> tuple[int, ...]:
    """Shape of one arm's 'force' input to the model: (6, 30, 17) or (32, 6); () without force.
    fft_conv's second input, 'force_recent', is (conv_samples, 6)."""
    if config.force_encoder in SPECTROGRAM_ENCODERS:
        return spectrogram_shape(config.spectrogram)
    if config.force_encoder == "conv":
        return (config.conv_samples, 6)
    return ()


def force_input(force: NDArray, config: PolicyConfig) -> NDArray[np.float32]:
    """One observation's force (arms, ...) as the encoder's input (arms, *force_input_shape)."""
    force = np.asarray(force)
    want = force_input_shape(config)
    if config.force_encoder in SPECTROGRAM_ENCODERS:
        if force.shape[1:] == want:
            return force.astype(np.float32)
        n = config.spectrogram.n_samples
        if force.ndim == 3 and force.shape[2] == 6 and force.shape[1] >= n:
            return spectrogram(force[:, -n:], config.spectrogram)
    elif force.ndim == 3 and force.shape[2] == 6 and force.shape[1] >= config.conv_samples:
        return force[:, -config.conv_samples:].astype(np.float32)
    raise ValueError(f"force has shape {force.shape}; the {config.force_encoder} encoder needs "
                     f"(arms, {', '.join(map(str, want))}) or a longer wrench window")


def force_window(config: PolicyConfig) -> int:
    """Newest wrench samples per arm that the force inputs are computed from (0 without force)."""
    return {"fft": config.spectrogram.n_samples, "conv": config.conv_samples,
            "fft_conv": max(config.spectrogram.n_samples, config.conv_samples)
            }.get(config.force_encoder, 0)


def force_inputs(force: NDArray, config: PolicyConfig) -> dict[str, NDArray[np.float32]]:
    """One observation's force (arms, ...) as the model's force inputs: {'force'} and, for
    fft_conv, {'force_recent': (arms, conv_samples, 6)}, the newest raw samples beside the
    spectrogram; {} without a force encoder."""
    if config.force_encoder == "none":
        return {}
    out = {"force": force_input(force, config)}
    if config.force_encoder == "fft_conv":
        force = np.asarray(force)
        if force.ndim != 3 or force.shape[2] != 6 or force.shape[1] < force_window(config):
            raise ValueError(f"force has shape {force.shape}; the fft_conv encoder needs a "
                             f"wrench window (arms, >= {force_window(config)}, 6)")
        out["force_recent"] = force[:, -config.conv_samples:].astype(np.float32)
    return out


def model_inputs(obs: dict, config: PolicyConfig) -> dict[str, NDArray]:
    """One raw observation -> {'image': (cams, T, 3, H, W) uint8, 'pose': (P,) float32,
    'force': (arms, ...) float32 and, for fft_conv, 'force_recent' (both absent without a
    force encoder)}."""
    images = np.asarray(obs["images"])
    poses = np.asarray(obs["poses"], dtype=float)
    expect_img = (config.n_cameras, config.n_obs_images, *config.image_size)
    if images.ndim != 5 or images.shape[:4] != expect_img or images.shape[4] not in (3, 4):
        raise ValueError(f"images have shape {images.shape}, expected {expect_img} + (3,)")
    if poses.shape != (config.n_arms, config.n_obs_poses, 7):
        raise ValueError(f"poses have shape {poses.shape}, expected "
                         f"{(config.n_arms, config.n_obs_poses, 7)}")
    out = {
        "image": np.ascontiguousarray(np.moveaxis(images[..., :3], -1, 2), dtype=np.uint8),
        "pose": np.concatenate([pose_features(p, config.absolute_pose_obs) for p in poses])
        .astype(np.float32),
    }
    if config.force_encoder != "none":
        out.update(force_inputs(obs["force"], config))
        if out["force"].shape[0] != config.n_arms:
            raise ValueError(f"force has {out['force'].shape[0]} arms, expected {config.n_arms}")
    return out
