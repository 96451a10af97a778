"""The auxiliary contact-height target and loss: the first contact's height above the hand
before that contact, nothing after it, a loss that trains a head in training mode only."""

from __future__ import annotations

import dataclasses as dc

import numpy as np
import pytest
import torch

from acp_drake.errors import UserError
from acp_drake.policy.acp_policy import ACPPolicy
from acp_drake.policy.contact_height import (
    contact_height_targets,
    first_contact,
    first_contact_height,
)
from acp_drake.policy.dataset import load_dataset
from tests.policy_data import make_store, tiny_config
from tests.test_train import make_batch

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def descending_arm(press_from: float | None, spike_at: float = 0.3):
    """An arm going down from 0.2 m to 0.1 m in the first second, a 0.1 s jolt of 5 N at
    `spike_at` (too short for a contact) and a 5 N press from `press_from` on."""
    time = np.arange(0.0, 2.0, 0.002)
    pose = np.zeros((len(time), 7))
    pose[:, 2] = np.interp(time, [0.0, 1.0], [0.2, 0.1])
    pose[:, 3] = 1.0
    tw = np.arange(-1.0, 2.0, 0.001)
    wrench = np.zeros((len(tw), 6))
    wrench[(tw >= spike_at) & (tw < spike_at + 0.1), 2] = 5.0
    if press_from is not None:
        wrench[tw >= press_from, 2] = 5.0
    return time, pose, wrench, -1.0


def test_the_target_is_the_first_contact_s_height_above_the_hand_until_then():
    time, pose, wrench, origin = descending_arm(press_from=0.8)
    assert first_contact(wrench, 1000.0) == 1800  # 0.8 s after the grid's start at -1 s
    contact = first_contact_height(time, pose, wrench, origin, 1000.0)
    height = 0.2 - 0.1 * 0.8
    assert np.isclose(contact[0], 0.8) and np.isclose(contact[1], height, atol=1e-4)
    t = np.array([0.0, 0.4, 0.7, 0.8, 1.5])
    now = np.interp(t, [0.0, 1.0], [0.2, 0.1])
    target, mask = contact_height_targets(contact, t, now)
    assert np.allclose(target, height - now, atol=1e-4)
    assert mask.tolist() == [True, True, True, False, False]


def test_an_episode_without_contact_has_no_target():
    time, pose, wrench, origin = descending_arm(press_from=None)
    assert first_contact(wrench, 1000.0) is None
    assert first_contact_height(time, pose, wrench, origin, 1000.0) is None
    t = np.arange(0, 2, 0.1)
    _, mask = contact_height_targets(None, t, np.interp(t, [0.0, 1.0], [0.2, 0.1]))
    assert not mask.any()


def test_the_dataset_carries_the_target_only_when_asked(tmp_path):
    store = make_store(tmp_path / "d.zarr", task="wipe", episodes=2, duration=2.0)
    plain = tiny_config("acp", "wipe", train=tiny_config().train)
    plain.train.val_fraction = 0.5
    train, _, _ = load_dataset(store, plain, seed=0)
    assert "contact_height" not in train[0] and train.contact_height is None
    config = dc.replace(plain, contact_height_weight=0.1)
    train, _, _ = load_dataset(store, config, seed=0)
    item = train[3]["contact_height"]
    assert item.shape == (2,) and item.dtype == np.float32
    # The synthetic arms press from half-way (1 s) at a constant height: target 0 until then.
    mask = train.contact_height[:, 1]
    assert mask[:10].all() and not mask[11:].any()
    assert np.allclose(train.contact_height[:, 0], 0.0, atol=1e-6)


def test_the_loss_trains_a_head_in_training_mode_only():
    config = tiny_config("acp", "wipe", contact_height_weight=0.5)
    policy = ACPPolicy(config)
    batch, _ = make_batch(config, 4)
    batch["action"] = torch.randn(4, config.horizon, config.action_dim)
    batch["contact_height"] = torch.tensor([[0.03, 1.0], [-0.02, 1.0], [0.0, 0.0], [0.1, 0.0]])

    def loss(mask_off: bool = False) -> torch.Tensor:
        b = dict(batch)
        if mask_off:
            b["contact_height"] = batch["contact_height"] * torch.tensor([1.0, 0.0])
        torch.manual_seed(0)  # the same random crops
        return policy.compute_loss(b, generator=torch.Generator().manual_seed(1))

    policy.train()
    with_target, without = loss(), loss(mask_off=True)
    assert with_target > without
    with_target.backward()
    assert all(p.grad is not None and torch.any(p.grad != 0)
               for p in policy.contact_height_head.parameters())
    policy.eval()
    assert torch.equal(loss(), loss(mask_off=True))
    assert ACPPolicy(tiny_config("acp", "wipe")).contact_height_head is None
    with pytest.raises(UserError, match="contact_height_weight"):
        tiny_config("acp", "wipe", contact_height_weight=-1.0)
