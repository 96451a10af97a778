"""Collecting teacher demonstrations into a store, in parallel and resumably.

Attempt `a` of a collection run simulates the scenario with seed `seed + a`. Worker processes
("spawn") simulate attempts and write each episode to keep as a temporary group inside the
store; the parent alone commits: in attempt order, it renames a kept episode to the next
`episode_NNNN`, or records a failed attempt in the root attribute `collection`. Committing in
attempt order makes the dataset the same whatever the number of workers, and lets a rerun of
the same command skip exactly the attempts already done (their attempt numbers are in the
episodes' `collect` attribute and in `collection`) and go on up to N episodes.

Ctrl-C, a crash or a killed parent leaves only whole episodes: the temporaries are removed
when the store is next opened for writing. A worker that dies (killed, out of memory) is
replaced and its attempts rerun, a few times; then collect stops (a rerun resumes).

With `takeover_from`, an attempt first rolls that policy out on the attempt's scene and, where
the policy loses the item (flipping, acp_drake.dataset.takeover) or leaves mark or stalls
(wiping, acp_drake.dataset.wipe_takeover), records the teacher taking over from there; an
attempt where the teacher has nothing to take over fails as "no_takeover".
"""

from __future__ import annotations

import collections
import concurrent.futures as cf
import dataclasses as dc
import hashlib
import json
import multiprocessing
import os
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

from pydrake.common.yaml import yaml_load_typed
from tqdm import tqdm

from acp_drake.config import DIAGRAMS_DIR, TASKS, Scenario, load_scenario
from acp_drake.dataset import layout, store
from acp_drake.dataset.recorder import simulate_episode
from acp_drake.dataset.takeover import find_takeover, policy_scenario
from acp_drake.dataset.wipe_takeover import find_wipe_takeover
from acp_drake.errors import UserError
from acp_drake.workers import spawn_executor

SCENARIO_FILES = {"wipe": DIAGRAMS_DIR / "wipe_bimanual.yaml", "flip": DIAGRAMS_DIR / "flip.yaml"}
DEFAULT_SCENARIOS = {"wipe": "train", "flip": "train_items"}
DEFAULT_DURATIONS = {"wipe": 14.0, "flip": 10.0}  # simulated seconds of a demonstration
MAX_POOL_RESTARTS = 3  # a worker's death restarts the pool this often, then collect stops
# Where each task's policy rollout hands over to the teacher, and what an attempt without a
# handover fails as.
TAKEOVER_FINDERS = {"flip": find_takeover, "wipe": find_wipe_takeover}
NO_TAKEOVER = {"flip": "no_takeover: the policy did not lose the item",
               "wipe": "no_takeover: the policy cleaned the mark, tripped or ran out of time"}


class WorkerPoolError(RuntimeError):
    """The worker pool kept losing processes; the finished episodes are kept."""


@dc.dataclass(frozen=True)
class CollectParams:
    """What decides a collection run's episodes; rerunning with the same ones resumes it."""

    task: str
    scenario: str | None = None  # default: DEFAULT_SCENARIOS[task]
    seed: int = 0  # attempt a uses seed + a
    scenario_file: str | None = None  # default: SCENARIO_FILES[task]
    scenario_text: str = "{}"  # YAML applied on top of the file
    duration: float | None = None  # simulated seconds (default: text, else DEFAULT_DURATIONS)
    takeover_from: str | None = None  # a policy whose failures the teacher takes over

    def resolved(self) -> CollectParams:
        """The same run with every default filled in (what its key is made of)."""
        if self.task not in TASKS:
            raise UserError(f"unknown task {self.task!r} (choose from {', '.join(TASKS)})")
        file = Path(self.scenario_file or SCENARIO_FILES[self.task]).resolve()
        return dc.replace(self, scenario=self.scenario or DEFAULT_SCENARIOS[self.task],
                          scenario_file=str(file))

    def key(self) -> str:
        """A short stable name of this run (resolved parameters, file name only)."""
        values = dc.asdict(self.resolved())
        values["scenario_file"] = Path(values["scenario_file"]).name
        return hashlib.sha256(json.dumps(values, sort_keys=True).encode()).hexdigest()[:12]

    def scenario_for(self, attempt: int) -> Scenario:
        """The validated teacher scenario of attempt `attempt`."""
        p = self.resolved()
        scenario = load_scenario(filename=Path(p.scenario_file))
        if scenario.task != p.task:
            raise UserError(f"{p.scenario_file} is a {scenario.task!r} scenario, not {p.task!r}")
        scenario.simulation_duration = DEFAULT_DURATIONS[p.task]
        try:
            scenario = yaml_load_typed(schema=Scenario, data=p.scenario_text, defaults=scenario)
        except Exception as e:  # yaml_load_typed raises RuntimeError / yaml errors on bad input
            lines = str(e).strip().splitlines() or [type(e).__name__]
            raise UserError(f"malformed scenario (--scenario_text): {lines[0]}") from None
        scenario.policy = "teacher"
        getattr(scenario, p.task).scenario = p.scenario
        scenario.random_seed = p.seed + attempt
        if p.duration is not None:
            scenario.simulation_duration = p.duration
        return scenario.validate()


