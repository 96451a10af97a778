"""Trials of an evaluation: the scenario of each (task, policy, test scenario, seed), one
episode per trial, run in spawned worker processes or in this one."""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses as dc
import multiprocessing
from collections.abc import Callable, Sequence

from tqdm import tqdm

from acp_drake.config import (
    FLIP_SCENARIOS,
    WIPE_SCENARIOS,
    Scenario,
    default_scenario_file,
    load_scenario,
)
from acp_drake.evaluation.policies import PolicyEntry
from acp_drake.policy.shipped import repo_relative
from acp_drake.workers import ignore_sigint, spawn_executor

# Simulated seconds of an evaluation episode: the demonstrations' lengths.
EVAL_DURATIONS = {"wipe": 14.0, "flip": 10.0}
SCENARIOS = {"wipe": WIPE_SCENARIOS, "flip": FLIP_SCENARIOS}
# Trial k of the task's i-th scenario uses seed base + i * SCENARIO_SEED_STRIDE + k, the base by
# default far above the collection seeds (which count from 0): every scenario draws its own
# scenes (a perturbation scenario on the same seed would replay its base scenario's scene), and
# more trials extend an evaluation without changing its earlier ones.
DEFAULT_SEED_BASE = 1_000_000
SCENARIO_SEED_STRIDE = 10_000


@dc.dataclass(frozen=True)
class Trial:
    """One evaluation episode: what it runs and on which seed."""

    task: str
    policy_name: str  # the variant name or the checkpoint path as given
    policy_path: str
    scenario: str
    seed: int
    duration: float


def trial_seeds(task: str, scenario: str, seed_base: int, trials: int) -> range:
    """The seeds of a scenario's trials 0 ... trials - 1 (see SCENARIO_SEED_STRIDE)."""
    if trials > SCENARIO_SEED_STRIDE:
        raise ValueError(f"at most {SCENARIO_SEED_STRIDE} trials per scenario, got {trials}")
    first = seed_base + SCENARIO_SEED_STRIDE * SCENARIOS[task].index(scenario)
    return range(first, first + trials)


def plan_trials(task: str, policies: Sequence[PolicyEntry], scenarios: Sequence[str],
                trials: int, seed_base: int, duration: float) -> list[Trial]:
    """Every policy on every scenario's trial_seeds: all policies see the same seeds, so their
    results are paired."""
    return [Trial(task, p.name, str(p.path), s, seed, duration)
            for p in policies for s in scenarios
            for seed in trial_seeds(task, s, seed_base, trials)]


def trial_scenario(trial: Trial) -> Scenario:
    """The validated Scenario of a trial, built as `run --task T --policy PATH` builds it; the
    policy sets the cameras it needs when the diagram is built."""
    scenario = load_scenario(filename=default_scenario_file(trial.task, bimanual=True))
    scenario.task = trial.task
    scenario.random_seed = trial.seed
    scenario.policy = trial.policy_path
    getattr(scenario, trial.task).scenario = trial.scenario
    scenario.simulation_duration = trial.duration
    return scenario.validate()


def run_trial(trial: Trial) -> dict:
    """The trial's `run --summary` fields plus policy_name and scenario; an exception is a
    failed trial with failure "crash: ...", recorded, never hidden."""
    from acp_drake.run import run  # Drake and torch are imported where episodes run

    identity = {"policy_name": trial.policy_name, "scenario": trial.scenario}
    try:
        summary = run(scenario=trial_scenario(trial), progress=False)
    except Exception as e:  # any crash is the policy's (or the code's) failure, counted
        text = str(e).strip().splitlines()
        return {"task": trial.task, "policy": repo_relative(trial.policy_path), "seed": trial.seed,
                **identity, "success": False,
                "failure": f"crash: {type(e).__name__}: {text[0][:200] if text else ''}"}
    return {**summary, "policy": repo_relative(trial.policy_path), **identity}


def _init_worker() -> None:
    """A worker: one torch thread (several workers share the cores; the pool limits the other
    math libraries), Ctrl-C left to the parent."""
    ignore_sigint()
    import torch

    torch.set_num_threads(1)


def _crash(trial: Trial, error: BaseException) -> dict:
    """The record of a trial whose worker process died."""
    return {"task": trial.task, "policy": trial.policy_path, "seed": trial.seed,
            "policy_name": trial.policy_name, "scenario": trial.scenario, "success": False,
            "failure": f"crash: {type(error).__name__}: {str(error)[:200]}"}


def run_trials(trials: Sequence[Trial], workers: int, progress: bool = True,
               on_done: Callable[[list[dict]], None] | None = None) -> list[dict]:
    """Each trial's summary, in the order of `trials`; `workers` spawned processes, or this
    process when 0. A tqdm bar (on a terminal) counts trials and successes, with the ETA.
    `on_done`, if given, receives the summaries finished so far (in plan order) after each
    trial, so that a caller can save them before the evaluation ends."""
    results: list[dict | None] = [None] * len(trials)
    bar = tqdm(total=len(trials), desc="evaluating", unit="trial",
               disable=None if progress else True)
    successes = 0

    def done(i: int, summary: dict) -> None:
        nonlocal successes
        results[i] = summary
        successes += bool(summary.get("success"))
        bar.set_postfix_str(f"{successes}/{bar.n + 1} succeeded")
        bar.update()
        if on_done is not None:
            on_done([r for r in results if r is not None])

    with bar:
        if workers == 0:
            for i, trial in enumerate(trials):
                done(i, run_trial(trial))
        else:
            _run_pool(trials, workers, done)
    return [r for r in results if r is not None]


def _run_pool(trials: Sequence[Trial], workers: int, done) -> None:
    """Run the trials in a pool of spawned processes, reporting each to `done(i, summary)`."""
    executor = spawn_executor(workers, initializer=_init_worker)
    try:
        futures = {executor.submit(run_trial, t): i for i, t in enumerate(trials)}
        for future in cf.as_completed(futures):
            i = futures[future]
            try:
                summary = future.result()
            except Exception as e:  # the worker died (killed, out of memory): a crash
                summary = _crash(trials[i], e)
            done(i, summary)
    except BaseException:  # Ctrl-C: stop the running episodes at once
        for child in multiprocessing.active_children():  # the pool's workers, started here
            child.terminate()
        executor.shutdown(wait=True, cancel_futures=True)
        raise
    executor.shutdown(wait=True)
