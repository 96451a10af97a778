"""Synthetic episodes and stores for the dataset tests (no simulation)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from acp_drake.control.rotations import matrix_to_quat
from acp_drake.dataset import store
from acp_drake.dataset.streams import ArmStreams, CameraStreams, Episode


def synthetic_episode(rng: np.random.Generator, *, duration: float = 2.0, n_arms: int = 2,
                      R_WT: np.ndarray | None = None,
                      wrench: Callable[[np.ndarray], np.ndarray] | None = None,
                      frame_size: tuple[int, int] = (8, 6), seed: int = 0,
                      success: bool = True) -> Episode:
    """An episode with the layout's rates (500 Hz poses, 1 kHz wrench, 10 Hz frames): each arm
    holds the tool orientation R_WT on a slow path; the tool-frame wrench is `wrench(t)`
    (M, 6) (default: random)."""
    R = np.eye(3) if R_WT is None else R_WT
    q = matrix_to_quat(R)
    tp = np.arange(0.0, duration, 0.002)
    tw = np.arange(0.0, duration, 0.001)
    arms = []
    for i in range(n_arms):
        p = np.stack([0.4 + 0.02 * tp, -0.1 * np.sin(tp) + 0.3 * i, 0.2 + 0.0 * tp], axis=-1)
        pose = np.concatenate([p, np.tile(q, (tp.size, 1))], axis=-1)
        w = rng.normal(size=(tw.size, 6)) if wrench is None else wrench(tw)
        arms.append(ArmStreams(time=tp, pose=pose, command_pose=pose + 1e-4,
                               hand_wrench=rng.normal(size=(tp.size, 6)), wrench_time=tw,
                               wrench=np.asarray(w, dtype=float)))
    frames = np.arange(0.0, duration, 0.1)
    width, height = frame_size
    cameras = [CameraStreams(time=frames, rgb=rng.integers(0, 256, (frames.size, height, width,
                                                                      3), dtype=np.uint8))
               for _ in range(n_arms)]
    attrs = {
        "task": "wipe", "scenario": "train", "seed": seed, "success": success,
        "metrics": {"success": success, "failure": None if success else "mark_left",
                    "wipes": 2, "remaining": float("nan")},
        "summary": {"task": "wipe", "peak_force_N": 3.5}, "n_arms": n_arms,
        "duration_s": duration, "robot_rate_hz": 500.0, "wrench_rate_hz": 1000.0,
        "camera_fps": 10.0, "camera_size": [width, height],
        "objects": {"vase": {"height": 0.2, "pose": [0.5, 0, 0, 1, 0, 0, 0]}},
        "code_version": "test", "arm_names": [f"arm{i}" for i in range(n_arms)],
    }
    return Episode(attrs=attrs, arms=arms, cameras=cameras)


def make_store(path: Path, episodes: list[Episode], task: str = "wipe") -> Path:
    """A store holding `episodes`, written the way collect writes them."""
    store.create_store(path, task)
    for index, episode in enumerate(episodes):
        temp = f".tmp_test_{index}"
        store.write_episode(path / temp, episode)
        store.commit_episode(path, temp, index)
    return path