@dc.dataclass
class AttemptResult:
    """What a worker reports of one attempt."""

    attempt: int
    seed: int
    success: bool
    failure: str | None
    temp_name: str | None  # the temporary group to commit, None if nothing to keep
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0


def run_attempt(path: str, params: CollectParams, attempt: int, keep_failures: bool,
                parent_pid: int) -> AttemptResult:
    """Worker: simulate attempt `attempt`; write it to a temporary group in the store at
    `path` if it is to be kept. An exception in the episode is a failed attempt."""
    scenario = params.scenario_for(attempt)
    start = time.perf_counter()
    try:
        with tempfile.TemporaryDirectory(prefix="acp_drake_") as workdir:
            if params.takeover_from is not None:
                takeover = TAKEOVER_FINDERS[params.task](
                    policy_scenario(scenario, params.takeover_from), Path(workdir))
                if takeover is None:
                    return AttemptResult(attempt, scenario.random_seed, False,
                                         NO_TAKEOVER[params.task], None,
                                         wall_time_s=time.perf_counter() - start)
                getattr(scenario, params.task).takeover = takeover
            episode = simulate_episode(scenario, Path(workdir))
    except Exception as e:  # a crash is a failure of the teacher, recorded, not hidden
        return AttemptResult(attempt, scenario.random_seed, False,
                             f"crash: {type(e).__name__}: {str(e)[:200]}", None,
                             wall_time_s=time.perf_counter() - start)
    episode.attrs["collect"] = {"run": params.key(), "attempt": attempt}
    if params.takeover_from is not None:
        takeover = getattr(scenario, params.task).takeover
        episode.attrs["collect"].update(takeover_from=params.takeover_from,
                                        takeover_time_s=takeover.time)
        if params.task == "wipe":
            episode.attrs["collect"]["takeover_reason"] = takeover.reason
    success = bool(episode.attrs["success"])
    temp_name = None
    orphaned = os.getpid() != parent_pid and os.getppid() != parent_pid  # the parent died
    if (success or keep_failures) and not orphaned:
        temp_name = f"{layout.TEMP_PREFIX}attempt{attempt:06d}_{os.getpid()}"
        store.write_episode(Path(path) / temp_name, episode)
    return AttemptResult(attempt, scenario.random_seed, success,
                         None if success else episode.attrs["metrics"].get("failure"),
                         temp_name, episode.attrs["duration_s"], time.perf_counter() - start)


@dc.dataclass
class CollectReport:
    """The outcome of one `collect` call."""

    stored: int  # episodes added by this call
    total: int  # episodes in the store now
    attempts: int  # attempts finished by this call
    failures: collections.Counter
    wall_time_s: float
    complete: bool  # the store has the episodes asked for
    sim_time_s: float = 0.0  # simulated seconds of the attempts finished
    attempt_wall_s: float = 0.0  # the workers' wall seconds spent on them

    def line(self) -> str:
        """One line for the terminal."""
        failed = sum(self.failures.values())
        kinds = ", ".join(f"{k} {n}" for k, n in self.failures.most_common())
        rate = 3600.0 * self.stored / self.wall_time_s if self.wall_time_s > 0 else 0.0
        return (f"stored {self.stored} episodes (the store has {self.total}); {self.attempts} "
                f"attempts, {failed} failed{f' ({kinds})' if kinds else ''}; "
                f"{self.wall_time_s:.0f} s, {rate:.1f} demonstrations/hour")


