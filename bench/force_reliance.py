"""How much a trained ACP policy's push rests on the force it reads: its plans on held-out
samples in compliant contact, with their own force input and with that of a sample out of
contact.

    python bench/force_reliance.py policies/flip/acp.pt data/flip_hold.zarr [--arm 0]
        [--samples 64] [--seed 0]

The samples are those of the held-out episodes whose first `execute_steps` waypoints are all
labelled compliant (k below 400 N/m) and pushing (over 1 N implied). For each it prints the
median over those waypoints of the implied force k |virtual - reference|, of |virtual -
reference| and of k: labelled, planned from the sample's own force, and planned with its force
input swapped for that of a random held-out sample out of contact (every force component
below 0.5 N, acp_drake.policy.force_swap), images and poses unchanged. A policy whose push
comes from what it sees plans the push either way; one that reads it off the force plans none
once contact is lost.
"""

from __future__ import annotations

import numpy as np
import torch
from open_loop_force import implied_force, offset, predicted_actions  # beside this script

from acp_drake.cli import UserErrorParser, exit_on_user_error
from acp_drake.errors import UserError
from acp_drake.policy.checkpoint import load_policy
from acp_drake.policy.dataset import load_dataset
from acp_drake.policy.force_swap import free_space_bank

SOFT_K, PUSH_N = 400.0, 1.0  # a waypoint labelled below SOFT_K [N/m] and above PUSH_N pushes


class _SwappedForce(torch.utils.data.Dataset):
    """`dataset`'s items with the force input of item i replaced by `forces[i % len(forces)]`."""

    def __init__(self, dataset, forces: torch.Tensor) -> None:
        self.dataset, self.forces = dataset, forces.numpy()

    def __len__(self) -> int:
        return len(self.dataset)

    def __getitem__(self, i: int) -> dict:
        return dict(self.dataset[i], force=self.forces[i % len(self.forces)])


def _medians(actions: np.ndarray, arm: int, encoding: str, steps: int) -> str:
    force = np.median(implied_force(actions, arm, encoding)[:, :steps])
    ahead = np.median(offset(actions, arm, encoding)[:, :steps]) * 1000.0
    k = np.median(actions[:, :steps, 19 * arm + 18])
    return f"{force:.2f} N, {ahead:.1f} mm ahead at {k:.0f} N/m"


@exit_on_user_error
def main() -> None:
    parser = UserErrorParser(description=__doc__.split("\n")[0])
    parser.add_argument("checkpoint", help="an acp or acp_conv checkpoint")
    parser.add_argument("store", help="the dataset it was trained on (PATH.zarr)")
    parser.add_argument("--arm", type=int, default=0)
    parser.add_argument("--samples", type=int, default=64)
    parser.add_argument("--seed", type=int, default=0, help="seeds the picks and the noise")
    args = parser.parse_args()
    policy = load_policy(args.checkpoint)
    config = policy.config
    if not config.predicts_stiffness:
        raise UserError(f"{args.checkpoint} is a {config.variant} policy: it predicts no "
                        "stiffness")
    if config.force_encoder == "fft_conv":
        raise UserError(f"{args.checkpoint} reads force through fft_conv, whose second input "
                        "this bench does not swap")
    if not 0 <= args.arm < config.n_arms:
        raise UserError(f"--arm must be in [0, {config.n_arms - 1}]")
    _, held_out, _ = load_dataset(args.store, config, config.train.seed)
    encoding, steps = config.virtual_target_encoding, config.execute_steps
    labelled = implied_force(held_out.actions, args.arm, encoding)[:, :steps]
    k = held_out.actions[:, :steps, 19 * args.arm + 18]
    pushing = np.flatnonzero((k.max(axis=1) < SOFT_K) & (labelled.min(axis=1) > PUSH_N))
    if len(pushing) == 0:
        raise UserError(f"{args.store}: no held-out sample pushes compliantly")
    rng = np.random.default_rng(args.seed)
    picks = np.sort(rng.choice(pushing, size=min(args.samples, len(pushing)), replace=False))
    free = free_space_bank(held_out, len(picks), args.seed)
    own = predicted_actions(policy, held_out, picks, args.seed)
    swapped = predicted_actions(policy, _SwappedForce(held_out, free), picks, args.seed)
    print(f"{len(picks)} held-out samples pushing compliantly (of {len(pushing)}), arm "
          f"{args.arm}, the first {steps} waypoints:")
    rows = (("labelled", held_out.actions[picks]), ("planned, own force", own),
            ("planned, out-of-contact force", swapped))
    for name, actions in rows:
        print(f"  {name + ':':31s}{_medians(actions, args.arm, encoding, steps)}")


if __name__ == "__main__":
    main()
