"""The trained policies shipped under policies/<task>/: every one loads, its recorded
configuration is what `train` builds today from the shipped training file, and `evaluate`
runs one with the shipped name."""

from __future__ import annotations

import dataclasses as dc
import json
from types import SimpleNamespace

import pytest

from acp_drake.config import default_scenario_file, load_scenario
from acp_drake.dataset.labelling import load_label_settings
from acp_drake.evaluate import main as evaluate_main
from acp_drake.learning.labels import LabelConfig
from acp_drake.policy.checkpoint import load_checkpoint, load_policy
from acp_drake.policy.config import TASK_ARMS, VARIANTS, config_from_dict
from acp_drake.policy.shipped import SHIPPED_DIR, shipped_policy_path
from acp_drake.train import build_config

SHIPPED = sorted(SHIPPED_DIR.glob("*/*.pt"))


@pytest.mark.parametrize("task", ["flip", "wipe"])
def test_the_four_variants_are_shipped(task):
    for variant in VARIANTS:
        assert shipped_policy_path(task, variant).is_file(), variant


# The --scenario_text of each task's collection behind its shipped policies (README "Shipped
# policies"): the flipping teacher holds the item before letting go, the wiping cameras sit
# beside the tool.
COLLECTION_TEXT = {"flip": "{flip: {release_rest_time: 0.5}}",
                   "wipe": "{wipe: {calm_hold_touch: true, hold_touch_slow_zone: 0.0, "
                   "hold_touch_lead: 0.03, camera: {mount: [0.0, 0.06, 0.04, -0.64, 0.0, "
                   "3.1416]}}}"}


def expected_config(task: str, variant: str):
    """What `python -m acp_drake.train --task T --variant V --config policies/T/train.yaml`
    builds on a store collected with the task's cameras as the README's collection sets them."""
    scenario = load_scenario(filename=default_scenario_file(task, bimanual=True),
                             scenario_text=COLLECTION_TEXT[task])
    camera = getattr(scenario, task).camera
    width, height = camera.size
    args = SimpleNamespace(config=SHIPPED_DIR / task / "train.yaml", task=task,
                           variant=variant, epochs=None)
    layout = {"n_arms": TASK_ARMS[task], "n_cameras": TASK_ARMS[task],
              "image_size": [height, width], "camera_fov_deg": camera.fov_deg,
              "camera_mount": camera.mount}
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


@pytest.mark.parametrize(("task", "scenario", "duration"),
                         [("flip", "unseen_items", 1.0), ("wipe", "perturb_after_contact", 0.5)])
def test_evaluate_runs_a_shipped_policy_by_name(tmp_path, task, scenario, duration):
    out = tmp_path / "results.json"
    evaluate_main(["--task", task, "--policy", "acp", "--scenarios", scenario, "--trials", "1",
                   "--workers", "0", "--duration", str(duration), "--out", str(out)])
    results = json.loads(out.read_text())
    assert results["policies"] == ["acp"]
    assert results["policy_files"] == {"acp": f"policies/{task}/acp.pt"}  # the same everywhere
    (trial,) = results["trials"]
    assert trial["policy"] == f"policies/{task}/acp.pt"
    assert trial["scenario"] == scenario and trial["policy_name"] == "acp"
    assert 0.0 < trial["sim_time_s"] <= duration + 1e-9
    assert results["table"]["acp"]["overall"]["n"] == 1


@pytest.mark.parametrize("task", ["flip", "wipe"])
def test_the_two_baselines_are_one_network(task):
    """stiff and compliant are the same training executed at 5000 and 500 N/m (README)."""
    stiff, compliant = (load_checkpoint(shipped_policy_path(task, v))
                        for v in ("stiff", "compliant"))
    assert stiff["model"].keys() == compliant["model"].keys()
    assert all(stiff["model"][k].equal(compliant["model"][k]) for k in stiff["model"])
    assert compliant["config"] == {**stiff["config"], "variant": "compliant"}


@pytest.mark.parametrize("task", ["flip", "wipe"])
def test_the_labels_depart_from_the_paper_in_f_max_only(task):
    """policies/<task>/label.yaml (README "Item flipping", "Vase wiping"): the paper's rule,
    its ramp ending at 2 N instead of 5 N."""
    settings = load_label_settings(SHIPPED_DIR / task / "label.yaml")
    config = settings.default
    assert config.f_max == 2.0 and not settings.arms
    assert dc.replace(config, f_max=LabelConfig().f_max) == LabelConfig()


@pytest.mark.parametrize("task", ["flip", "wipe"])
def test_the_four_variants_saw_the_same_demonstrations(task):
    """The issue's "trained on the same data": one episode split of the same seeds, and the
    normaliser fitted on it is the same wherever two variants see the same quantity (pose for
    all; the spectrogram for acp and the baselines; the actions for acp and acp_conv)."""
    shared_with_acp = {"acp_conv": ["action_scale", "action_offset"],
                       "stiff": ["force_scale", "force_offset"],
                       "compliant": ["force_scale", "force_offset"]}
    acp = load_checkpoint(shipped_policy_path(task, "acp"))
    for variant, shared in shared_with_acp.items():
        record = load_checkpoint(shipped_policy_path(task, variant))
        for field in ("train_episodes", "val_episodes", "episode_seeds"):
            assert record["dataset"][field] == acp["dataset"][field], (variant, field)
        for key in ["pose_scale", "pose_offset", *shared]:
            assert record["normalizer"][key] == acp["normalizer"][key], (variant, key)