class _InlineExecutor:
    """An executor that runs each job at submit, in this process (`--workers 0`)."""

    def submit(self, fn: Callable, *args) -> cf.Future:
        future: cf.Future = cf.Future()
        future.set_result(fn(*args))
        return future

    def shutdown(self, **_: Any) -> None:
        pass


def _make_executor(workers: int) -> cf.Executor | _InlineExecutor:
    if workers == 0:
        return _InlineExecutor()
    return spawn_executor(workers)


def _stop_workers(executor: cf.Executor | _InlineExecutor, running: bool) -> None:
    """Stop the pool; with episodes `running`, at once (they are redone on resume)."""
    if running:
        children = multiprocessing.active_children()  # the pool's workers, started by us
        for child in children:
            child.terminate()
        for child in children:
            child.join()
    executor.shutdown(wait=True, cancel_futures=True)


def _done_attempts(path: Path, names: list[str], key: str,
                   runs: dict[str, Any]) -> tuple[set[int], dict[str, Any]]:
    """The attempts of run `key` already done (kept as episodes, or failed), and the run's
    record in the root attribute."""
    done = set()
    for name in names:
        attrs = store.check_episode(path, name)
        made = attrs.get("collect") or {}
        if made.get("run") == key:
            done.add(int(made["attempt"]))
    record = runs.get(key, {"params": None, "failed": {}})
    done |= {int(a) for a in record["failed"]}
    return done, record


def collect(params: CollectParams, out: Path, episodes: int, *, workers: int = 2,
            keep_failures: bool = False, max_attempts: int | None = None,
            progress: bool = True) -> CollectReport:
    """Add episodes of the run `params` to the store at `out` until it holds `episodes`."""
    params = params.resolved()
    if not 0 <= episodes <= 10000 or workers < 0:
        raise UserError("--episodes must be in [0, 10000] and --workers not negative")
    scenario = params.scenario_for(0)  # a bad scenario is the user's error, before any work
    if params.takeover_from is not None:
        policy_scenario(scenario, params.takeover_from)  # ... and so is a missing policy
    out = Path(out)
    root_attrs = store.create_store(out, params.task)
    key = params.key()
    max_attempts = 5 * episodes if max_attempts is None else max_attempts
    start = time.perf_counter()
    with store.store_lock(out):
        store.remove_temporaries(out)
        names = store.list_episodes(out)
        if names:
            _check_same_recording(out, names[0], scenario)
        runs = dict(root_attrs.get(layout.COLLECTION_ATTR, {}).get("runs", {}))
        done, record = _done_attempts(out, names, key, runs)
        record["params"] = dc.asdict(params)
        missing = episodes - len(names)
        if missing <= 0:
            return CollectReport(0, len(names), 0, collections.Counter(), 0.0, True)
        committer = _Committer(out, len(names), runs, key, record, workers)
        candidates = (a for a in range(max_attempts) if a not in done)
        try:
            with tqdm(total=missing, desc=f"collecting {params.task}", unit="episode",
                      disable=None if progress else True, dynamic_ncols=True) as bar:
                committer.loop(candidates, params, keep_failures, missing, bar)
        except (KeyboardInterrupt, WorkerPoolError):
            print(f"stopped: {out} holds {committer.index} whole episodes; rerun the same "
                  "command to resume", file=sys.stderr)
            raise
        finally:
            _stop_workers(committer.executor, running=bool(committer.in_flight))
            store.remove_temporaries(out)
    return CollectReport(committer.stored, committer.index, committer.attempts,
                         committer.failures, time.perf_counter() - start,
                         committer.stored >= missing, committer.sim_time_s,
                         committer.attempt_wall_s)


