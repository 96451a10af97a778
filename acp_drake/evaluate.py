"""Evaluate trained policies on a task's test scenarios: success rates with 95 % intervals.

    python -m acp_drake.evaluate --task flip|wipe --policy PATH|acp|acp_conv|stiff|compliant|all
        --scenarios all|NAME[,NAME] --trials N [--seed-base S] [--workers W] --out results.json
        [--resume]

Trial k of the task's i-th scenario runs on seed S + 10,000 i + k (default S = 1,000,000, far
from the collection seeds, which count from 0), the same seeds for every policy. Writes one
JSON file with every trial's summary and the table, and prints the table. While it runs, the
finished trials are saved in results.partial.json; `--resume` runs only the trials missing
from that file (or from an earlier results.json), so an interrupted evaluation loses nothing.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from acp_drake.cli import UserErrorParser, exit_on_user_error, write_atomically
from acp_drake.config import TASKS
from acp_drake.errors import UserError
from acp_drake.evaluation.policies import check_policy, resolve_policies
from acp_drake.evaluation.resume import file_digest, finished_trials, partial_path, trial_key
from acp_drake.evaluation.runner import (
    DEFAULT_SEED_BASE,
    EVAL_DURATIONS,
    SCENARIO_SEED_STRIDE,
    SCENARIOS,
    Trial,
    plan_trials,
    run_trials,
    trial_scenario,
)
from acp_drake.evaluation.table import aggregate, format_table
from acp_drake.policy.shipped import repo_relative

MAX_SEED = 2**32 - 1  # the simulator's random generator takes 32-bit seeds


def make_parser() -> UserErrorParser:
    """The command-line interface of `python -m acp_drake.evaluate`."""
    parser = UserErrorParser(prog="python -m acp_drake.evaluate",
                             description=__doc__.split("\n")[0])
    parser.add_argument("--task", required=True, choices=TASKS)
    parser.add_argument("--policy", required=True,
                        help="a checkpoint PATH, a shipped variant (acp, acp_conv, stiff, "
                             "compliant; policies/<task>/<variant>.pt), all, or several, "
                             "comma-separated")
    parser.add_argument("--scenarios", default="all", help="all or NAME[,NAME]")
    parser.add_argument("--trials", required=True, type=int, help="trials per scenario")
    parser.add_argument("--seed-base", type=int, default=DEFAULT_SEED_BASE,
                        help=f"trial k of the task's i-th scenario uses this + "
                             f"{SCENARIO_SEED_STRIDE} i + k (default {DEFAULT_SEED_BASE})")
    parser.add_argument("--workers", type=int, default=2,
                        help="worker processes (0: run in this process)")
    parser.add_argument("--duration", type=float, default=None,
                        help="simulated seconds per trial (default: wipe 14, flip 10)")
    parser.add_argument("--out", required=True, type=Path, help="results JSON file")
    parser.add_argument("--resume", action="store_true",
                        help="keep the trials already finished in OUT's .partial.json (or in "
                             "OUT) and run only the others")
    return parser


def parse_scenarios(task: str, spec: str) -> list[str]:
    """The scenario names of `--scenarios`, checked against the task's."""
    known = SCENARIOS[task]
    names = list(known) if spec == "all" else list(dict.fromkeys(s for s in spec.split(",") if s))
    unknown = [n for n in names if n not in known]
    if unknown or not names:
        raise UserError(f"unknown {task} scenario {(unknown or [spec])[0]!r} (choose all or "
                        f"from {', '.join(known)})")
    return names


def run_order(trials: list[Trial], seed_base: int) -> list[Trial]:
    """The trials in the order they run: trial k of every scenario and policy before trial
    k + 1, so that an evaluation stopped early holds paired trials of every scenario."""
    scenarios = {name: i for i, name in enumerate(dict.fromkeys(t.scenario for t in trials))}
    policies = {name: i for i, name in enumerate(dict.fromkeys(t.policy_name for t in trials))}
    return sorted(trials, key=lambda t: ((t.seed - seed_base) % SCENARIO_SEED_STRIDE,
                                         scenarios[t.scenario], policies[t.policy_name]))


