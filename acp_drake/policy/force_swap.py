"""Force-swap augmentation: in training, a share of the samples see the force input of a sample
out of contact in place of their own, their labels kept.

ACP's labels put the virtual target F / k ahead of the pose, F being the force measured then,
and the policy sees that force: a plan made after the finger has lost contact reads no force
and plans no push, so the finger never presses again (README, "Item flipping"). With some
samples' force swapped for a free-space one, the policy has to learn the push from its images
and poses as well. `free_space_bank` picks the free-space inputs once; `swap_forces` acts on
each training batch, on the samples that `train.force_swap_after_contact_s` allows (the
dataset's `force_swap_ok`).
"""

from __future__ import annotations

import numpy as np
import torch

from acp_drake.errors import UserError
from acp_drake.policy.features import force_input

FREE_SPACE_N = 0.5  # a window whose force components all stay below this [N] is out of contact


def is_free_space(window: np.ndarray, max_newton: float = FREE_SPACE_N) -> bool:
    """Whether raw wrench windows (..., samples, 6) stay below `max_newton` in every force
    component (the first three), on every arm."""
    return bool(np.abs(np.asarray(window)[..., :3]).max() < max_newton)


def free_space_bank(dataset, max_samples: int, seed: int,
                    max_newton: float = FREE_SPACE_N) -> torch.Tensor:
    """Force inputs (n, ...) of up to `max_samples` random samples of an ACPDataset whose every
    arm's wrench window is free space (`is_free_space`); a UserError if there are none."""
    free = [i for i in range(len(dataset)) if is_free_space(dataset.raw_force(i), max_newton)]
    if not free:
        raise UserError(f"train.force_swap_prob: no training sample stays below {max_newton} N, "
                        "so there is no free-space force to swap in")
    rng = np.random.default_rng(seed)
    picks = rng.choice(free, size=min(max_samples, len(free)), replace=False)
    return torch.from_numpy(np.stack([force_input(dataset.raw_force(int(i)), dataset.config)
                                      for i in np.sort(picks)]))


def swap_forces(force: torch.Tensor, bank: torch.Tensor, prob: float,
                generator: torch.Generator, eligible: torch.Tensor | None = None,
                ) -> torch.Tensor:
    """`force` (batch, ...) with each row replaced, with probability `prob`, by a random row of
    `bank` (n, ...), among the rows that `eligible` (batch,) allows (all if None); the draws
    come from `generator` (on the CPU), so a seeded run repeats."""
    n = force.shape[0]
    swap = torch.rand(n, generator=generator) < prob
    if eligible is not None:
        swap &= eligible.to(torch.bool).cpu()
    picks = torch.randint(len(bank), (n,), generator=generator)
    mask = swap.view(n, *([1] * (force.dim() - 1))).to(force.device)
    return torch.where(mask, bank[picks].to(force), force)
