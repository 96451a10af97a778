"""How much a trained policy's plan depends on what its cameras show, on held-out episodes.

    python bench/image_reliance.py POLICY.pt DATA.zarr [--times 0,0.5,1.0,1.5] [--arm 0]

For the validation episodes of the policy's own training split, at each of `--times` [s] after
an episode's start, samples `--samples` plans from the recorded observation and prints the
median distance between their mean last reference position (arm `--arm`, relative to the
observed pose) and the demonstrated one (the mean, so that the sampling's own spread does not
count); the same with each episode's images swapped for another episode's (same noise); and
the demonstrations' spread about their mean (what a plan that ignores the observation would
score). A policy that reads the scene from its cameras is far below the spread with its own
images and near it with swapped ones. The same for the height in world alone (the actions are
in the observed tool frame, whose axes turn with the hand): where the wiping hand meets the
vase, the mark's height is what the camera must tell it.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from acp_drake.cli import exit_on_user_error
from acp_drake.control.rotations import quat_to_matrix
from acp_drake.policy.checkpoint import load_policy
from acp_drake.policy.dataset import at_or_before, load_dataset


def world_up_in_tool(data, rows: np.ndarray, arm: int) -> np.ndarray:
    """(n, 3): the world's vertical in each sample's observed tool frame (the action frame)."""
    up = []
    for e, k in data._index[rows]:
        stream = data.episodes[e].arms[arm]
        lead = data.episodes[e].arms[0].time
        j = at_or_before(stream.time, np.array([lead[0] + k * data.config.obs_dt]))[0]
        up.append(quat_to_matrix(stream.pose[j, 3:])[2])
    return np.array(up)


@exit_on_user_error
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("policy")
    parser.add_argument("data")
    parser.add_argument("--times", default="0,0.5,1.0,1.5")
    parser.add_argument("--arm", type=int, default=0)
    parser.add_argument("--samples", type=int, default=8)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    policy = load_policy(args.policy)
    config = policy.config
    _, val, _ = load_dataset(args.data, config, config.train.seed)
    dims = slice(args.arm * config.action_dim_per_arm, args.arm * config.action_dim_per_arm + 3)
    keys = [k for k in ("image", "pose", "force") if k in val[0]]
    print(f"{args.policy}: {len(val.episodes)} validation episodes; arm {args.arm}, last "
          f"waypoint ({config.horizon * config.obs_dt:.1f} s ahead); median distances [cm]")
    print("  t [s]  own images  swapped images  spread about the mean   (height alone: own, "
          "swapped, spread)")
    for t in (float(x) for x in args.times.split(",")):
        rows = np.flatnonzero(val._index[:, 1] == round(t / config.obs_dt))
        if len(rows) < 2:
            continue
        batch = {k: torch.from_numpy(np.stack([val[int(i)][k] for i in rows])) for k in keys}
        truth = val.actions[rows, -1, dims]
        up = world_up_in_tool(val, rows, args.arm)
        errors, height_errors = [], []
        for images in (batch["image"], torch.roll(batch["image"], 1, dims=0)):
            generator = torch.Generator().manual_seed(args.seed)
            last = np.mean([policy.sample({**batch, "image": images}, generator=generator)
                            .numpy()[:, -1, dims] for _ in range(args.samples)], axis=0)
            errors.append(np.median(np.linalg.norm(last - truth, axis=1)) * 100)
            height_errors.append(np.median(np.abs(np.sum(up * (last - truth), axis=1))) * 100)
        spread = np.median(np.linalg.norm(truth - truth.mean(0), axis=1)) * 100
        height = np.sum(up * truth, axis=1)
        height_spread = np.median(np.abs(height - height.mean())) * 100
        print(f"  {t:5.1f}  {errors[0]:10.2f}  {errors[1]:14.2f}  {spread:21.2f}   "
              f"({height_errors[0]:.2f}, {height_errors[1]:.2f}, {height_spread:.2f})")


if __name__ == "__main__":
    main()
