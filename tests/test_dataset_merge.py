"""`python -m acp_drake.dataset merge`: the episodes of several stores in a new one, bit for bit
and in order, and a clear refusal of stores that one policy cannot train on."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from acp_drake.dataset import layout, store
from acp_drake.dataset.merge import merge_stores
from acp_drake.errors import UserError
from tests.dataset_helpers import make_store, synthetic_episode

LABELS = {"k_max": 5000.0, "k_min": 200.0, "f_max": 2.0, "code_version": "a"}


def _store(path: Path, seeds: list[int], run: str, *, labels: dict | None = LABELS,
           frame_size: tuple[int, int] = (8, 6), failed: dict | None = None) -> Path:
    """A store of synthetic episodes of collection run `run`, labelled with `labels`."""
    rng = np.random.default_rng(seeds[0])
    make_store(path, [synthetic_episode(rng, seed=s, frame_size=frame_size) for s in seeds])
    for index, _ in enumerate(seeds):
        name = layout.episode_name(index)
        store.update_attrs(path / name, set_={"collect": {"run": run, "attempt": index}})
        if labels is not None:
            arms = store.read_episode(path, name, images=False).arms
            store.write_labels(path, name, [
                {layout.STIFFNESS: np.full(arm.time.size, 200.0),
                 layout.VIRTUAL_TARGET: arm.pose} for arm in arms], labels)
    if failed is not None:
        store.update_attrs(path, set_={layout.COLLECTION_ATTR: {"runs": {run: failed}}})
    return path


def _listing(path: Path) -> dict[str, int]:
    return {str(p.relative_to(path)): p.stat().st_size for p in path.rglob("*") if p.is_file()}


def test_merge_copies_every_episode_in_order(tmp_path: Path) -> None:
    failed = {"failed": {"3": {"seed": 13, "failure": "dropped"}}}
    a = _store(tmp_path / "a.zarr", [10, 11], "run_a", failed=failed)
    b = _store(tmp_path / "b.zarr", [20, 21, 22], "run_b",
               labels={**LABELS, "code_version": "b"})  # another code version, same labels
    before = {p: _listing(p) for p in (a, b)}
    assert merge_stores(tmp_path / "ab.zarr", [a, b], progress=False) == 5
    out = tmp_path / "ab.zarr"
    assert {p: _listing(p) for p in (a, b)} == before  # the inputs are only read
    names = store.list_episodes(out)
    sources = [(a, n) for n in store.list_episodes(a)] + [(b, n) for n in store.list_episodes(b)]
    assert len(names) == len(sources)
    for name, (path, source) in zip(names, sources, strict=True):
        merged, original = store.read_episode(out, name), store.read_episode(path, source)
        assert merged.attrs == original.attrs
        for x, y in zip(merged.arms, original.arms, strict=True):
            np.testing.assert_array_equal(x.wrench, y.wrench)
            np.testing.assert_array_equal(x.pose, y.pose)
        for x, y in zip(merged.cameras, original.cameras, strict=True):
            np.testing.assert_array_equal(x.rgb, y.rgb)
        store.check_episode(out, name, deep=True)
    assert [store.check_episode(out, n)["seed"] for n in names] == [10, 11, 20, 21, 22]
    root = store.open_store(out)
    assert root["task"] == "wipe"
    assert root[layout.COLLECTION_ATTR]["runs"] == {"run_a": failed}  # collect resumes on it
    assert [s["episodes"] for s in root["merged_from"]] == [2, 3]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(layout.TEMP_PREFIX)]


@pytest.mark.parametrize("case, message", [
    ("exists", "exists; merge writes a new store"),
    ("labels", "label both with one config"),
    ("unlabelled", "label both with one config"),
    ("same_run", "collection run run_a, as an earlier store does"),
    ("camera", "was recorded with (arms, camera size"),
    ("twice", "a store is named twice"),
    ("one", "at least two stores"),
])
def test_merge_refuses_what_one_policy_cannot_train_on(tmp_path: Path, case: str,
                                                       message: str) -> None:
    a = _store(tmp_path / "a.zarr", [10, 11], "run_a")
    kwargs = {
        "labels": {"labels": {**LABELS, "f_max": 5.0}}, "unlabelled": {"labels": None},
        "camera": {"frame_size": (10, 6)},
    }.get(case, {})
    b = _store(tmp_path / "b.zarr", [20], "run_a" if case == "same_run" else "run_b", **kwargs)
    out = tmp_path / "ab.zarr"
    if case == "exists":
        out.mkdir()
    inputs = {"twice": [a, a], "one": [a]}.get(case, [a, b])
    with pytest.raises(UserError) as error:
        merge_stores(out, inputs, progress=False)
    assert message in str(error.value)
    assert out.exists() == (case == "exists")  # nothing half-written is left
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(layout.TEMP_PREFIX)]


def test_merge_command(tmp_path: Path) -> None:
    a = _store(tmp_path / "a.zarr", [10], "run_a")
    b = _store(tmp_path / "b.zarr", [20], "run_b")
    command = [sys.executable, "-m", "acp_drake.dataset", "merge", str(tmp_path / "ab.zarr"),
               str(a), str(b)]
    ok = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0, ok.stderr
    assert "2 episodes from 2 stores" in ok.stdout
    again = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert again.returncode == 2
    assert again.stderr.startswith("error: ") and len(again.stderr.strip().splitlines()) == 1
    assert store.list_episodes(tmp_path / "ab.zarr") == ["episode_0000", "episode_0001"]
