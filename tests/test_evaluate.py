"""`python -m acp_drake.evaluate`: Wilson intervals, the results table, an end-to-end trial
with a tiny untrained checkpoint, and one-line errors for bad input."""

from __future__ import annotations

import importlib.metadata
import json

import numpy as np
import pytest
import torch

from acp_drake.evaluate import main
from acp_drake.evaluation.policies import (
    PolicyEntry,
    check_policy,
    resolve_policies,
    training_seeds,
)
from acp_drake.evaluation.runner import (
    SCENARIO_SEED_STRIDE,
    Trial,
    plan_trials,
    run_trials,
    trial_seeds,
)
from acp_drake.evaluation.stats import wilson_interval
from acp_drake.evaluation.table import aggregate, format_table
from acp_drake.machine import machine_record, same_numerics
from acp_drake.policy.acp_policy import ACPPolicy
from acp_drake.policy.checkpoint import save_checkpoint
from tests.policy_data import make_store, tiny_config

SUMMARY_FIELDS = ("task", "policy", "seed", "sim_time_s", "wall_time_s", "real_time_factor",
                  "peak_force_N", "peak_force_per_arm_N", "force_limit_tripped", "success",
                  "failure", "scenario")


def tiny_flip_policy() -> ACPPolicy:
    """An untrained tiny flip policy whose waypoints stay within millimetres of the tool."""
    policy = ACPPolicy(tiny_config("acp", "flip")).eval()
    policy.normalizer.fit(np.random.default_rng(0).uniform(-1e-3, 1e-3, (10, 16, 19)) +
                          np.r_[0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 1, 0, 3000],
                          np.zeros((10, 36)))
    return policy


@pytest.fixture(scope="module")
def flip_checkpoint(tmp_path_factory):
    path = tmp_path_factory.mktemp("policy") / "policy.pt"
    save_checkpoint(path, tiny_flip_policy(), final=True)
    return path


def error_line(capsys, argv: list[str]) -> str:
    """Run main(argv), expect exit status 2; return the single stderr line."""
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


# --- statistics and the table --------------------------------------------------------------


@pytest.mark.parametrize(("k", "n", "lo", "hi"), [
    (0, 20, 0.0, 0.16113), (10, 20, 0.29930, 0.70070), (20, 20, 0.83887, 1.0),
    (1, 20, 0.00888, 0.23613), (3, 4, 0.30064, 0.95441)])
def test_wilson_interval_matches_known_values(k, n, lo, hi):
    assert wilson_interval(k, n) == pytest.approx((lo, hi), abs=1e-5)


def test_wilson_interval_rejects_impossible_counts():
    with pytest.raises(ValueError):
        wilson_interval(3, 2)
    with pytest.raises(ValueError):
        wilson_interval(0, 0)


def trial(policy: str, scenario: str, failure: str | None) -> dict:
    return {"policy_name": policy, "scenario": scenario, "success": failure is None,
            "failure": failure}


def test_aggregate_counts_successes_and_failure_reasons():
    trials = ([trial("acp", "train_items", None)] * 3 + [trial("acp", "train_items", "stuck")]
              + [trial("acp", "unseen_items", "dropped"), trial("acp", "unseen_items", None),
                 trial("acp", "unseen_items", "crash: RuntimeError: boom")]
              + [trial("stiff", "train_items", "force_limit")] * 4
              + [trial("stiff", "unseen_items", "crash: ValueError: x")]
              + [trial("stiff", "unseen_items", "force_limit")] * 2)
    table = aggregate(trials)
    assert list(table) == ["acp", "stiff"]
    acp = table["acp"]
    assert acp["overall"]["n"] == 7 and acp["overall"]["successes"] == 4
    assert acp["overall"]["success_pct"] == pytest.approx(400 / 7)
    lo, hi = wilson_interval(4, 7)
    assert acp["overall"]["ci95_pct"] == pytest.approx([100 * lo, 100 * hi])
    assert acp["per_scenario"]["train_items"]["success_pct"] == 75.0
    assert acp["per_scenario"]["unseen_items"]["failures"] == {"dropped": 1, "crash": 1}
    assert acp["failures"] == {"stuck": 1, "dropped": 1, "crash": 1}
    stiff = table["stiff"]
    assert stiff["overall"]["success_pct"] == 0.0 and stiff["overall"]["ci95_pct"][0] == 0.0
    assert stiff["failures"] == {"force_limit": 6, "crash": 1}

    text = format_table(table, ["train_items", "unseen_items"])
    lines = text.splitlines()
    assert lines[0].split() == ["scenario", "acp", "stiff"]
    assert lines[2].startswith("train_items") and "75 % [30–95]" in lines[2]
    assert lines[4].startswith("overall") and "57 % [25–84]" in lines[4]
    assert "failures of stiff: force limit 6, crash 1" in text


