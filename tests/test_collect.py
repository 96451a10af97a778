"""Collecting teacher episodes (acp_drake.dataset.collect, `python -m acp_drake.collect`): the
recorded streams of real short episodes, failed attempts recorded and skipped, and collections
interrupted by Ctrl-C or a killed worker that leave whole episodes and resume.

Episodes here last well under a second (so the teacher fails them: --keep-failures) with
32 x 32 cameras.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from acp_drake.collect import main as collect_main
from acp_drake.dataset import store
from acp_drake.dataset.collect import CollectParams, collect
from acp_drake.dataset.layout import DEFAULT_CAMERA_FOV_DEG, DEFAULT_CAMERA_MOUNT
from acp_drake.errors import UserError
from acp_drake.machine import machine_record

TINY_CAMERA = {"wipe": "{wipe: {camera: {size: [32, 32]}}}",
               "flip": "{flip: {camera: {size: [32, 32]}}}"}
TIMEOUT_S = 240


def command(out: Path, episodes: int, *extra: str) -> list[str]:
    return [sys.executable, "-m", "acp_drake.collect", "--task", "flip", "--episodes",
            str(episodes), "--out", str(out), "--duration", "0.3", "--keep-failures",
            "--workers", "2", "--scenario_text", TINY_CAMERA["flip"], *extra]


def wait_for(path: Path, process: subprocess.Popen) -> None:
    """Until `path` exists (the collection has committed that episode)."""
    deadline = time.monotonic() + TIMEOUT_S
    while not path.exists():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "collect made no progress"
        time.sleep(0.05)


def assert_whole(out: Path, seeds: list[int]) -> None:
    """The store holds exactly these seeds' episodes, in order, every chunk readable."""
    names = store.list_episodes(out)
    assert [store.check_episode(out, n, deep=True)["seed"] for n in names] == seeds
    assert [store.check_episode(out, n)["collect"]["attempt"] for n in names] == seeds
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]


@pytest.mark.parametrize(("task", "duration"), [("flip", 0.6), ("wipe", 0.4)])
def test_recorded_streams(tmp_path: Path, task: str, duration: float) -> None:
    out = tmp_path / f"{task}.zarr"
    params = CollectParams(task=task, seed=5, duration=duration, scenario_text=TINY_CAMERA[task])
    report = collect(params, out, 1, workers=0, keep_failures=True, progress=False)
    assert report.stored == 1 and report.complete
    episode = store.read_episode(out, "episode_0000")
    a = episode.attrs
    n_arms = 2 if task == "wipe" else 1
    assert (a["task"], a["seed"], a["n_arms"], a["success"]) == (task, 5, n_arms, False)
    assert a["scenario"] == ("train" if task == "wipe" else "train_items")
    assert (a["robot_rate_hz"], a["wrench_rate_hz"], a["camera_fps"]) == (500.0, 1000.0, 10.0)
    assert a["camera_size"] == [32, 32] and a["duration_s"] == pytest.approx(duration)
    assert a["camera_mount"] == list(DEFAULT_CAMERA_MOUNT)
    assert a["camera_fov_deg"] == DEFAULT_CAMERA_FOV_DEG
    assert a["summary"]["sim_time_s"] == pytest.approx(duration)
    assert a["metrics"]["failure"] and "labels" not in a
    assert ("vase" if task == "wipe" else "item") in a["objects"]
    assert a["machine"] == machine_record()  # where it was computed
    assert len(episode.arms) == len(episode.cameras) == n_arms
    for arm in episode.arms:
        n, m = arm.time.size, arm.wrench_time.size
        assert n >= round(duration * 500) and m >= round(duration * 1000)
        np.testing.assert_allclose(arm.time, np.arange(n) * 0.002, atol=1e-12)  # 500 Hz
        np.testing.assert_allclose(arm.wrench_time, np.arange(m) * 0.001, atol=1e-12)  # 1 kHz
        np.testing.assert_allclose(np.linalg.norm(arm.pose[:, 3:], axis=1), 1.0, atol=1e-9)
        assert np.max(np.linalg.norm(arm.command_pose[:, :3] - arm.pose[:, :3], axis=1)) < 0.03
        assert np.ptp(arm.pose[:, :3], axis=0).max() > 1e-4  # the teacher moves the tool
        assert np.abs(arm.hand_wrench).max() > 0.01  # and pushes on the handle
        assert np.all(np.isfinite(arm.wrench)) and np.abs(arm.wrench).max() > 0.0
    for camera in episode.cameras:
        frames = int(np.floor(duration * 10 - 0.01)) + 1
        np.testing.assert_allclose(camera.time, np.arange(frames) * 0.1, atol=1e-12)
        assert camera.rgb.shape == (frames, 32, 32, 3) and camera.rgb.dtype == np.uint8
        assert camera.rgb.std() > 5.0  # rendered scenes, not blank frames


