"""The trained policies shipped under policies/<task>/: every one loads, its recorded
configuration is what `train` builds today from the shipped training file, and `evaluate`
runs one with the shipped name."""

from __future__ import annotations

import dataclasses as dc
import json
from types import SimpleNamespace

import pytest

from acp_drake.config import default_scenario_file, load_scenario
from acp_drake.evaluate import main as evaluate_main
from acp_drake.policy.checkpoint import load_checkpoint, load_policy
from acp_drake.policy.config import TASK_ARMS, VARIANTS, config_from_dict
from acp_drake.policy.shipped import SHIPPED_DIR, shipped_policy_path
from acp_drake.train import build_config

SHIPPED = sorted(SHIPPED_DIR.glob("*/*.pt"))


def test_the_four_flip_variants_are_shipped():
    for variant in VARIANTS:
        assert shipped_policy_path("flip", variant).is_file(), variant


def expected_config(task: str, variant: str):
    """What `python -m acp_drake.train --task T --variant V --config policies/T/train.yaml`
    builds on a store collected with the task's default cameras."""
    scenario = load_scenario(filename=default_scenario_file(task, bimanual=True))
    width, height = getattr(scenario, task).camera.size
    args = SimpleNamespace(config=SHIPPED_DIR / task / "train.yaml", task=task,
                           variant=variant, epochs=None)
    layout = {"n_arms": TASK_ARMS[task], "n_cameras": TASK_ARMS[task],
              "image_size": [height, width]}
    return build_config(args, layout)


@pytest.mark.parametrize("path", SHIPPED, ids=[f"{p.parent.name}/{p.stem}" for p in SHIPPED])
def test_shipped_checkpoint_loads_and_matches_the_code(path):
    task, variant = path.parent.name, path.stem
    record = load_checkpoint(path)
    recorded = config_from_dict(record["config"])
    assert (recorded.task, recorded.variant) == (task, variant)
    assert dc.asdict(recorded) == dc.asdict(expected_config(task, variant))
    assert record["dataset"]["fingerprint"]  # trained on a real store, which it names
    policy = load_policy(path)  # strict: every tensor matches the architecture
    assert policy.config.predicts_stiffness == (variant in ("acp", "acp_conv"))
    assert not policy.training


def test_evaluate_runs_a_shipped_policy_by_name(tmp_path):
    out = tmp_path / "results.json"
    evaluate_main(["--task", "flip", "--policy", "acp", "--scenarios", "unseen_items",
                   "--trials", "1", "--workers", "0", "--duration", "1.0", "--out", str(out)])
    results = json.loads(out.read_text())
    assert results["policies"] == ["acp"]
    assert results["policy_files"] == {"acp": "policies/flip/acp.pt"}  # the same everywhere
    (trial,) = results["trials"]
    assert trial["policy"] == "policies/flip/acp.pt"
    assert trial["scenario"] == "unseen_items" and trial["policy_name"] == "acp"
    assert 0.0 < trial["sim_time_s"] <= 1.0 + 1e-9
    assert results["table"]["acp"]["overall"]["n"] == 1
