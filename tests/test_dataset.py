"""The zarr store (acp_drake.dataset.store): lossless round trip, the layout, atomic
writes, and clear errors naming the episode for damaged stores (exit status 2 from the CLI)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import zarr

from acp_drake.dataset import layout, store
from acp_drake.dataset.info import format_info
from acp_drake.dataset.store import EpisodeError
from acp_drake.errors import UserError
from tests.dataset_helpers import make_store, synthetic_episode


@pytest.fixture
def two_episodes(tmp_path: Path):
    rng = np.random.default_rng(0)
    episodes = [synthetic_episode(rng, seed=s, success=s == 0) for s in range(2)]
    return make_store(tmp_path / "data.zarr", episodes), episodes


def test_round_trip_is_lossless(two_episodes) -> None:
    path, episodes = two_episodes
    assert store.list_episodes(path) == ["episode_0000", "episode_0001"]
    for name, written in zip(store.list_episodes(path), episodes, strict=True):
        read = store.read_episode(path, name)
        for a, b in zip(written.arms, read.arms, strict=True):
            for key in (*layout.ROBOT_ARRAYS, *layout.WRENCH_ARRAYS):
                x, y = getattr(a, key), getattr(b, key)
                assert y.dtype == np.float64 and x.shape == y.shape
                np.testing.assert_array_equal(x, y)  # bit for bit
        for a, b in zip(written.cameras, read.cameras, strict=True):
            np.testing.assert_array_equal(a.rgb, b.rgb)
            np.testing.assert_array_equal(a.time, b.time)
        assert read.attrs["metrics"]["remaining"] is None  # NaN is stored as JSON null
        assert read.attrs["seed"] == written.attrs["seed"]
        assert read.attrs["objects"] == written.attrs["objects"]


def test_the_layout_is_plain_zarr(two_episodes) -> None:
    path, episodes = two_episodes
    root = zarr.open_group(path, mode="r")
    assert dict(root.attrs) == {"format": "acp_drake.dataset", "version": 1, "task": "wipe"}
    assert sorted(root.group_keys()) == ["episode_0000", "episode_0001"]
    episode = root["episode_0000"]
    for key in layout.EPISODE_ATTRS:
        assert key in episode.attrs
    n = episodes[0].arms[0].time.size
    m = episodes[0].arms[0].wrench_time.size
    for i in range(2):
        assert episode[f"robot{i}/time"].shape == (n,)
        assert episode[f"robot{i}/pose"].shape == (n, 7)
        assert episode[f"robot{i}/command_pose"].shape == (n, 7)
        assert episode[f"robot{i}/hand_wrench"].shape == (n, 6)
        assert episode[f"robot{i}/wrench_time"].shape == (m,)
        assert episode[f"robot{i}/wrench"].shape == (m, 6)
        rgb = episode[f"camera{i}/rgb"]
        assert rgb.dtype == np.uint8 and rgb.shape[1:] == (6, 8, 3) and rgb.chunks == (1, 6, 8, 3)
        assert rgb.compressors, "images are compressed"
        assert episode[f"robot{i}/wrench"].compressors
        assert episode[f"camera{i}/time"].shape == (rgb.shape[0],)


def test_readers_skip_temporaries_and_a_rewritten_attribute_is_atomic(two_episodes) -> None:
    path, _ = two_episodes
    (path / ".tmp_attempt000003_123").mkdir()  # an interrupted writer's leftovers
    assert store.list_episodes(path) == ["episode_0000", "episode_0001"]
    attrs = store.update_attrs(path / "episode_0001", set_={"note": [1, 2]}, remove=["seed"])
    assert attrs["note"] == [1, 2] and "seed" not in attrs
    assert dict(zarr.open_group(path / "episode_0001", mode="r").attrs)["note"] == [1, 2]
    assert store.remove_temporaries(path) == 1
    assert not any(p.name.startswith(".") for p in path.iterdir())


def test_one_writer_at_a_time(two_episodes) -> None:
    path, _ = two_episodes
    with store.store_lock(path), pytest.raises(UserError, match="another process"), \
            store.store_lock(path):
        pass


def damage(path: Path, how: str) -> str:
    """Damage episode_0001 of the store `how`; returns the text the error must contain."""
    episode = path / "episode_0001"
    if how == "missing-chunk":
        next((episode / "robot1" / "wrench").glob("c.*")).unlink()
        return "robot1/wrench is incomplete"
    if how == "broken-array-metadata":
        (episode / "robot0" / "pose" / "zarr.json").write_text("{not json")
        return "robot0/pose is unreadable"
    if how == "missing-array":
        shutil.rmtree(episode / "camera1")
        return "camera1/rgb is missing"
    if how == "truncated-group":
        text = (episode / "zarr.json").read_text()
        (episode / "zarr.json").write_text(text[: len(text) // 2])
        return "unreadable group"
    if how == "missing-attribute":
        meta = json.loads((episode / "zarr.json").read_text())
        del meta["attributes"]["camera_fps"]
        (episode / "zarr.json").write_text(json.dumps(meta))
        return "attributes camera_fps missing"
    if how == "wrong-shape":
        robot = zarr.open_group(episode / "robot0", mode="r+")
        robot.create_array("pose", data=np.zeros((5, 7)), overwrite=True)
        return "robot0/pose has shape (5, 7)"
    if how == "gap":
        shutil.move(episode, path / "episode_0002")
        return "missing"
    raise ValueError(how)


CASES = ["missing-chunk", "broken-array-metadata", "missing-array", "truncated-group",
         "missing-attribute", "wrong-shape", "gap"]


@pytest.mark.parametrize("how", CASES)
def test_a_damaged_store_names_the_episode(two_episodes, how: str) -> None:
    path, _ = two_episodes
    expected = damage(path, how)
    with pytest.raises(EpisodeError, match="episode_0001") as error:
        format_info(path)
    assert expected in str(error.value)
    assert store.check_episode(path, "episode_0000")["seed"] == 0  # the others stay readable


def test_a_damaged_chunk_is_found_by_check(two_episodes) -> None:
    path, _ = two_episodes
    chunk = next((path / "episode_0001" / "robot0" / "pose").glob("c.*"))
    chunk.write_bytes(b"\x00garbage")
    format_info(path)  # the metadata are whole
    with pytest.raises(EpisodeError, match="episode_0001: robot0/pose is unreadable"):
        format_info(path, deep=True)


def test_info_counts_the_recovery_episodes_by_their_wipes(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    episodes = [synthetic_episode(rng, seed=s) for s in range(3)]
    for episode, reach in zip(episodes, (0.3, 1.0, 0.1), strict=True):
        episode.attrs["objects"]["teacher"] = {"first_stroke_reach": reach}
    episodes[2].attrs["metrics"]["wipes"] = 1
    text = format_info(make_store(tmp_path / "data.zarr", episodes))
    assert "episodes by their wipes: 1 with 1, 2 with 2" in text
    assert "of them with the first stroke cut short: 1 with 1, 1 with 2" in text
    assert "cut short" not in format_info(make_store(tmp_path / "plain.zarr", [
        synthetic_episode(rng, seed=9)]))


def test_info_counts_the_retry_episodes_of_a_flipping_store(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    episodes = [synthetic_episode(rng, seed=s) for s in range(3)]
    for episode, scale in zip(episodes, (0.2, 1.0, 0.05), strict=True):
        episode.attrs["objects"]["teacher"] = {"pivot_force": 5.0, "first_push_scale": scale}
    text = format_info(make_store(tmp_path / "data.zarr", episodes))
    assert "episodes whose first push was too weak to tip the item: 2" in text
    assert "too weak" not in format_info(make_store(tmp_path / "plain.zarr", [
        synthetic_episode(rng, seed=9)]))


def test_info_and_check_commands(two_episodes, tmp_path: Path) -> None:
    path, _ = two_episodes
    ok = subprocess.run([sys.executable, "-m", "acp_drake.dataset", "check", str(path)],
                        capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0, ok.stderr
    assert "episode_0000" in ok.stdout and "episode_0001" in ok.stdout
    assert "total: 2 episodes (1 successful, 0 labelled)" in ok.stdout
    assert "robot 500 Hz, wrench 1000 Hz, camera 10 Hz" in ok.stdout
    assert "episodes by their wipes: 2 with 2" in ok.stdout  # the synthetic episodes' two wipes
    damage(path, "missing-chunk")
    bad = subprocess.run([sys.executable, "-m", "acp_drake.dataset", "info", str(path)],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2
    assert bad.stderr.startswith("error: ") and len(bad.stderr.strip().splitlines()) == 1
    assert "episode_0001" in bad.stderr and "robot1/wrench is incomplete" in bad.stderr
    missing = subprocess.run([sys.executable, "-m", "acp_drake.dataset", "info",
                              str(tmp_path / "nothing.zarr")], capture_output=True, text=True,
                             timeout=120)
    assert missing.returncode == 2 and "no dataset" in missing.stderr


def test_other_folders_are_not_datasets(tmp_path: Path) -> None:
    zarr.open_group(tmp_path / "other.zarr", mode="w").attrs["format"] = "something"
    with pytest.raises(UserError, match="not an acp_drake dataset"):
        store.open_store(tmp_path / "other.zarr")
    store.create_store(tmp_path / "flip.zarr", "flip")
    with pytest.raises(UserError, match="holds 'flip' episodes"):
        store.create_store(tmp_path / "flip.zarr", "wipe")
