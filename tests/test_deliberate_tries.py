"""Deliberate first tries: recognised from the teacher's record, and with
`train.skip_deliberate_tries` their samples before the first try was over are left out of
training (only theirs); an episode that does not record that end is a clear error."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
import zarr

from acp_drake.errors import UserError
from acp_drake.policy.checkpoint import load_checkpoint
from acp_drake.policy.config import TrainConfig
from acp_drake.policy.dataset import load_dataset
from acp_drake.policy.deliberate_tries import is_deliberate_try, recovery_start
from tests.policy_data import TINY_CONFIG, make_store, tiny_config
from tests.test_train import run_train


def test_a_deliberate_try_is_a_short_first_stroke_or_a_weak_first_push():
    assert is_deliberate_try({"first_stroke_reach": 0.3})
    assert is_deliberate_try({"first_push_scale": 0.6})
    assert not is_deliberate_try({"first_stroke_reach": 1.0, "press_force": 5.0})
    assert not is_deliberate_try({})


def test_training_starts_where_the_first_wipe_ended():
    assert recovery_start({"metrics": {"first_wipe_end_s": 2.5}}) == 2.5
    assert recovery_start({"metrics": {"first_wipe_end_s": None}}) == math.inf
    assert recovery_start({"metrics": {"first_retry_s": 3.0}}) == 3.0
    with pytest.raises(UserError, match="first_wipe_end_s"):
        recovery_start({"metrics": {"wipes": 2}}, "store: episode_0001")


def _mark(store, name: str, teacher: dict, metrics: dict) -> None:
    group = zarr.open_group(str(store / name), mode="r+")
    group.attrs.update({"objects": {"teacher": teacher}, "metrics": metrics})


def _times(dataset) -> dict[str, list[float]]:
    out: dict[str, list[float]] = {}
    for i in range(len(dataset)):
        e, t = dataset.sample_origin(i)
        out.setdefault(dataset.episodes[e].name, []).append(t)
    return out


def test_only_the_deliberate_tries_lose_their_samples_before_the_first_wipe_ended(tmp_path):
    store = make_store(tmp_path / "demos.zarr", episodes=4, duration=2.0)
    _mark(store, "episode_0001", {"first_stroke_reach": 0.2}, {"first_wipe_end_s": 1.25})
    _mark(store, "episode_0002", {"first_stroke_reach": 0.2}, {"first_wipe_end_s": None})
    _mark(store, "episode_0003", {"first_stroke_reach": 1.0}, {"first_wipe_end_s": 0.5})
    config = tiny_config(train=TrainConfig(val_fraction=0.3))
    skipping = tiny_config(train=TrainConfig(val_fraction=0.3, skip_deliberate_tries=True))
    every, every_val, _ = load_dataset(store, config, 0)
    kept, kept_val, _ = load_dataset(store, skipping, 0)
    assert [e.name for e in every_val.episodes] == [e.name for e in kept_val.episodes]
    held_out = every_val.episodes[0].name  # held out of both: the same split
    all_t = _times(every) | _times(every_val)
    kept_t = _times(kept) | _times(kept_val)
    assert every.skipped_samples == every_val.skipped_samples == 0
    assert kept.skipped_samples + kept_val.skipped_samples > 0
    assert kept_t["episode_0000"] == all_t["episode_0000"]
    assert kept_t["episode_0003"] == all_t["episode_0003"]  # a full first stroke: all kept
    assert "episode_0002" not in kept_t  # no wipe ended: the whole episode was the short try
    assert kept_t["episode_0001"] == [t for t in all_t["episode_0001"] if t >= 1.25 - 1e-6]
    assert 0 < len(kept_t["episode_0001"]) < len(all_t["episode_0001"])
    assert kept.skipped_samples + kept_val.skipped_samples == (
        len(all_t["episode_0001"]) - len(kept_t["episode_0001"]) + len(all_t["episode_0002"]))
    # The kept samples are the same samples: their actions did not move with the cut.
    whole, cut = (every, kept) if held_out != "episode_0001" else (every_val, kept_val)
    first = [i for i in range(len(whole)) if whole.sample_origin(i)[1] >= 1.25 - 1e-6
             and whole.episodes[whole.sample_origin(i)[0]].name == "episode_0001"]
    again = [i for i in range(len(cut))
             if cut.episodes[cut.sample_origin(i)[0]].name == "episode_0001"]
    assert np.array_equal(whole.actions[first], cut.actions[again])
    assert np.array_equal(whole.pose_features[first], cut.pose_features[again])
    assert np.array_equal(whole[first[0]]["image"], cut[again[0]]["image"])


def test_a_deliberate_try_without_its_recorded_end_is_refused(tmp_path):
    store = make_store(tmp_path / "demos.zarr", episodes=3)
    _mark(store, "episode_0001", {"first_push_scale": 0.5}, {"success": True})
    skipping = tiny_config(train=TrainConfig(skip_deliberate_tries=True))
    with pytest.raises(UserError, match="episode_0001.*first_wipe_end_s or first_retry_s"):
        load_dataset(store, skipping, 0)
    load_dataset(store, tiny_config(), 0)  # without the option nothing is asked of it


def test_training_reports_and_records_the_left_out_samples(tmp_path, capsys, one_torch_thread):
    store = make_store(tmp_path / "demos.zarr", episodes=3)
    _mark(store, "episode_0001", {"first_stroke_reach": 0.2}, {"first_wipe_end_s": 1.25})
    config = tmp_path / "skip.yaml"
    config.write_text(TINY_CONFIG.replace("epochs: 2}", "epochs: 1, skip_deliberate_tries: true}"))
    code, err = run_train(capsys, "--task", "flip", "--data", store, "--variant", "acp",
                          "--out", tmp_path / "run", "--config", config)
    assert code == 0, err
    assert re.search(r"deliberate tries: [1-9]\d* samples of 1 episodes left out", err)
    record = load_checkpoint(tmp_path / "run" / "policy.pt")
    assert record["config"]["train"]["skip_deliberate_tries"] is True
