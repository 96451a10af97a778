"""Real-time factor of policy rollouts: shipped policies in their evaluation diagrams.

    python bench/bench_rollout.py [--task flip|wipe] [--policy acp] [--seeds 2] [--duration 4]

Runs `--seeds` episodes of the policy (evaluation seeds 1,000,000 on, the `train_items` or
`train` scenario, one torch thread, no visualisation) and prints each episode's simulated time
per wall second and per CPU second of this process, then the totals. An evaluation trial is
such an episode, so this is the figure that sets an evaluation's length.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")  # as in an evaluation worker


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--task", choices=("flip", "wipe"), default="flip")
    parser.add_argument("--policy", default="acp", help="a shipped variant or a checkpoint")
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--duration", type=float, default=4.0)
    args = parser.parse_args()

    import torch

    from acp_drake.evaluation.policies import resolve_policies
    from acp_drake.evaluation.runner import Trial, trial_scenario
    from acp_drake.run import run

    torch.set_num_threads(1)
    (policy,) = resolve_policies(args.task, args.policy)
    scenario_name = "train_items" if args.task == "flip" else "train"
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}, torch threads {torch.get_num_threads()}")
    sim = wall = cpu = 0.0
    for seed in range(1_000_000, 1_000_000 + args.seeds):
        trial = Trial(args.task, policy.name, str(policy.path), scenario_name, seed,
                      args.duration)
        c0, w0 = time.process_time(), time.perf_counter()
        summary = run(scenario=trial_scenario(trial), progress=False)
        dc, dw = time.process_time() - c0, time.perf_counter() - w0
        sim, wall, cpu = sim + summary["sim_time_s"], wall + dw, cpu + dc
        print(f"seed {seed}: {summary['sim_time_s']:.2f} s simulated, "
              f"{summary['sim_time_s'] / dw:.3f} per wall s, {summary['sim_time_s'] / dc:.3f} "
              f"per CPU s (start-up included); peak force {summary['peak_force_N']!r} N, "
              f"success {summary['success']}")  # full precision: runs compare to the last digit
    print(f"{args.task} {args.policy}: {sim:.1f} s simulated in {wall:.1f} s wall, {cpu:.1f} s "
          f"CPU: {sim / wall:.3f} per wall s, {sim / cpu:.3f} per CPU s")


if __name__ == "__main__":
    main()
