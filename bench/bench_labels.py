"""Throughput of the compliance labelling (acp_drake.learning.labels) on one core.

    python bench/bench_labels.py [--samples 2000000] [--wrench-rate 1000] [--pose-rate 500]
                                 [--store-episodes 20]

Labels a synthetic episode (random wrench at the wrench rate, a slowly turning tool at the pose
rate) and prints wrench samples labelled per second (best of the repeats; target >= 1e6).
Then labels a zarr store of `--store-episodes` synthetic 14 s two-arm episodes with
`python -m acp_drake.label`'s code (acp_drake.dataset.labelling.label_store): end to end
(validation, reading, labelling, writing) and the labelling alone.
Set OMP_NUM_THREADS=1 etc. to be sure of one core; numpy's kernels used here are single-threaded.
"""

from __future__ import annotations

import argparse
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from acp_drake.dataset import layout, store
from acp_drake.dataset.labelling import label_store
from acp_drake.dataset.streams import ArmStreams, CameraStreams, Episode
from acp_drake.learning.labels import LabelConfig, centred_moving_average, compute_labels


def make_episode(samples: int, wrench_rate: float, pose_rate: float, seed: int = 0):
    """(pose, pose_time, wrench, wrench_time) of a synthetic episode with `samples` wrenches."""
    rng = np.random.default_rng(seed)
    tw = np.arange(samples) / wrench_rate
    wrench = rng.normal(scale=3.0, size=(samples, 6))
    tp = np.arange(0.0, tw[-1], 1.0 / pose_rate)
    half = 0.5 * 0.3 * np.sin(0.1 * tp)  # turning about a fixed axis
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    quat = np.concatenate([np.cos(half)[:, None], np.sin(half)[:, None] * axis], axis=-1)
    positions = np.stack([0.4 + 0.05 * np.sin(tp), 0.1 * np.cos(tp), 0.2 + 0 * tp], axis=-1)
    return np.concatenate([positions, quat], axis=-1), tp, wrench, tw


def best_time(fn, repeats: int) -> float:
    """Smallest wall time of fn() over `repeats` calls [s]."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def make_store(path: Path, episodes: int, seconds: float, wrench_rate: float,
               pose_rate: float) -> None:
    """A store of synthetic two-arm episodes (tiny camera frames), written as collect does."""
    store.create_store(path, "wipe")
    for index in range(episodes):
        pose, tp, wrench, tw = make_episode(int(seconds * wrench_rate), wrench_rate, pose_rate,
                                            seed=index)
        arms = [ArmStreams(time=tp, pose=pose, command_pose=pose, hand_wrench=0.0 * pose[:, :6],
                           wrench_time=tw, wrench=wrench) for _ in range(2)]
        frames = np.arange(0.0, seconds, 0.1)
        cameras = [CameraStreams(time=frames, rgb=np.zeros((frames.size, 8, 8, 3), np.uint8))
                   for _ in range(2)]
        attrs = dict.fromkeys(layout.EPISODE_ATTRS, 0)
        attrs.update(task="wipe", n_arms=2, camera_fps=10.0, camera_size=[8, 8], metrics={},
                     summary={}, objects={}, success=True)
        store.write_episode(path / ".tmp_bench", Episode(attrs=attrs, arms=arms, cameras=cameras))
        store.commit_episode(path, ".tmp_bench", index)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=2_000_000)
    parser.add_argument("--wrench-rate", type=float, default=1000.0)
    parser.add_argument("--pose-rate", type=float, default=500.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--store-episodes", type=int, default=20)
    args = parser.parse_args()
    pose, tp, wrench, tw = make_episode(args.samples, args.wrench_rate, args.pose_rate)
    print(f"{platform.processor() or platform.machine()}, numpy {np.__version__}: "
          f"{args.samples} wrench samples at {args.wrench_rate:g} Hz, "
          f"{tp.size} poses at {args.pose_rate:g} Hz")
    cases = {
        "moving average only (6 ch)": lambda: centred_moving_average(wrench, tw, 1.0),
        "compute_labels (3-D)": lambda: compute_labels(pose, tp, wrench, tw, LabelConfig()),
        "compute_labels (6-D)": lambda: compute_labels(pose, tp, wrench, tw,
                                                        LabelConfig(six_d=True)),
    }
    for name, fn in cases.items():
        seconds = best_time(fn, args.repeats)
        print(f"  {name:28s} {seconds:7.3f} s  {args.samples / seconds:10.3e} wrench samples/s")
    if args.store_episodes > 0:
        with tempfile.TemporaryDirectory(prefix="bench_labels_") as folder:
            path = Path(folder) / "bench.zarr"
            make_store(path, args.store_episodes, 14.0, args.wrench_rate, args.pose_rate)
            reports = [label_store(path, LabelConfig(), progress=False)
                       for _ in range(args.repeats)]
        best = min(reports, key=lambda r: r.wall_time_s)
        n = best.wrench_samples
        print(f"  label_store, {args.store_episodes} two-arm 14 s episodes in zarr ({n} wrench "
              f"samples): {n / best.wall_time_s:10.3e}/s end to end, "
              f"{n / min(r.compute_time_s for r in reports):10.3e}/s labelling")


if __name__ == "__main__":
    main()
