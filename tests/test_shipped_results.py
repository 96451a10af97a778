"""The results files behind the README's tables (results/<task>.json): made by the shipped
checkpoints, complete, on seeds none of them trained on, and their table is what the trials
give."""

from __future__ import annotations

import pytest

from acp_drake.evaluation.policies import training_seeds
from acp_drake.evaluation.results_file import read_results
from acp_drake.evaluation.resume import file_digest
from acp_drake.evaluation.runner import trial_seeds
from acp_drake.evaluation.table import aggregate
from acp_drake.policy.checkpoint import load_checkpoint
from acp_drake.policy.config import VARIANTS
from acp_drake.policy.shipped import REPO_ROOT, shipped_policy_path

# (task, file, the variants it evaluated)
RESULTS_FILES = [("flip", "flip.json", VARIANTS), ("wipe", "wipe.json", VARIANTS)]


@pytest.fixture(params=RESULTS_FILES, ids=[name for _, name, _ in RESULTS_FILES])
def shipped(request):
    """(task, the file's results, the variants it should hold)."""
    task, name, variants = request.param
    return task, read_results(REPO_ROOT / "results" / name, task=task), variants


def test_the_results_are_of_the_shipped_checkpoints(shipped):
    task, results, variants = shipped
    assert results["policies"] == list(variants)
    for variant in variants:
        assert results["policy_sha256"][variant] == file_digest(
            shipped_policy_path(task, variant)), variant


def test_every_policy_ran_every_planned_trial_once(shipped):
    task, results, _ = shipped
    assert results["complete"]
    planned = {(p, s, seed) for p in results["policies"] for s in results["scenarios"]
               for seed in trial_seeds(task, s, results["seed_base"],
                                       results["trials_per_scenario"])}
    ran = [(t["policy_name"], t["scenario"], t["seed"]) for t in results["trials"]]
    assert len(ran) == len(set(ran)) and set(ran) == planned
    assert not any(str(t.get("failure") or "").startswith("crash") for t in results["trials"])


def test_no_trial_seed_was_trained_on(shipped):
    task, results, _ = shipped
    seeds = {t["seed"] for t in results["trials"]}
    for variant in results["policies"]:
        trained = training_seeds(load_checkpoint(shipped_policy_path(task, variant)))
        assert trained and not trained & seeds, variant


def test_the_table_is_what_the_trials_give(shipped):
    _, results, _ = shipped
    assert results["table"] == aggregate(results["trials"])


def test_the_files_say_where_they_ran(shipped):
    _, results, _ = shipped
    assert results["machine"]["cpu_capability"] and results["machine"]["torch"]