def test_training_seeds_from_the_checkpoint_or_its_store(tmp_path):
    assert training_seeds({"dataset": {"episode_seeds": [5, 7]}}) == {5, 7}
    store = make_store(tmp_path / "demo.zarr", episodes=3)
    info = {"path": str(store), "train_episodes": ["episode_0000", "episode_0002"],
            "val_episodes": ["episode_0001"]}
    assert training_seeds({"dataset": info}) == {0, 1, 2}
    assert training_seeds({"dataset": {**info, "path": str(tmp_path / "gone.zarr")}}) is None
    assert training_seeds({"dataset": {}}) is None


def test_every_scenario_draws_its_own_seeds_and_more_trials_extend_a_plan():
    policies = [PolicyEntry("acp", "a.pt"), PolicyEntry("stiff", "s.pt")]
    scenarios = ["small_mark", "perturb_before_contact"]
    plan = plan_trials("wipe", policies, scenarios, 3, 1_000_000, 14.0)
    assert len(plan) == 12
    seeds = {s: {t.seed for t in plan if t.scenario == s and t.policy_name == "acp"}
             for s in scenarios}
    assert seeds["small_mark"] == {1_010_000, 1_010_001, 1_010_002}  # wipe's second scenario
    assert not seeds["small_mark"] & seeds["perturb_before_contact"]
    assert {t.seed for t in plan if t.policy_name == "stiff"} == set().union(*seeds.values())
    longer = plan_trials("wipe", policies, scenarios, 5, 1_000_000, 14.0)
    assert set(plan) <= set(longer)  # earlier trials are unchanged
    assert list(trial_seeds("flip", "train_items", 7, 2)) == [7, 8]
    with pytest.raises(ValueError):
        trial_seeds("flip", "train_items", 0, SCENARIO_SEED_STRIDE + 1)


def test_a_dead_trial_in_a_worker_is_a_counted_crash(tmp_path):
    missing = tmp_path / "missing.pt"
    trials = [Trial("flip", "ghost", str(missing), "train_items", 1_000_000, 0.3)]
    (summary,) = run_trials(trials, workers=1, progress=False)
    assert summary["success"] is False and summary["failure"].startswith("crash: UserError")
    assert summary["policy_name"] == "ghost" and summary["seed"] == 1_000_000
    assert aggregate([summary])["ghost"]["failures"] == {"crash": 1}


# --- end to end ----------------------------------------------------------------------------