def _finite(value):
    """JSON-safe: non-finite floats (an instant episode's real-time factor) become null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


@exit_on_user_error
def main(argv: list[str] | None = None) -> None:
    """Entry point: check everything, run the trials, write and print the results."""
    parser = make_parser()
    args = parser.parse_args(argv)
    if not 1 <= args.trials <= SCENARIO_SEED_STRIDE:
        parser.error(f"--trials must lie in [1, {SCENARIO_SEED_STRIDE}], got {args.trials}")
    if args.workers < 0:
        parser.error(f"--workers must not be negative, got {args.workers}")
    highest_base = MAX_SEED - SCENARIO_SEED_STRIDE * len(SCENARIOS[args.task])
    if not 0 <= args.seed_base <= highest_base:
        parser.error(f"--seed-base must lie in [0, {highest_base}]")
    duration = EVAL_DURATIONS[args.task] if args.duration is None else args.duration
    if not duration > 0:
        parser.error(f"--duration must be positive, got {args.duration}")
    if not args.out.parent.is_dir():
        raise UserError(f"folder does not exist for {args.out}")
    scenarios = parse_scenarios(args.task, args.scenarios)
    policies = resolve_policies(args.task, args.policy)
    trials = plan_trials(args.task, policies, scenarios, args.trials, args.seed_base, duration)
    seeds = {t.seed for t in trials}
    for policy in policies:
        check_policy(policy, args.task, seeds)
    for trial in {(t.policy_name, t.scenario): t for t in trials}.values():
        trial_scenario(trial)  # a bad scenario is the user's error, before any trial runs

    from acp_drake.machine import machine_record, same_numerics
    from acp_drake.policy.checkpoint import code_version

    partial = partial_path(args.out)
    setup = {
        "task": args.task,
        "policies": [p.name for p in policies],
        "policy_files": {p.name: repo_relative(p.path) for p in policies},
        "policy_sha256": {p.name: file_digest(p.path) for p in policies},
        "scenarios": scenarios,
        "trials_per_scenario": args.trials,
        "seed_base": args.seed_base,
        "duration_s": duration,
        # a trial ends early once its outcome is settled (a trip, or success held this long)
        "policy_settle_time_s": trial_scenario(trials[0]).policy_settle_time,
        "code_version": code_version(),
        "machine": machine_record(),  # a trial is reproducible on the machine that ran it
    }
    earlier: list[dict] = []
    resumed_from = None
    if args.resume:
        source = partial if partial.exists() else args.out
        if not source.exists():
            raise UserError(f"--resume: neither {partial} nor {args.out} exists")
        earlier, provenance = finished_trials(source, setup, trials)
        resumed_from = {"file": repo_relative(source), "trials": len(earlier), **provenance}
        print(f"resuming: {len(earlier)} of {len(trials)} trials already finished in {source}")
        if earlier and not same_numerics(provenance["machine"], setup["machine"]):
            print(f"note: {source} does not record this machine (CPU, vector instructions, "
                  f"Python, drake, torch and numpy versions); its trials may not be what "
                  f"this machine would run on their seeds")
    elif partial.exists():
        raise UserError(f"{partial} holds the trials of an unfinished evaluation: add --resume "
                        f"to finish it, or delete it")
    done = {trial_key(s["policy_name"], s["scenario"], s["seed"]) for s in earlier}
    todo = run_order([t for t in trials if trial_key(t.policy_name, t.scenario, t.seed)
                      not in done], args.seed_base)

    def results_of(new: list[dict]) -> dict:
        """The results of the earlier and the new summaries, in the plan's order."""
        by_key = {trial_key(s["policy_name"], s["scenario"], s["seed"]): s
                  for s in [*earlier, *new]}
        summaries = [by_key[k] for t in trials
                     if (k := trial_key(t.policy_name, t.scenario, t.seed)) in by_key]
        return {**setup, "resumed_from": resumed_from,
                "complete": len(summaries) == len(trials), "trials": summaries,
                "table": aggregate(summaries)}

    def write(path: Path, results: dict) -> None:
        write_atomically(path, json.dumps(_finite(results), indent=2, allow_nan=False) + "\n")

    def save_partial(new: list[dict]) -> None:
        write(partial, results_of(new))

    try:
        new = run_trials(todo, args.workers, on_done=save_partial)
    except KeyboardInterrupt:
        saved = f"; the finished trials are in {partial}" if partial.exists() else ""
        print(f"interrupted{saved}: rerun the command with --resume to finish",
              file=sys.stderr)
        sys.exit(130)
    results = results_of(new)
    write(args.out, results)
    partial.unlink(missing_ok=True)
    print(format_table(results["table"], scenarios))
    print(f"results written to {args.out}")


if __name__ == "__main__":
    main()
