"""`python -m acp_drake.run --policy CHECKPOINT`: a trained policy drives the task's scene."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from acp_drake.policy.acp_policy import ACPPolicy
from acp_drake.policy.checkpoint import save_checkpoint
from acp_drake.run import default_policy, main
from acp_drake.tasks.outcome_watch import OutcomeWatch
from tests.policy_data import tiny_config


@pytest.fixture(scope="module")
def flip_checkpoint(tmp_path_factory):
    """An untrained tiny flip policy whose waypoints stay within millimetres of the tool."""
    policy = ACPPolicy(tiny_config("acp", "flip")).eval()
    policy.normalizer.fit(np.random.default_rng(0).uniform(-1e-3, 1e-3, (10, 16, 19)) +
                          np.r_[0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 1, 0, 3000],
                          np.zeros((10, 36)))
    path = tmp_path_factory.mktemp("policy") / "policy.pt"
    save_checkpoint(path, policy, final=True)
    return path


def test_checkpoint_runs_in_the_flip_scene(flip_checkpoint, tmp_path):
    summary_path = tmp_path / "summary.json"
    main(["--task", "flip", "--policy", str(flip_checkpoint), "--no-meshcat", "--duration",
          "0.35", "--summary", str(summary_path), "--camera_png", str(tmp_path / "cam.png"),
          "--stiffness_png", str(tmp_path / "k.png")])
    summary = json.loads(summary_path.read_text())
    assert summary["policy"] == str(flip_checkpoint)
    assert summary["policy_file"] == str(flip_checkpoint)
    assert summary["sim_time_s"] == pytest.approx(0.35)
    assert "success" in summary and "rotation_deg" in summary and "teacher_force_N" not in summary
    assert not summary["force_limit_tripped"]  # it holds the tool near where it started
    assert (tmp_path / "cam.png").stat().st_size > 100  # the policy's own 32 px camera
    plot = cv2.imread(str(tmp_path / "k.png"))
    assert plot is not None and plot.shape[0] > 200 and plot.std() > 10  # a drawn figure


def test_run_defaults_to_the_shipped_acp_policy_where_one_is_shipped(tmp_path, monkeypatch):
    assert default_policy("flip") == "acp"  # policies/<task>/acp.pt is in the repository
    assert default_policy("wipe") == "acp"
    monkeypatch.setattr("acp_drake.run.shipped_policy_path", lambda task, variant: tmp_path / "x")
    assert default_policy("wipe") == "teacher"


def test_outcome_watch_ends_on_success_held_or_a_trip():
    class Root:
        t = 0.0

        def get_time(self):
            return self.t

    root, watch = Root(), OutcomeWatch(arms=[], settle_time=1.0)
    outcomes = []
    for t, success in [(0.0, True), (0.8, True), (0.9, False), (1.0, True), (1.9, True),
                       (2.0, True)]:
        root.t = t
        outcomes.append(watch.finished(root, success))
    assert outcomes == [False, False, False, False, False, True]  # the break restarts the clock
    never = OutcomeWatch(arms=[], settle_time=-1.0)
    root.t = 100.0
    assert not never.finished(root, True) and not never.finished(root, True)
    tripped = OutcomeWatch(arms=[], settle_time=1.0)
    tripped.tripped = lambda root: True
    assert tripped.finished(root, False)


def test_checkpoint_of_the_other_task_is_a_user_error(flip_checkpoint, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--task", "wipe", "--policy", str(flip_checkpoint), "--no-meshcat"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "flip policy, not wipe" in err and len(err.splitlines()) == 1


def test_damaged_checkpoint_is_a_user_error(tmp_path, capsys):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(SystemExit) as exit_info:
        main(["--task", "flip", "--policy", str(bad), "--no-meshcat"])
    assert exit_info.value.code == 2
    assert "bad.pt" in capsys.readouterr().err