def test_one_trial_writes_a_valid_results_file(flip_checkpoint, tmp_path, capsys):
    out = tmp_path / "results.json"
    main(["--task", "flip", "--policy", str(flip_checkpoint), "--scenarios", "train_items",
          "--trials", "1", "--workers", "0", "--duration", "0.3", "--out", str(out)])
    results = json.loads(out.read_text())
    assert results["task"] == "flip" and results["scenarios"] == ["train_items"]
    assert results["policies"] == [str(flip_checkpoint)]
    assert results["trials_per_scenario"] == 1 and results["seed_base"] == 1_000_000
    assert set(results["code_version"]) == {"package", "git_commit"}
    machine = results["machine"]
    assert machine["cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    assert machine["torch"] == importlib.metadata.version("torch") and machine["drake"]
    assert same_numerics(machine, machine_record())
    (trial_summary,) = results["trials"]
    for field in SUMMARY_FIELDS:
        assert field in trial_summary, field
    assert trial_summary["seed"] == 1_000_000
    assert trial_summary["sim_time_s"] == pytest.approx(0.3)
    assert trial_summary["policy_name"] == str(flip_checkpoint)
    assert trial_summary["failure"] is not None  # 0.3 s cannot flip anything
    entry = results["table"][str(flip_checkpoint)]
    assert entry["overall"] == {"success_pct": 0.0, "n": 1, "successes": 0,
                                "ci95_pct": [0.0, pytest.approx(79.35, abs=0.01)]}
    assert entry["per_scenario"]["train_items"]["n"] == 1
    assert sum(entry["failures"].values()) == 1
    stdout = capsys.readouterr().out
    assert "train_items" in stdout and "0 % [0–79]" in stdout


# --- bad input -----------------------------------------------------------------------------


def test_missing_shipped_policy_says_how_to_train_it(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("acp_drake.policy.shipped.SHIPPED_DIR", tmp_path / "policies")
    err = error_line(capsys, ["--task", "wipe", "--policy", "acp_conv", "--trials", "1",
                              "--out", str(tmp_path / "r.json")])
    assert str(tmp_path / "policies" / "wipe" / "acp_conv.pt") in err
    assert "python -m acp_drake.train" in err and "--variant acp_conv" in err


@pytest.mark.parametrize(("args", "expected"), [
    (["--scenarios", "train_items,juggling"], "juggling"),
    (["--scenarios", "small_mark"], "small_mark"),  # a wipe scenario for flip
    (["--trials", "0"], "--trials"),
    (["--trials", "10001"], "--trials"),
    (["--seed-base", "4294967000"], "--seed-base"),
    (["--workers", "-1"], "--workers"),
    (["--policy", "bogus_variant"], "bogus_variant"),
    (["--task", "juggle"], "juggle"),
])
def test_bad_input_is_one_line_and_exit_2(flip_checkpoint, tmp_path, capsys, args, expected):
    argv = {"--task": "flip", "--policy": str(flip_checkpoint), "--trials": "1",
            "--workers": "0", "--out": str(tmp_path / "r.json")}
    argv.update(dict(zip(args[::2], args[1::2], strict=True)))
    err = error_line(capsys, [x for kv in argv.items() for x in kv])
    assert expected in err
    assert not (tmp_path / "r.json").exists()


def test_missing_output_folder_is_a_user_error(flip_checkpoint, tmp_path, capsys):
    out = tmp_path / "no_such_folder" / "r.json"
    err = error_line(capsys, ["--task", "flip", "--policy", str(flip_checkpoint), "--trials",
                              "1", "--out", str(out)])
    assert "no_such_folder" in err


def test_policy_of_the_other_task_is_a_user_error(flip_checkpoint, tmp_path, capsys):
    err = error_line(capsys, ["--task", "wipe", "--policy", str(flip_checkpoint), "--trials",
                              "1", "--out", str(tmp_path / "r.json")])
    assert "flip policy, not wipe" in err


def test_trial_seeds_that_were_training_seeds_are_refused(tmp_path, capsys):
    path = tmp_path / "trained.pt"
    save_checkpoint(path, tiny_flip_policy(), final=True,
                    dataset={"episode_seeds": [3, 1_000_001]})
    err = error_line(capsys, ["--task", "flip", "--policy", str(path), "--trials", "2",
                              "--out", str(tmp_path / "r.json")])
    assert "1000001" in err and "--seed-base" in err
    check_policy(PolicyEntry("trained", path), "flip", range(4, 6))  # clear of them: fine


def test_policy_entry_names_are_what_the_user_gave(flip_checkpoint):
    assert resolve_policies("flip", str(flip_checkpoint)) == [
        PolicyEntry(str(flip_checkpoint), flip_checkpoint)]


# --- interrupted and resumed evaluations ---------------------------------------------------


class FakeTrials:
    """Stands in for run_trial: records which seeds ran, fails odd seeds, and can raise
    KeyboardInterrupt (Ctrl-C) when asked to start its `interrupt_at`-th trial."""

    def __init__(self, interrupt_at: int | None = None, crash_seeds: frozenset = frozenset()):
        self.seeds: list[int] = []
        self.interrupt_at = interrupt_at
        self.crash_seeds = crash_seeds

    def __call__(self, trial) -> dict:
        if len(self.seeds) == self.interrupt_at:
            raise KeyboardInterrupt
        self.seeds.append(trial.seed)
        failure = ("crash: RuntimeError: boom" if trial.seed in self.crash_seeds else
                   None if trial.seed % 2 == 0 else "stuck")
        return {"task": trial.task, "policy": trial.policy_path, "seed": trial.seed,
                "policy_name": trial.policy_name, "scenario": trial.scenario,
                "success": failure is None, "failure": failure}


def evaluate_argv(policy, out, trials: int = 3, *extra: str) -> list[str]:
    return ["--task", "flip", "--policy", str(policy), "--scenarios",
            "train_items,unseen_items", "--trials", str(trials), "--workers", "0",
            "--out", str(out), *extra]


def test_an_interrupted_evaluation_keeps_its_trials_and_resume_runs_only_the_rest(
        flip_checkpoint, tmp_path, capsys, monkeypatch):
    out = tmp_path / "r.json"
    partial = tmp_path / "r.partial.json"
    first = FakeTrials(interrupt_at=4)
    monkeypatch.setattr("acp_drake.evaluation.runner.run_trial", first)
    with pytest.raises(SystemExit) as exit_info:
        main(evaluate_argv(flip_checkpoint, out))
    assert exit_info.value.code == 130 and not out.exists()
    assert "--resume" in capsys.readouterr().err
    saved = json.loads(partial.read_text())
    # trial k of every scenario before trial k + 1; the file keeps the plan's order
    assert first.seeds == [1_000_000, 1_010_000, 1_000_001, 1_010_001]
    assert saved["complete"] is False
    assert [t["seed"] for t in saved["trials"]] == [1_000_000, 1_000_001, 1_010_000, 1_010_001]
    assert saved["table"][str(flip_checkpoint)]["overall"]["n"] == 4

    # the same command without --resume would overwrite them: refused
    assert "--resume" in error_line(capsys, evaluate_argv(flip_checkpoint, out))
    assert json.loads(partial.read_text()) == saved

    second = FakeTrials()
    monkeypatch.setattr("acp_drake.evaluation.runner.run_trial", second)
    main(evaluate_argv(flip_checkpoint, out, 3, "--resume"))
    assert sorted(second.seeds) == sorted({1_000_000, 1_000_001, 1_000_002, 1_010_000,
                                           1_010_001, 1_010_002} - set(first.seeds))
    results = json.loads(out.read_text())
    assert not partial.exists() and results["complete"] is True
    assert results["resumed_from"]["trials"] == 4
    assert [(t["scenario"], t["seed"]) for t in results["trials"]] == [
        ("train_items", 1_000_000), ("train_items", 1_000_001), ("train_items", 1_000_002),
        ("unseen_items", 1_010_000), ("unseen_items", 1_010_001), ("unseen_items", 1_010_002)]
    overall = results["table"][str(flip_checkpoint)]["overall"]
    assert overall["n"] == 6 and overall["successes"] == 4  # the even seeds


def test_resume_extends_a_finished_evaluation_and_reruns_its_crashes(
        flip_checkpoint, tmp_path, capsys, monkeypatch):
    out = tmp_path / "r.json"
    monkeypatch.setattr("acp_drake.evaluation.runner.run_trial",
                        FakeTrials(crash_seeds=frozenset({1_000_001})))
    main(evaluate_argv(flip_checkpoint, out, 2))
    more = FakeTrials()
    monkeypatch.setattr("acp_drake.evaluation.runner.run_trial", more)
    main(evaluate_argv(flip_checkpoint, out, 3, "--resume"))
    assert sorted(more.seeds) == [1_000_001, 1_000_002, 1_010_002]
    assert "note:" not in capsys.readouterr().out  # the same machine: no note
    results = json.loads(out.read_text())
    assert results["trials_per_scenario"] == 3 and len(results["trials"]) == 6
    (rerun,) = [t for t in results["trials"] if t["seed"] == 1_000_001]
    assert rerun["failure"] == "stuck"  # run again, no longer the crash


def test_resume_refuses_another_checkpoint_or_setup(flip_checkpoint, tmp_path, capsys,
                                                    monkeypatch):
    out = tmp_path / "r.json"
    policy = tmp_path / "policy.pt"
    policy.write_bytes(flip_checkpoint.read_bytes())
    monkeypatch.setattr("acp_drake.evaluation.runner.run_trial", FakeTrials())
    main(evaluate_argv(policy, out, 1))
    assert "--resume" in error_line(
        capsys, evaluate_argv(policy, out, 1, "--resume", "--duration", "3"))
    save_checkpoint(policy, tiny_flip_policy(), final=True, dataset={"episode_seeds": [1]})
    assert "file changed" in error_line(capsys, evaluate_argv(policy, out, 1, "--resume"))
    assert "neither" in error_line(
        capsys, evaluate_argv(policy, tmp_path / "none.json", 1, "--resume"))
    save_checkpoint(policy, tiny_flip_policy(), final=True)
    main(evaluate_argv(policy, out, 2))
    assert "does not plan" in error_line(capsys, evaluate_argv(policy, out, 1, "--resume"))
    assert len(json.loads(out.read_text())["trials"]) == 4  # kept


def test_a_resume_on_another_machine_keeps_the_trials_and_says_so(flip_checkpoint, tmp_path,
                                                                  capsys, monkeypatch):
    out = tmp_path / "r.json"
    monkeypatch.setattr("acp_drake.evaluation.runner.run_trial", FakeTrials())
    main(evaluate_argv(flip_checkpoint, out, 1))
    earlier = json.loads(out.read_text())
    other = {**earlier["machine"], "cpu_capability": "DEFAULT", "cpu_flags": "0" * 12}
    out.write_text(json.dumps({**earlier, "machine": other}))
    capsys.readouterr()
    main(evaluate_argv(flip_checkpoint, out, 2, "--resume"))
    assert "may not be what this machine would run" in capsys.readouterr().out
    results = json.loads(out.read_text())
    assert results["resumed_from"]["machine"] == other
    assert results["machine"] == earlier["machine"] and len(results["trials"]) == 4


def test_machine_records_compare_by_cpu_and_library_builds():
    here = machine_record()
    assert same_numerics(here, {**here, "platform": "another kernel release"})
    other = "AVX512" if here["cpu_capability"] == "AVX2" else "AVX2"  # whatever runs here
    assert not same_numerics(here, {**here, "cpu_capability": other})
    assert not same_numerics(here, {**here, "torch": "0.0"})
    assert not same_numerics(here, None)
