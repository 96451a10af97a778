"""A tiny synthetic dataset store in the collect/label layout, written with plain zarr calls."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from acp_drake.learning.labels import LabelConfig, compute_labels

TINY_CONFIG = """\
image_encoder: small_cnn
resnet_widths: [8, 16, 32, 64]
d_model: 32
n_heads: 2
conv_channels: 16
conv_output_dim: 64
unet: {down_dims: [16, 32], step_embed_dim: 16}
num_inference_steps: 4
train: {batch_size: 16, warmup_steps: 2, checkpoint_every: 1, epochs: 2}
"""


def synthetic_episode(rng: np.random.Generator, duration: float, n_arms: int) -> dict:
    """Arrays of one episode: each arm slides along x and presses down half-way through."""
    t = np.arange(0.0, duration, 0.002)
    tw = np.arange(0.0, duration, 0.001)
    arms = []
    for i in range(n_arms):
        x0, speed = rng.uniform(0.4, 0.5), rng.uniform(0.02, 0.05)
        pose = np.zeros((len(t), 7))
        pose[:, 0], pose[:, 1], pose[:, 2] = x0 + speed * t, 0.2 * i, 0.1
        pose[:, 4] = 1.0  # tool pointing down: 180 degrees about x
        press = rng.uniform(2.0, 8.0)
        wrench = np.zeros((len(tw), 6))
        wrench[:, 2] = np.where(tw > 0.5 * duration, press, 0.0)  # the table pushes back
        wrench += rng.normal(scale=0.05, size=wrench.shape)
        labels = compute_labels(pose, t, wrench, tw, LabelConfig())
        arms.append({"time": t, "pose": pose, "command_pose": pose, "hand_wrench":
                     np.zeros((len(t), 6)), "wrench_time": tw, "wrench": wrench,
                     "stiffness": labels["stiffness"],
                     "virtual_target": labels["virtual_target"]})
    return {"arms": arms}


def make_store(path: Path, *, task: str = "flip", episodes: int = 3, duration: float = 2.0,
               image_size: int = 32, labelled: bool = True, seed: int = 0) -> Path:
    """Write a store of `episodes` synthetic episodes; cameras see a colour that follows x."""
    import zarr

    rng = np.random.default_rng(seed)
    n_arms = 2 if task == "wipe" else 1
    root = zarr.open_group(str(path), mode="w")
    root.attrs.update({"format": "acp_drake.dataset", "version": 1, "task": task})
    for e in range(episodes):
        data = synthetic_episode(rng, duration, n_arms)
        group = root.create_group(f"episode_{e:04d}")
        attrs = {"task": task, "scenario": "train", "seed": e, "success": True, "metrics": {},
                 "summary": {}, "n_arms": n_arms, "duration_s": duration,
                 "robot_rate_hz": 500, "wrench_rate_hz": 1000, "camera_fps": 10.0,
                 "camera_size": [image_size, image_size], "objects": {}, "code_version": "test"}
        if labelled:
            attrs["labels"] = {"window_s": 1.0, "code_version": "test"}
        group.attrs.update(attrs)
        for i, arm in enumerate(data["arms"]):
            for key, value in arm.items():
                if key in ("stiffness", "virtual_target") and not labelled:
                    continue
                group.create_array(f"robot{i}/{key}", data=np.asarray(value, dtype=np.float64))
            frames_t = np.arange(0.0, duration, 0.1)
            x = np.interp(frames_t, arm["time"], arm["pose"][:, 0])
            rgb = np.zeros((len(frames_t), image_size, image_size, 3), np.uint8)
            rgb[..., 0] = np.clip((x - 0.4) * 2000, 0, 255).astype(np.uint8)[:, None, None]
            rgb[:, : image_size // 2, :, 1] = 200
            group.create_array(f"camera{i}/time", data=frames_t)
            group.create_array(f"camera{i}/rgb", data=rgb, chunks=(1, image_size, image_size, 3))
    return path


def tiny_config(variant: str = "acp", task: str = "flip", **overrides):
    """A PolicyConfig small enough for unit tests: 32 px images, narrow networks."""
    import dataclasses as dc

    from acp_drake.policy.config import PolicyConfig, UnetConfig

    base = PolicyConfig().for_task(task).for_variant(variant)
    fields = {"image_size": [32, 32], "crop_size": [28, 28], "encoder_input_size": [28, 28],
              "image_encoder": "small_cnn", "resnet_widths": [8, 16, 32, 64], "d_model": 32,
              "n_heads": 2, "conv_channels": 16, "conv_output_dim": 64,
              "unet": UnetConfig(down_dims=[16, 32], step_embed_dim=16),
              "num_inference_steps": 4}
    fields.update(overrides)
    return dc.replace(base, **fields).validate()


def random_obs(config, rng: np.random.Generator, raw_wrench: bool = True) -> dict:
    """A raw observation for `config` with random content."""
    from acp_drake.policy.features import force_input_shape

    h, w = config.image_size
    poses = np.zeros((config.n_arms, config.n_obs_poses, 7))
    poses[..., :3] = rng.normal(scale=0.1, size=poses[..., :3].shape) + [0.5, 0.0, 0.2]
    poses[..., 4] = 1.0
    obs = {"images": rng.integers(0, 256, (config.n_cameras, config.n_obs_images, h, w, 4),
                                  dtype=np.uint8), "poses": poses}
    if config.force_encoder != "none":
        shape = (1000, 6) if raw_wrench else force_input_shape(config)
        obs["force"] = rng.normal(size=(config.n_arms, *shape)).astype(np.float32)
    return obs
