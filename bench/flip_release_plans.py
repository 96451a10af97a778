"""Open-loop check of a flipping ACP late in the push: on held-out demonstration states where
the teacher pushes on for at least 0.4 s and lets go within the horizon, does the policy plan
to push on, or to let go early?

    python bench/flip_release_plans.py policies/flip/acp.pt data/flip_union.zarr
        [--split-seed 0] [--seed 0]

The samples are those of the held-out episodes (the split that `--split-seed`, by default
the checkpoint's training seed, draws on this store; a policy that saw none of the store may
take any seed) whose first 4 labelled waypoints all push (k |virtual - reference| over 1 N)
and whose labelled push ends later in the horizon. Per item kind it prints how many such
samples there are, how many of the policy's plans stop pushing (under 0.5 N implied) within
those first 4 waypoints, when the labels do not, and the median implied force there, planned
and labelled. A policy that lets a wedge go short of its tipping angle in closed loop but
plans on here has learned the push; its let-go comes from states the demonstrations lack.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np
from open_loop_force import implied_force, predicted_actions  # beside this script

from acp_drake.cli import UserErrorParser, exit_on_user_error
from acp_drake.errors import UserError
from acp_drake.policy.checkpoint import load_policy
from acp_drake.policy.dataset import load_dataset, open_store

PUSH_N, LET_GO_N = 1.0, 0.5  # a waypoint pushes above PUSH_N; a plan lets go below LET_GO_N [N]
AHEAD = 4  # the labels push on over this many waypoints (0.4 s at 10 Hz)


def late_push_samples(labelled: np.ndarray) -> np.ndarray:
    """Indices of samples whose labelled implied force (n, horizon) pushes over the first
    AHEAD waypoints and stops pushing later in the horizon."""
    pushing = labelled > PUSH_N
    return np.flatnonzero(pushing[:, :AHEAD].all(axis=1) & ~pushing[:, AHEAD:].all(axis=1))


@exit_on_user_error
def main() -> None:
    parser = UserErrorParser(description=__doc__.split("\n")[0])
    parser.add_argument("checkpoint", help="a flipping acp or acp_conv checkpoint")
    parser.add_argument("store", help="a labelled flipping store (PATH.zarr)")
    parser.add_argument("--split-seed", type=int, default=None,
                        help="the seed whose held-out episodes to use (default: the checkpoint's)")
    parser.add_argument("--seed", type=int, default=0, help="seeds the sampling noise")
    args = parser.parse_args()
    policy = load_policy(args.checkpoint)
    config = policy.config
    if config.task != "flip" or not config.predicts_stiffness:
        raise UserError(f"{args.checkpoint}: a {config.task} {config.variant} policy; this "
                        "bench needs a flipping policy that predicts stiffness")
    split_seed = config.train.seed if args.split_seed is None else args.split_seed
    _, held_out, _ = load_dataset(args.store, config, split_seed)
    root = open_store(args.store, "flip")
    kinds = [root[e.name].attrs["objects"]["item"]["kind"] for e in held_out.episodes]
    encoding = config.virtual_target_encoding
    labelled = implied_force(held_out.actions, 0, encoding)
    indices = late_push_samples(labelled)
    if len(indices) == 0:
        raise UserError(f"{args.store}: no late-push samples in the {len(held_out.episodes)} "
                        "held-out episodes")
    planned = implied_force(predicted_actions(policy, held_out, indices, args.seed), 0, encoding)
    episode_of = held_out.sample_episodes()[indices]
    by_kind: dict[str, list[int]] = defaultdict(list)
    for row, e in enumerate(episode_of):
        by_kind[kinds[e]].append(row)
    print(f"{args.checkpoint} on {len(held_out.episodes)} held-out episodes of {args.store} "
          f"(split seed {split_seed}): {len(indices)} late-push samples")
    print("kind       episodes  samples  let go early  planned N (median, first 4)  labelled N")
    for kind in sorted(by_kind):
        rows = np.array(by_kind[kind])
        early = (planned[rows, :AHEAD] < LET_GO_N).any(axis=1)
        print(f"{kind:<10} {len(set(episode_of[rows])):>8} {len(rows):>8} "
              f"{early.sum():>6} ({100.0 * early.mean():.0f} %) "
              f"{np.median(planned[rows, :AHEAD]):>16.2f} "
              f"{np.median(labelled[indices[rows], :AHEAD]):>18.2f}")


if __name__ == "__main__":
    main()