def _check_same_recording(path: Path, name: str, scenario: Scenario) -> None:
    """UserError unless `scenario` records what episode `name` of the store did (arms and
    wrist cameras): a store may mix runs of several scenarios and seeds, but one policy
    trains on it, with one camera."""
    attrs = store.check_episode(path, name)
    camera = getattr(scenario, scenario.task).camera
    stored = layout.recorded_setup(attrs)
    wanted = (len(scenario.arms), list(camera.size), float(camera.fov_deg),
              [float(v) for v in camera.mount])
    if stored != wanted:
        fields = "arms, camera size, field of view [deg], mount"
        raise UserError(f"{path} holds episodes recorded with ({fields}) = {stored}, this run "
                        f"would record {wanted}; collect it into another store")


class _Committer:
    """The parent's side: submits attempts, commits finished ones in attempt order."""

    def __init__(self, path: Path, index: int, runs: dict[str, Any], key: str,
                 record: dict[str, Any], workers: int) -> None:
        self.path, self.index, self.runs, self.key, self.record = path, index, runs, key, record
        self.workers = workers
        self.executor = _make_executor(workers)
        self.in_flight: dict[cf.Future, int] = {}
        self.stored = self.attempts = 0
        self.sim_time_s = self.attempt_wall_s = 0.0
        self.failures: collections.Counter = collections.Counter()

    def _record_failure(self, result: AttemptResult) -> None:
        self.record["failed"][str(result.attempt)] = {"seed": result.seed,
                                                      "failure": result.failure}
        self.runs[self.key] = self.record
        store.update_attrs(self.path, set_={layout.COLLECTION_ATTR: {"runs": self.runs}})

    def _commit(self, result: AttemptResult, bar: tqdm) -> None:
        self.attempts += 1
        self.sim_time_s += result.sim_time_s
        self.attempt_wall_s += result.wall_time_s
        if not result.success:
            self.failures[str(result.failure).split(":")[0]] += 1
        if result.temp_name is not None:
            store.commit_episode(self.path, result.temp_name, self.index)
            self.index += 1
            self.stored += 1
            bar.update()
        else:
            self._record_failure(result)
        bar.set_postfix(attempts=self.attempts, failed=sum(self.failures.values()))

    def loop(self, candidates: Iterator[int], params: CollectParams, keep_failures: bool,
             missing: int, bar: tqdm) -> None:
        """Run attempts until `missing` episodes are stored or the attempts run out."""
        slots = max(self.workers, 1)
        in_flight = self.in_flight
        finished: dict[int, AttemptResult] = {}
        order: collections.deque[int] = collections.deque()
        retry: collections.deque[int] = collections.deque()
        restarts = 0
        path, pid = str(self.path), os.getpid()
        while True:
            refused = False  # the pool broke before `submit`: a worker died since the last wait
            while len(in_flight) < slots and self.stored < missing:
                if keep_failures and self.stored + len(in_flight) + len(finished) >= missing:
                    break  # every attempt is kept: no more are needed
                attempt = retry.popleft() if retry else next(candidates, None)
                if attempt is None:
                    break
                if attempt not in order:
                    order.append(attempt)
                try:
                    future = self.executor.submit(run_attempt, path, params, attempt,
                                                  keep_failures, pid)
                except BrokenProcessPool:
                    retry.appendleft(attempt)
                    refused = True
                    break
                in_flight[future] = attempt
            if not in_flight and not refused:
                return
            ready, _ = cf.wait(in_flight, return_when=cf.FIRST_COMPLETED)
            broken = refused
            for future in ready:
                attempt = in_flight.pop(future)
                try:
                    finished[attempt] = future.result()
                except BrokenProcessPool:
                    broken = True
                    retry.append(attempt)
            if broken:  # a worker died: the attempts in flight are lost with the pool
                retry.extend(in_flight.values())
                in_flight.clear()
                restarts += 1
                _stop_workers(self.executor, running=True)
                keep = {r.temp_name for r in finished.values() if r.temp_name}
                store.remove_temporaries(self.path, keep=keep)
                if restarts > MAX_POOL_RESTARTS:
                    raise WorkerPoolError(f"worker processes died {restarts} times (killed or "
                                          f"out of memory; attempts {sorted(retry)} were "
                                          "running)")
                retry = collections.deque(sorted(retry))
                self.executor = _make_executor(self.workers)
            while order and order[0] in finished and self.stored < missing:
                self._commit(finished.pop(order.popleft()), bar)
            if self.stored >= missing:
                return
