"""Demonstrations per hour of `collect`, per task, and labelling throughput on what it stored.

    python bench/bench_collect.py [--tasks wipe,flip] [--episodes 2] [--workers 2]

Collects up to `--episodes` successful teacher demonstrations of each task (at most
`--max_attempts` attempts; full default durations: wipe 14 s, flip 10 s; the default 96 x 96
cameras) into a temporary store with `--workers` processes, then labels the store.
Prints, per task: wall time, attempts and failures; demonstrations per hour (successful
episodes stored per wall hour, start-up included) and attempts per hour; the real-time factor
per worker; the store's size per episode; the labelling throughput (end to end through zarr,
and the computation alone).
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
from pathlib import Path

from acp_drake.dataset import store
from acp_drake.dataset.collect import CollectParams, collect
from acp_drake.dataset.labelling import label_store
from acp_drake.learning.labels import LabelConfig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default="wipe,flip")
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max_attempts", type=int, default=None,
                        help="attempts per task at most (default: 3 x episodes)")
    args = parser.parse_args()
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"{args.workers} workers, {args.episodes} successful episodes per task")
    for task in args.tasks.split(","):
        with tempfile.TemporaryDirectory(prefix="bench_collect_") as folder:
            out = Path(folder) / f"{task}.zarr"
            report = collect(CollectParams(task=task, seed=args.seed), out, args.episodes,
                             workers=args.workers, progress=False,
                             max_attempts=args.max_attempts or 3 * args.episodes)
            hours = report.wall_time_s / 3600.0
            rtf = report.sim_time_s / report.attempt_wall_s if report.attempt_wall_s else 0.0
            size = store.disk_bytes(out) / max(report.total, 1)
            print(f"{task}: {report.wall_time_s:.0f} s wall, {report.attempts} attempts "
                  f"({dict(report.failures) or 'no failures'}), {report.stored} stored")
            print(f"  demonstrations/hour {report.stored / hours:7.1f}   attempts/hour "
                  f"{report.attempts / hours:7.1f}   real-time factor per worker {rtf:.2f}   "
                  f"{size / 1e6:.1f} MB per episode")
            if report.stored:
                labels = label_store(out, LabelConfig(), progress=False)
                print(f"  labelling {labels.wrench_samples} wrench samples: "
                      f"{labels.wrench_samples / labels.wall_time_s:.3g}/s end to end, "
                      f"{labels.wrench_samples / labels.compute_time_s:.3g}/s computing")


if __name__ == "__main__":
    main()
