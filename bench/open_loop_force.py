"""Open-loop check of a trained ACP policy on its own dataset: the force that its predicted
stiffness and virtual target imply at the onset of contact, against the labels'.

    python bench/open_loop_force.py policies/wipe/acp.pt data/wipe.zarr [--arm 1] [--samples 64]

With stiffness k along the compliant direction, the controller pushes about
k |virtual - reference| at the reference pose (REFERENCE.md section 2); the labels make that the
measured force. The samples are those whose horizon starts out of contact (under 1 N implied)
and reaches contact (over 2 N): the transition where a wrongly paired k and virtual target
trip the force limit. Prints the largest implied force over each sample's horizon, labelled and
predicted, for the training and the held-out episodes. It also prints where the force comes
from: on the waypoints labelled stiff (k > 4000 N/m, where the label's virtual target lies a
fraction of a millimetre from the reference), the predicted distance between the two.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from acp_drake.policy.actions import decode_actions
from acp_drake.policy.checkpoint import load_policy
from acp_drake.policy.dataset import load_dataset

STIFF = 4000.0  # a waypoint labelled above this stiffness [N/m] is "stiff"
IDENTITY = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])


def _decoded(actions: np.ndarray, arm: int, encoding: str) -> dict[str, np.ndarray]:
    """One arm's ACP actions (..., H, 19 arms) decoded from an identity observed pose: the
    distance between reference and virtual target does not depend on the frame."""
    a = actions[..., 19 * arm:19 * (arm + 1)].astype(float)
    return decode_actions(a, np.broadcast_to(IDENTITY, a.shape[:-2] + (7,)), encoding=encoding)


def offset(actions: np.ndarray, arm: int, encoding: str) -> np.ndarray:
    """|virtual - reference| [m] per waypoint of one arm's ACP actions, whose virtual target is
    encoded by `encoding`."""
    d = _decoded(actions, arm, encoding)
    return np.linalg.norm(d["virtual_target"][..., :3] - d["reference_pose"][..., :3], axis=-1)


def implied_force(actions: np.ndarray, arm: int, encoding: str) -> np.ndarray:
    """k |virtual - reference| [N] per waypoint of one arm's ACP actions."""
    d = _decoded(actions, arm, encoding)
    return d["stiffness"] * np.linalg.norm(d["virtual_target"][..., :3]
                                           - d["reference_pose"][..., :3], axis=-1)


def contact_onsets(dataset, arm: int, limit: int) -> np.ndarray:
    """Indices of the first `limit` samples whose labelled horizon goes into contact."""
    labelled = implied_force(dataset.actions, arm, dataset.config.virtual_target_encoding)
    return np.flatnonzero((labelled[:, 0] < 1.0) & (labelled.max(axis=1) > 2.0))[:limit]


def predicted_actions(policy, dataset, indices: np.ndarray, seed: int) -> np.ndarray:
    """The policy's actions for the dataset items `indices`, sampled in batches of 16."""
    generator = torch.Generator().manual_seed(seed)
    out = []
    for start in range(0, len(indices), 16):
        items = [dataset[int(i)] for i in indices[start:start + 16]]
        batch = {key: torch.from_numpy(np.stack([np.asarray(item[key]) for item in items]))
                 for key in items[0] if key != "action"}
        with torch.no_grad():
            out.append(policy.sample(batch, generator=generator).numpy())
    return np.concatenate(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("checkpoint", help="an acp or acp_conv checkpoint")
    parser.add_argument("store", help="the dataset it was trained on (PATH.zarr)")
    parser.add_argument("--arm", type=int, default=1, help="which arm (wipe: 1 holds the vase)")
    parser.add_argument("--samples", type=int, default=64, help="samples per split")
    parser.add_argument("--seed", type=int, default=0, help="seeds the sampling noise")
    args = parser.parse_args()
    policy = load_policy(args.checkpoint)
    if not policy.config.predicts_stiffness:
        parser.error(f"{args.checkpoint} is a {policy.config.variant} policy: it predicts no "
                     "stiffness")
    if not 0 <= args.arm < policy.config.n_arms:
        parser.error(f"--arm must be in [0, {policy.config.n_arms - 1}]")
    train, val, _ = load_dataset(args.store, policy.config, policy.config.train.seed)
    encoding = policy.config.virtual_target_encoding
    for name, dataset in (("training", train), ("held-out", val)):
        indices = contact_onsets(dataset, args.arm, args.samples)
        if len(indices) == 0:
            print(f"{name}: no contact-onset samples")
            continue
        label_actions = dataset.actions[indices]
        pred_actions = predicted_actions(policy, dataset, indices, args.seed)
        labelled = implied_force(label_actions, args.arm, encoding).max(axis=1)
        predicted = implied_force(pred_actions, args.arm, encoding).max(axis=1)
        stiff = label_actions[..., 19 * args.arm + 18] > STIFF
        stiff_offset = offset(pred_actions, args.arm, encoding)[stiff] * 1000.0
        stiff_label = offset(label_actions, args.arm, encoding)[stiff] * 1000.0
        print(f"{name} ({encoding} encoding): {len(indices)} contact-onset samples of arm "
              f"{args.arm}; largest implied "
              f"force over the horizon: labelled median {np.median(labelled):.1f} N "
              f"(max {labelled.max():.1f}), predicted median {np.median(predicted):.1f} N "
              f"(90th percentile {np.percentile(predicted, 90):.1f}, max {predicted.max():.1f}); "
              f"ratio of medians {np.median(predicted) / np.median(labelled):.2f}")
        if stiff.any():
            print(f"  {stiff.sum()} waypoints labelled stiff: predicted |virtual - reference| "
                  f"median {np.median(stiff_offset):.2f} mm (90th percentile "
                  f"{np.percentile(stiff_offset, 90):.2f}), labelled median "
                  f"{np.median(stiff_label):.2f} mm (max {stiff_label.max():.2f})")


if __name__ == "__main__":
    main()
