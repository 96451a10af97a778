"""Does the wrist camera show where the wiping hand must go? A camera-only regressor.

    python bench/camera_probe.py DATA.zarr [--config policies/wipe/train.yaml] [--pool mean]
        [--until 0.3] [--steps 1000]
    python bench/camera_probe.py DATA.zarr --policy POLICY.pt [--until 0.3]

Trains the policy's image encoder (from `--config`, pooling `--pool`) and a two-layer head on
camera 0's frames (the policy's image history) at each observation time up to `--until` [s]
of the training episodes, to predict the height of the wiping arm's first contact (sensor
force above 2 N for 0.3 s, `acp_drake.policy.contact_height`) relative to the arm's height at
that time. Prints the median error on the held-out episodes (the policy split) against their
spread about the training mean: what a policy could read from its camera. With `--policy`,
the same figures for a policy trained with `contact_height_weight` > 0, read from its own
contact-height head on camera 0's newest frame (and its own split).
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import time

import numpy as np
import torch
from torch import nn

from acp_drake.cli import exit_on_user_error
from acp_drake.errors import UserError
from acp_drake.policy.checkpoint import load_policy
from acp_drake.policy.config import PolicyConfig, load_policy_config
from acp_drake.policy.contact_height import HEIGHT_SCALE, first_contact
from acp_drake.policy.dataset import (
    ACPDataset,
    episode_names,
    load_dataset,
    open_store,
    store_layout,
)
from acp_drake.policy.model.image_encoder import ImageEncoder


def samples(data: ACPDataset, until: float) -> tuple[torch.Tensor, torch.Tensor]:
    """(frames (n, T, 3, H, W), first-contact height minus the current height (n, 1) [m])."""
    dt, rate = data.config.obs_dt, data.config.spectrogram.sample_rate
    frames, heights = [], []
    for i, (e, k) in enumerate(data._index):
        if k * dt > until + 1e-9:
            continue
        arm = data.episodes[e].arms[0]
        index = first_contact(arm.wrench, rate)
        index = len(arm.wrench) - 1 if index is None else index
        t_contact = arm.wrench_origin + index / rate
        contact = np.searchsorted(arm.time, t_contact)
        now = np.searchsorted(arm.time, arm.time[0] + k * dt)
        frames.append(data[i]["image"][0])
        heights.append(arm.pose[min(contact, len(arm.time) - 1), 2] - arm.pose[now, 2])
    return torch.from_numpy(np.stack(frames)), torch.tensor(heights, dtype=torch.float32)[:, None]


def read_head(path: str, data_path: str, until: float) -> None:
    """Print how well a policy's own contact-height head (trained with
    contact_height_weight > 0) reads the height from camera 0's newest frame, held out."""
    policy = load_policy(path)
    if policy.contact_height_head is None:
        raise UserError(f"{path}: the policy was trained without contact_height_weight")
    config = policy.config
    train, val, _ = load_dataset(data_path, config, config.train.seed)
    _, y_train = samples(train, until)
    x_val, y_val = samples(val, until)
    with torch.no_grad():
        tokens = policy.obs_encoder.images[0](x_val)[:, -1]
        predicted = policy.contact_height_head(tokens) * HEIGHT_SCALE
    error = float((predicted - y_val).abs().median()) * 100
    spread = float((y_val - y_train.mean(0)).abs().median()) * 100
    print(f"{path}'s contact-height head, frames up to {until} s: {len(x_val)} held-out frames")
    print(f"first-contact height relative to the hand, held out: median error {error:.2f} cm, "
          f"spread {spread:.2f} cm")


@exit_on_user_error
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data")
    parser.add_argument("--config", default="policies/wipe/train.yaml")
    parser.add_argument("--pool", default="mean", choices=("mean", "spatial_softmax"))
    parser.add_argument("--until", type=float, default=0.3)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--policy", help="read this policy's contact-height head instead")
    args = parser.parse_args()
    if args.policy:
        read_head(args.policy, args.data, args.until)
        return
    torch.manual_seed(args.seed)
    config = load_policy_config(args.config, PolicyConfig().for_task("wipe"))
    root = open_store(args.data, "wipe")
    layout = store_layout(root, episode_names(root)[0])
    config = dc.replace(config, image_pool=args.pool, camera_mount=layout["camera_mount"],
                        camera_fov_deg=layout["camera_fov_deg"]).for_variant("stiff").validate()
    train, val, _ = load_dataset(args.data, config, config.train.seed)
    x_train, y_train = samples(train, args.until)
    x_val, y_val = samples(val, args.until)
    mean, std = y_train.mean(0), y_train.std(0)
    encoder = ImageEncoder(config)
    head = nn.Sequential(nn.Linear(config.n_obs_images * config.d_model, 128), nn.ReLU(),
                         nn.Linear(128, 1))
    optimiser = torch.optim.AdamW([*encoder.parameters(), *head.parameters()], 1e-3)
    start = time.time()
    for _ in range(args.steps):
        batch = torch.randint(0, len(x_train), (64,))
        loss = ((head(encoder(x_train[batch]).flatten(1)) - (y_train[batch] - mean) / std) ** 2)
        optimiser.zero_grad()
        loss.mean().backward()
        optimiser.step()
    encoder.eval()
    with torch.no_grad():
        predicted = head(encoder(x_val).flatten(1)) * std + mean
    error = float((predicted - y_val).abs().median()) * 100
    spread = float((y_val - mean).abs().median()) * 100
    print(f"{args.pool} pooling, frames up to {args.until} s: {len(x_train)} training and "
          f"{len(x_val)} held-out frames, {args.steps} steps in {time.time() - start:.0f} s")
    print(f"first-contact height relative to the hand, held out: median error {error:.2f} cm, "
          f"spread {spread:.2f} cm")


if __name__ == "__main__":
    main()