def test_failed_attempts_are_recorded_and_not_redone(tmp_path: Path) -> None:
    out = tmp_path / "flip.zarr"
    params = CollectParams(task="flip", duration=0.2, scenario_text=TINY_CAMERA["flip"])
    first = collect(params, out, 1, workers=0, max_attempts=2, progress=False)
    assert (first.stored, first.attempts, first.complete) == (0, 2, False)
    assert first.failures == {"timeout": 2}
    runs = store.open_store(out)["collection"]["runs"]
    (run,) = runs.values()
    assert sorted(run["failed"]) == ["0", "1"] and run["params"]["task"] == "flip"
    again = collect(params, out, 1, workers=0, max_attempts=3, progress=False)
    assert again.attempts == 1  # only attempt 2 is new
    with pytest.raises(UserError, match="malformed scenario"):
        collect(CollectParams(task="flip", scenario_text="{flip: {bogus: 1}}"), out, 1,
                workers=0)


def test_a_pool_broken_before_submit_is_replaced(tmp_path: Path, monkeypatch) -> None:
    """A worker that dies between two waits breaks the pool at the next submit: the collection
    replaces the pool and runs that attempt again, as when a wait finds the pool broken."""
    from concurrent.futures.process import BrokenProcessPool

    import acp_drake.dataset.collect as collecting

    class BrokenPool:
        def submit(self, *_):
            raise BrokenProcessPool("A child process terminated abruptly")

        def shutdown(self, **_) -> None:
            pass

    made: list = []

    def make_executor(workers: int):
        made.append(BrokenPool() if not made else collecting._InlineExecutor())
        return made[-1]

    monkeypatch.setattr(collecting, "_make_executor", make_executor)
    params = CollectParams(task="flip", duration=0.2, scenario_text=TINY_CAMERA["flip"])
    report = collect(params, tmp_path / "flip.zarr", 1, workers=0, keep_failures=True,
                     progress=False)
    assert len(made) == 2 and (report.stored, report.attempts) == (1, 1)


def worker_pids(parent: int) -> list[int]:
    """The spawned pool workers among `parent`'s children (not the resource tracker)."""
    children = Path(f"/proc/{parent}/task/{parent}/children").read_text().split()
    return [int(pid) for pid in children
            if b"spawn_main" in Path(f"/proc/{pid}/cmdline").read_bytes()]


def test_a_killed_worker_and_ctrl_c_leave_whole_episodes_and_a_rerun_resumes(
        tmp_path: Path) -> None:
    out = tmp_path / "flip.zarr"
    # SIGINT at its default: a shell's background job inherits it ignored, and Python then
    # never raises KeyboardInterrupt (the test would see the collection finish with status 0).
    process = subprocess.Popen(command(out, 6), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    wait_for(out / "episode_0000", process)
    os.kill(worker_pids(process.pid)[0], signal.SIGKILL)  # the pool is replaced, work goes on
    wait_for(out / "episode_0002", process)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=TIMEOUT_S)
    assert process.returncode == 130, stderr
    assert "rerun the same command to resume" in stderr
    kept = store.list_episodes(out)
    assert 3 <= len(kept) < 6
    assert_whole(out, list(range(len(kept))))
    rerun = subprocess.run(command(out, 6), capture_output=True, text=True, timeout=TIMEOUT_S)
    assert rerun.returncode == 0, rerun.stderr
    assert f"stored {6 - len(kept)} episodes (the store has 6)" in rerun.stdout
    assert_whole(out, [0, 1, 2, 3, 4, 5])  # the same episodes as an uninterrupted run


def test_collect_errors_are_one_line_with_status_2(tmp_path: Path, capsys) -> None:
    cases = {
        "missing-folder": (["--out", str(tmp_path / "no" / "x.zarr")], "folder does not exist"),
        "bad-scenario": (["--out", str(tmp_path / "x.zarr"), "--scenario", "juggle"],
                         "unknown flip scenario"),
        "bad-flag": (["--out", str(tmp_path / "x.zarr"), "--workers", "two"], "--workers"),
    }
    for name, (args, message) in cases.items():
        with pytest.raises(SystemExit) as exit_:
            collect_main(["--task", "flip", "--episodes", "1", *args])
        stderr = capsys.readouterr().err
        assert exit_.value.code == 2, (name, stderr)
        assert message in stderr and len(stderr.strip().splitlines()) == 1, (name, stderr)


def test_runs_of_several_scenarios_share_a_store_with_one_camera(tmp_path: Path) -> None:
    """A second run (another scenario and seed) adds its episodes to the store; a run with
    another camera is refused before any work, the store untouched."""
    out = tmp_path / "flip.zarr"
    common = {"task": "flip", "duration": 0.2, "scenario_text": TINY_CAMERA["flip"]}
    collect(CollectParams(**common), out, 1, workers=0, keep_failures=True, progress=False)
    pushes = CollectParams(**common, scenario="push_and_flip", seed=100)
    report = collect(pushes, out, 2, workers=0, keep_failures=True, progress=False)
    assert (report.stored, report.total) == (1, 2)
    names = store.list_episodes(out)
    assert [store.check_episode(out, n)["scenario"] for n in names] == ["train_items",
                                                                         "push_and_flip"]
    assert [store.check_episode(out, n)["seed"] for n in names] == [0, 100]
    wider = CollectParams(task="flip", duration=0.2, seed=200,
                          scenario_text="{flip: {camera: {size: [32, 32], fov_deg: 80}}}")
    with pytest.raises(UserError, match="camera size, field of view"):
        collect(wider, out, 3, workers=0, keep_failures=True, progress=False)
    assert store.list_episodes(out) == names
