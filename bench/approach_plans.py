"""Open-loop check of a wiping policy's way in: on its held-out demonstrations, just before the
wiping sponge first touches the vase, does the policy plan the hand in towards the vase as the
teacher did?

    python bench/approach_plans.py policies/wipe/acp.pt data/wipe.zarr [--before 0.2 0.7]
        [--inward 0.01] [--split held-out|training|both] [--seed 0]

A sample is an observation stamped between 0.7 and 0.2 s (`--before`) before the wiping arm's
first touch: the first 50 ms in which its wrist sensor reads above 1 N throughout (the hand's
own accelerations read as shorter spikes; the labels, filtered over a window, fall earlier).
For each, the tool centre's horizontal distance from the vase's axis (as the vase stood at the
start) now and its least over the 16 planned waypoints: a plan goes in when that least
distance is `--inward` (1 cm) or more below the present one. Prints,
per episode and in all, the share of samples whose plan goes in, the policy's (sampled with
the checkpoint's own DDIM steps) beside the teacher's (the demonstration's own future poses),
and the median planned change of distance. A policy that plans the way in here but stalls
in closed loop fails on states the demonstrations do not show.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from acp_drake.cli import exit_on_user_error
from acp_drake.errors import UserError
from acp_drake.policy.actions import decode_actions
from acp_drake.policy.checkpoint import load_policy
from acp_drake.policy.dataset import load_dataset, open_store

WIPING_ARM = 0
ON_FORCE, MIN_TOUCH_S = 1.0, 0.05  # [N], [s]: a touch is a wrist force above 1 N for 50 ms


def first_touch(force: np.ndarray, times: np.ndarray, on_force: float = ON_FORCE,
                min_s: float = MIN_TOUCH_S) -> float | None:
    """Start [s] of the first stretch of at least `min_s` in which the force magnitude (N,)
    stays above `on_force` (the hand's own accelerations read as shorter spikes); None if none."""
    above = np.concatenate([[False], force > on_force, [False]])
    edges = np.flatnonzero(np.diff(above.astype(int)))
    for start, end in zip(edges[::2], edges[1::2], strict=True):
        if times[end - 1] - times[start] >= min_s:
            return float(times[start])
    return None


def radial(positions: np.ndarray, axis_xy: np.ndarray) -> np.ndarray:
    """Horizontal distance [m] of positions (..., 3) from a vertical axis through axis_xy."""
    return np.linalg.norm(positions[..., :2] - axis_xy, axis=-1)


def approach_samples(dataset, store, before: tuple[float, float]
                     ) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Per episode with a touch: (name, its sample indices in the window, the vase axis xy)."""
    rate = dataset.config.spectrogram.sample_rate
    origins = np.array([dataset.sample_origin(i) for i in range(len(dataset))])
    out = []
    for e, episode in enumerate(dataset.episodes):
        arm = episode.arms[WIPING_ARM]
        grid = arm.wrench_origin + np.arange(len(arm.wrench)) / rate
        touch = first_touch(np.linalg.norm(arm.wrench[:, :3], axis=-1), grid)
        if touch is None:
            continue
        mine = origins[:, 0] == e
        lead = touch - origins[:, 1]
        picks = np.flatnonzero(mine & (lead >= before[0] - 1e-9) & (lead <= before[1] + 1e-9))
        vase = store[episode.name].attrs["objects"]["vase"]["pose"]
        if len(picks):
            out.append((episode.name, picks, np.asarray(vase[:2], dtype=float)))
    return out


def planned_change(actions: np.ndarray, observed: np.ndarray, axis_xy: np.ndarray,
                   encoding: str) -> np.ndarray:
    """Least planned distance from the axis minus the present one [m], per sample."""
    a = actions[..., 19 * WIPING_ARM:19 * (WIPING_ARM + 1)].astype(float)
    reference = decode_actions(a, observed, encoding=encoding)["reference_pose"]
    return radial(reference[..., :3], axis_xy).min(axis=-1) - radial(observed[..., :3], axis_xy)


def sampled(policy, dataset, indices: np.ndarray, generator: torch.Generator) -> np.ndarray:
    """The policy's actions (n, H, D) for the dataset items `indices`, in batches of 16."""
    out = []
    for start in range(0, len(indices), 16):
        items = [dataset[int(i)] for i in indices[start:start + 16]]
        batch = {key: torch.from_numpy(np.stack([np.asarray(item[key]) for item in items]))
                 for key in items[0] if key != "action"}
        with torch.no_grad():
            out.append(policy.sample(batch, generator=generator).numpy())
    return np.concatenate(out)


def report(name: str, policy, dataset, store, args) -> None:
    """Print the way-in shares of one split."""
    encoding = policy.config.virtual_target_encoding
    generator = torch.Generator().manual_seed(args.seed)
    episodes = approach_samples(dataset, store, tuple(args.before))
    if not episodes:
        print(f"{name}: no episode whose wiping sponge touches the vase")
        return
    total_policy, total_teacher, n = 0, 0, 0
    changes_policy, changes_teacher = [], []
    print(f"{name}: {len(episodes)} episodes, samples {args.before[1]:.1f}-"
          f"{args.before[0]:.1f} s before the first touch")
    for episode_name, picks, axis in episodes:
        e = dataset.sample_origin(int(picks[0]))[0]
        arm = dataset.episodes[e].arms[WIPING_ARM]
        times = np.array([dataset.sample_origin(int(i))[1] for i in picks])
        observed = arm.pose[np.clip(np.searchsorted(arm.time, times + 1e-6) - 1, 0, None)]
        teacher = planned_change(dataset.actions[picks], observed, axis, encoding)
        predicted = planned_change(sampled(policy, dataset, picks, generator), observed, axis,
                                   encoding)
        went_policy = int((predicted <= -args.inward).sum())
        went_teacher = int((teacher <= -args.inward).sum())
        total_policy, total_teacher, n = total_policy + went_policy, total_teacher + went_teacher, \
            n + len(picks)
        changes_policy.append(predicted)
        changes_teacher.append(teacher)
        now = radial(observed[:, :3], axis) * 100
        print(f"  {episode_name}: {len(picks)} samples, {now.min():.1f}-{now.max():.1f} cm "
              f"from the axis; in by "
              f"{args.inward*100:.0f} cm or more: policy {went_policy}, teacher {went_teacher}; "
              f"median change policy {np.median(predicted)*100:+.1f} cm, teacher "
              f"{np.median(teacher)*100:+.1f} cm")
    cp, ct = np.concatenate(changes_policy), np.concatenate(changes_teacher)
    print(f"{name} overall: {n} samples; plan goes in by {args.inward*100:.0f} cm or more: "
          f"policy {total_policy / n:.0%}, teacher {total_teacher / n:.0%}; median planned "
          f"change of distance: policy {np.median(cp)*100:+.1f} cm, teacher "
          f"{np.median(ct)*100:+.1f} cm")


@exit_on_user_error
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("checkpoint", help="a wiping acp or acp_conv checkpoint")
    parser.add_argument("store", help="a labelled wiping store (PATH.zarr)")
    parser.add_argument("--before", type=float, nargs=2, default=[0.2, 0.7],
                        metavar=("NEAR", "FAR"), help="window before the first touch [s]")
    parser.add_argument("--inward", type=float, default=0.01,
                        help="planned move towards the axis that counts as going in [m]")
    parser.add_argument("--split", choices=("held-out", "training", "both"), default="held-out")
    parser.add_argument("--seed", type=int, default=0, help="seeds the sampling noise")
    args = parser.parse_args()
    if not 0.0 <= args.before[0] < args.before[1]:
        raise UserError(f"--before {args.before[0]} {args.before[1]}: expected 0 <= NEAR < FAR")
    policy = load_policy(args.checkpoint)
    if policy.config.task != "wipe" or not policy.config.predicts_stiffness:
        raise UserError(f"{args.checkpoint} is a {policy.config.task} "
                        f"{policy.config.variant} policy: expected a wiping acp or acp_conv")
    train, val, _ = load_dataset(args.store, policy.config, policy.config.train.seed)
    store = open_store(args.store, "wipe")
    splits = {"held-out": [("held-out", val)], "training": [("training", train)],
              "both": [("held-out", val), ("training", train)]}[args.split]
    for name, dataset in splits:
        report(name, policy, dataset, store, args)


if __name__ == "__main__":
    main()
