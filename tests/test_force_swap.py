"""The force-swap augmentation: swaps about the share asked for, only where allowed, swaps in
free-space force inputs only, waits the delay after the first contact, repeats with its seed,
and reaches training through `train.force_swap_prob`."""

from __future__ import annotations

import dataclasses as dc

import numpy as np
import pytest
import torch

from acp_drake.errors import UserError
from acp_drake.policy.checkpoint import load_checkpoint
from acp_drake.policy.config import TrainConfig
from acp_drake.policy.dataset import load_dataset
from acp_drake.policy.features import force_input
from acp_drake.policy.force_swap import (
    free_space_bank,
    is_free_space,
    swap_forces,
)
from tests.policy_data import TINY_CONFIG, make_store, tiny_config
from tests.test_train import run_train

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_swap_forces_replaces_about_the_share_asked_for_with_bank_rows():
    force = torch.zeros(4000, 2, 3)
    bank = torch.arange(1, 11, dtype=torch.float32)[:, None, None].expand(10, 2, 3).clone()
    out = swap_forces(force, bank, 0.25, torch.Generator().manual_seed(0))
    swapped = out.flatten(1).abs().sum(dim=1) > 0
    assert 0.22 < swapped.float().mean() < 0.28
    rows = out[swapped]
    assert torch.all(rows == rows[:, :1, :1])  # a whole bank row, not a mix
    assert set(rows[:, 0, 0].tolist()) <= set(range(1, 11))
    again = swap_forces(force, bank, 0.25, torch.Generator().manual_seed(0))
    assert torch.equal(out, again)
    assert torch.equal(swap_forces(force, bank, 0.0, torch.Generator()), force)


def test_the_bank_holds_free_space_force_inputs_only(tmp_path):
    store = make_store(tmp_path / "demos.zarr", episodes=3)  # presses 2-8 N in the second half
    config = tiny_config()
    train, _, _ = load_dataset(store, config, 0)
    free = [i for i in range(len(train)) if is_free_space(train.raw_force(i))]
    assert 0 < len(free) < len(train)
    bank = free_space_bank(train, 1000, seed=0).numpy()
    assert len(bank) == len(free)
    inputs = {force_input(train.raw_force(i), config).tobytes() for i in free}
    assert all(row.tobytes() in inputs for row in bank)
    pressed = [i for i in range(len(train)) if np.abs(train.raw_force(i)[..., 2]).max() > 1.5]
    assert pressed and not any(force_input(train.raw_force(i), config).tobytes()
                               in {row.tobytes() for row in bank} for i in pressed)
    assert len(free_space_bank(train, 3, seed=0)) == 3
    with pytest.raises(UserError, match="free-space"):
        free_space_bank(train, 10, seed=0, max_newton=0.0)


def test_only_eligible_rows_are_swapped():
    force = torch.zeros(1000, 3)
    bank = torch.ones(5, 3)
    eligible = torch.arange(1000) % 2 == 0
    out = swap_forces(force, bank, 0.9, torch.Generator().manual_seed(1), eligible)
    swapped = out.sum(dim=1) > 0
    assert not swapped[~eligible].any() and swapped[eligible].float().mean() > 0.8


def test_samples_become_swappable_a_delay_after_the_first_contact(tmp_path):
    store = make_store(tmp_path / "demos.zarr", episodes=2)  # presses from t = 1 s of 2 s
    config = tiny_config(train=TrainConfig(force_swap_prob=0.5, force_swap_after_contact_s=0.5))
    train, _, _ = load_dataset(store, config, 0)
    t = np.array([train.sample_origin(i)[1] for i in range(len(train))])
    ok = np.array([train[i]["force_swap_ok"] for i in range(len(train))])
    assert np.allclose(train.since_contact, t - 1.0, atol=0.01)
    assert ok.tolist() == (train.since_contact >= 0.5).tolist()
    assert ok[t > 1.55].all() and not ok[t < 1.45].any() and ok.any() and not ok.all()
    anytime = dc.replace(config, train=TrainConfig(force_swap_prob=0.5))
    assert all(load_dataset(store, anytime, 0)[0][i]["force_swap_ok"] for i in range(len(train)))
    assert "force_swap_ok" not in load_dataset(store, tiny_config(), 0)[0][0]


def test_the_config_checks_the_share():
    for bad in (-0.1, 1.0):
        with pytest.raises(UserError, match="force_swap_prob"):
            dc.replace(tiny_config(), train=TrainConfig(force_swap_prob=bad)).validate()


def test_training_with_swaps_repeats_and_differs_from_training_without(tmp_path, capsys):
    store = make_store(tmp_path / "demos.zarr", episodes=3)
    histories = {}
    for name, prob in (("a", 0.5), ("b", 0.5), ("none", 0.0)):
        config = tmp_path / f"{name}.yaml"
        config.write_text(TINY_CONFIG.replace("epochs: 2}",
                                              f"epochs: 1, force_swap_prob: {prob}}}"))
        code, err = run_train(capsys, "--task", "flip", "--data", store, "--variant", "acp",
                              "--out", tmp_path / name, "--config", config)
        assert code == 0, err
        assert ("force swap: 50%" in err) == (prob > 0)
        record = load_checkpoint(tmp_path / name / "policy.pt")
        assert record["config"]["train"]["force_swap_prob"] == prob
        histories[name] = record["history"]["train_loss"]
    assert histories["a"] == histories["b"]
    assert histories["a"] != histories["none"]
