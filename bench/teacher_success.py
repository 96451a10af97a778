"""Success rate of the simulated kinesthetic teacher, per scenario, over many seeds.

    python bench/teacher_success.py --task wipe --seeds 20 [--scenarios a,b] [--workers 2]

The teacher is the data source: it should succeed in at least 95 % of episodes everywhere.
Prints one line per scenario (successes, failure kinds, peak force) and writes the per-episode
summaries as JSON lines to --out as they finish. Teacher episodes end `teacher_settle_time`
after the teacher has finished; --duration is the most they may take.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import json
import multiprocessing
import os
import time

from tqdm import tqdm

from acp_drake.config import DIAGRAMS_DIR, FLIP_SCENARIOS, WIPE_SCENARIOS, load_scenario
from acp_drake.run import run
from acp_drake.workers import THREAD_VARIABLES

SCENARIO_FILES = {"wipe": "wipe_bimanual.yaml", "flip": "flip.yaml"}
SCENARIOS = {"wipe": WIPE_SCENARIOS, "flip": FLIP_SCENARIOS}


def one_episode(job: tuple[str, str, int, float]) -> dict:
    """Run one teacher episode without visualisation or cameras; return its summary."""
    task, scenario_name, seed, duration = job
    scenario = load_scenario(filename=DIAGRAMS_DIR / SCENARIO_FILES[task], scenario_text=(
        f"{{policy: teacher, random_seed: {seed}, simulation_duration: {duration}, "
        f"{task}: {{scenario: {scenario_name}, camera: {{enabled: false}}}}}}"))
    try:
        return run(scenario=scenario, progress=False)
    except Exception as e:  # a crash is a failure of the teacher, reported, not hidden
        return {"scenario": scenario_name, "seed": seed, "success": False,
                "failure": f"crash: {type(e).__name__}: {str(e)[:200]}"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--task", choices=sorted(SCENARIO_FILES), default="wipe")
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--seed-base", type=int, default=1000)
    parser.add_argument("--scenarios", default="all", help="all or NAME[,NAME]")
    parser.add_argument("--duration", type=float, default=14.0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    names = SCENARIOS[args.task] if args.scenarios == "all" else args.scenarios.split(",")
    jobs = [(args.task, name, args.seed_base + k, args.duration)
            for name in names for k in range(args.seeds)]
    start = time.perf_counter()
    results = []
    with contextlib.ExitStack() as stack:
        out = stack.enter_context(open(args.out, "w")) if args.out else None
        os.environ.update(dict.fromkeys(THREAD_VARIABLES, "1"))  # one thread per worker
        pool = stack.enter_context(multiprocessing.get_context("spawn").Pool(args.workers))
        for summary in tqdm(pool.imap(one_episode, jobs, chunksize=1), total=len(jobs),
                            desc=f"{args.task} teacher episodes", unit="episode"):
            results.append(summary)
            if out is not None:  # one line per episode as it finishes
                out.write(json.dumps(summary) + "\n")
                out.flush()
    by_scenario = collections.defaultdict(list)
    for (_, name, _, _), summary in zip(jobs, results, strict=True):
        by_scenario[name].append(summary)
    print(f"{args.task} teacher, {args.seeds} seeds per scenario from {args.seed_base}, "
          f"{time.perf_counter() - start:.0f} s wall with {args.workers} workers")
    for name, summaries in by_scenario.items():
        ok = sum(bool(s.get("success")) for s in summaries)
        failures = collections.Counter(s.get("failure") for s in summaries if not s["success"])
        peaks = [s.get("peak_force_N", float("nan")) for s in summaries]
        episode = sum(s.get("sim_time_s", float("nan")) for s in summaries) / len(summaries)
        print(f"  {name:24s} {ok}/{len(summaries)} = {100.0 * ok / len(summaries):5.1f} %  "
              f"failures {dict(failures)}  peak force max {max(peaks):.1f} N  "
              f"mean episode {episode:.1f} s")


if __name__ == "__main__":
    main()
