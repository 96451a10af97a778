"""Labelling a store (acp_drake.dataset.labelling, `python -m acp_drake.label`): the closed-form
labels of synthetic episodes with a known push, in the right frame; idempotent reruns; the 6-D
option; an arm's own settings; the plots; one-line errors with exit status 2."""

from __future__ import annotations

import dataclasses as dc
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import zarr

from acp_drake.control.rotations import quat_to_matrix
from acp_drake.dataset import store
from acp_drake.dataset.labelling import (
    LabelSettings,
    label_store,
    load_label_settings,
    settings_from_attrs,
)
from acp_drake.errors import UserError
from acp_drake.label import main as label_main
from acp_drake.learning.labels import LabelConfig
from tests.dataset_helpers import make_store, synthetic_episode

K_MAX, K_MIN, F_MIN, F_MAX = 5000.0, 200.0, 0.5, 5.0


def rotation(axis: list[float], angle: float) -> np.ndarray:
    """R = exp(angle [axis]x)."""
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    A = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * A + (1 - np.cos(angle)) * A @ A


def k_closed_form(f: float) -> float:
    """The paper's piecewise rule with REFERENCE.md's numbers."""
    if f < F_MIN:
        return K_MAX
    if f > F_MAX:
        return K_MIN
    return K_MAX + (f - F_MIN) / (F_MAX - F_MIN) * (K_MIN - K_MAX)


def constant_push(R_WT: np.ndarray, wrench_T: np.ndarray, n_arms: int = 1):
    rng = np.random.default_rng(1)
    return synthetic_episode(rng, duration=3.0, n_arms=n_arms, R_WT=R_WT,
                             wrench=lambda t: np.tile(wrench_T, (t.size, 1)))


def read_labels(path: Path, name: str = "episode_0000", arm: int = 0):
    group = zarr.open_group(path / name, mode="r")
    return (group[f"robot{arm}/stiffness"][...], group[f"robot{arm}/virtual_target"][...],
            group[f"robot{arm}/pose"][...], dict(group.attrs))


@pytest.mark.parametrize("R_WT", [np.eye(3), rotation([1.0, -2.0, 0.5], 2.1)],
                         ids=["aligned", "rotated"])
def test_a_constant_push_gets_the_closed_form_labels(tmp_path: Path, R_WT) -> None:
    wrench_T = np.array([1.2, -0.8, 2.5, 0.01, 0.0, -0.02])  # environment on tool, tool frame
    path = make_store(tmp_path / "d.zarr", [constant_push(R_WT, wrench_T)])
    report = label_store(path, LabelConfig(), progress=False)
    assert report.episodes == 1 and report.wrench_samples == 3000
    k, target, pose, attrs = read_labels(path)
    f_world = -R_WT @ wrench_T[:3]  # what the tool exerts on the world, in world
    k_expected = k_closed_form(float(np.linalg.norm(f_world)))
    assert 200.0 < k_expected < 5000.0  # on the linear part of the rule
    np.testing.assert_allclose(k, k_expected, rtol=1e-12)
    np.testing.assert_allclose(target[:, :3], pose[:, :3] + f_world / k_expected, atol=1e-12)
    np.testing.assert_array_equal(target[:, 3:], pose[:, 3:])  # orientation kept
    # The offset is along the world force, not the tool-frame one (differs when rotated).
    assert attrs["labels"]["k_max"] == K_MAX and attrs["labels"]["six_d"] is False
    assert "code_version" in attrs["labels"]


def test_below_f_min_the_virtual_target_is_the_pose(tmp_path: Path) -> None:
    R = rotation([0.0, 1.0, 1.0], 0.7)
    path = make_store(tmp_path / "d.zarr", [constant_push(R, np.array([0.3, 0.2, -0.1, 0, 0,
                                                                      0]))])
    label_store(path, LabelConfig(), progress=False)
    k, target, pose, _ = read_labels(path)
    np.testing.assert_array_equal(k, K_MAX)
    np.testing.assert_array_equal(target, pose)


def test_the_moving_average_is_centred_and_unbiased_at_the_ends(tmp_path: Path) -> None:
    # A force ramping linearly in time: a centred average of a line is the line itself, at
    # the ends too (a zero-padded box would halve it there, a causal one would lag).
    ramp = lambda t: np.stack([0.0 * t, 0.0 * t, 1.0 + 2.0 * t, 0 * t, 0 * t, 0 * t], axis=-1)  # noqa: E731
    episode = synthetic_episode(np.random.default_rng(2), duration=3.0, n_arms=1, wrench=ramp)
    path = make_store(tmp_path / "d.zarr", [episode])
    label_store(path, LabelConfig(), progress=False)
    k, target, pose, _ = read_labels(path)
    t = episode.arms[0].time
    f = 1.0 + 2.0 * t  # |f| at the pose times, exactly
    expected_k = np.array([k_closed_form(x) for x in f])
    np.testing.assert_allclose(k, expected_k, rtol=1e-9)
    np.testing.assert_allclose(target[:, 2], pose[:, 2] - f / expected_k, atol=1e-9)


def test_relabelling_replaces_the_labels_and_the_6d_variant(tmp_path: Path) -> None:
    wrench_T = np.array([0.0, 0.0, 3.0, 0.0, 0.02, 0.0])
    path = make_store(tmp_path / "d.zarr", [constant_push(np.eye(3), wrench_T, n_arms=2)] * 2)
    label_store(path, LabelConfig(), progress=False)
    first = read_labels(path, "episode_0001", arm=1)
    label_store(path, LabelConfig(), progress=False)  # idempotent
    again = read_labels(path, "episode_0001", arm=1)
    np.testing.assert_array_equal(first[0], again[0])
    np.testing.assert_array_equal(first[1], again[1])
    six_d = dc.replace(LabelConfig(), six_d=True, k_min=300.0)
    label_store(path, six_d, progress=False)
    k, target, pose, attrs = read_labels(path, "episode_0001", arm=1)
    assert attrs["labels"]["six_d"] is True and attrs["labels"]["k_min"] == 300.0
    magnitude = np.hypot(3.0, 0.02 / 0.02)  # |(f, tau / L)|
    np.testing.assert_allclose(k, K_MAX + (magnitude - F_MIN) / (F_MAX - F_MIN) * (300 - K_MAX))
    R_delta = quat_to_matrix(target[0, 3:]) @ quat_to_matrix(pose[0, 3:]).T
    assert not np.allclose(R_delta, np.eye(3))  # the torque turns the virtual target
    assert store.check_episode(path, "episode_0001", deep=True)["labels"]["six_d"] is True


def test_an_interrupted_relabelling_leaves_the_episode_unlabelled(tmp_path: Path,
                                                                 monkeypatch) -> None:
    path = make_store(tmp_path / "d.zarr", [constant_push(np.eye(3), np.ones(6))] * 2)
    label_store(path, LabelConfig(), progress=False)
    calls = []

    def crash(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:  # while writing the first episode's second array
            raise KeyboardInterrupt
        return original(*args, **kwargs)

    original = zarr.Array.__setitem__
    monkeypatch.setattr(zarr.Array, "__setitem__", crash)
    with pytest.raises(KeyboardInterrupt):
        label_store(path, dc.replace(LabelConfig(), k_min=300.0), progress=False)
    monkeypatch.undo()
    assert "labels" not in store.check_episode(path, "episode_0000")
    assert store.check_episode(path, "episode_0001")["labels"]["k_min"] == 200.0
    label_store(path, LabelConfig(), progress=False)  # a rerun repairs it
    assert "labels" in store.check_episode(path, "episode_0000", deep=True)


def test_label_configuration_from_yaml(tmp_path: Path) -> None:
    good = tmp_path / "labels.yaml"
    good.write_text("k_min: 300\nwindow_s: 0.5\n")
    expected = dc.replace(LabelConfig(), k_min=300.0, window_s=0.5)
    assert load_label_settings(good) == LabelSettings(expected)
    assert load_label_settings(good, six_d=True).default.six_d
    good.write_text("f_max: 2\narms:\n  1: {f_max: 5, window_s: 0.5}\n")
    settings = load_label_settings(good, six_d=True)
    assert settings.default == dc.replace(LabelConfig(), f_max=2.0, six_d=True)
    assert settings.for_arm(0) == settings.default
    assert settings.for_arm(1) == dc.replace(LabelConfig(), window_s=0.5, six_d=True)
    for text, message in (("k_min: 9000\n", "k_min"), ("stiff: 3\n", "unknown label setting"),
                          ("k_min: [1]\n", "must be a float"), ("[1, 2", "malformed"),
                          ("arms: {1: {k_min: 9000}}\n", "label configuration of arm 1"),
                          ("arms: {one: {f_max: 3}}\n", "not an arm index"),
                          ("arms: [1]\n", "arms must map"),
                          ("arms: {1: 3}\n", "arms: 1: expected a mapping"),
                          ("arms: {1: {six_d: true}}\n", "same for every arm"),
                          ("arms: {1: {stiff: 3}}\n", "unknown label setting")):
        good.write_text(text)
        with pytest.raises(UserError, match=message):
            load_label_settings(good)


def test_an_arm_with_its_own_settings_gets_its_own_labels(tmp_path: Path) -> None:
    """The wiping task's holding arm (arm 1) on its own force ramp: arm 0 keeps the default
    settings, arm 1 gets the closed form of its own, and the episode records both."""
    wrench_T = np.array([0.0, 0.0, 3.0, 0.0, 0.0, 0.0])  # |f| = 3 N: on both ramps below
    path = make_store(tmp_path / "d.zarr", [constant_push(np.eye(3), wrench_T, n_arms=2)])
    settings = LabelSettings(dc.replace(LabelConfig(), f_max=4.0), {1: LabelConfig()})
    label_store(path, settings, progress=False)
    k0, *_ = read_labels(path, arm=0)
    k1, _, _, attrs = read_labels(path, arm=1)
    np.testing.assert_allclose(k0, K_MAX + (3.0 - F_MIN) / (4.0 - F_MIN) * (K_MIN - K_MAX))
    np.testing.assert_allclose(k1, k_closed_form(3.0))
    assert attrs["labels"]["f_max"] == 4.0 and attrs["labels"]["arms"]["1"]["f_max"] == F_MAX
    assert settings_from_attrs(attrs["labels"]) == settings
    label_main([str(path), "--plot", "0", "--out", str(tmp_path / "figures")])  # stored ones
    assert len(list((tmp_path / "figures").iterdir())) == 3
    one_arm = make_store(tmp_path / "one.zarr", [constant_push(np.eye(3), wrench_T)])
    with pytest.raises(store.EpisodeError, match="name arm 1, but the episode has 1 arm"):
        label_store(one_arm, settings, progress=False)
    assert "labels" not in store.check_episode(one_arm, "episode_0000")


def test_plots_are_written(tmp_path: Path, capsys) -> None:
    wrench_T = np.array([0.5, 1.0, 4.0, 0.0, 0.0, 0.0])
    path = make_store(tmp_path / "d.zarr", [constant_push(rotation([1, 0, 0], 0.4), wrench_T,
                                                          n_arms=2)])
    out = tmp_path / "figures"
    label_main([str(path), "--plot", "0", "--out", str(out)])  # unlabelled: computed
    names = sorted(p.name for p in out.iterdir())
    assert names == ["episode_0000_stiffness.png", "episode_0000_trajectory.png",
                     "episode_0000_wrench.png"]
    for p in out.iterdir():
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000
    assert "labels" not in store.check_episode(path, "episode_0000")  # plotting stores nothing
    capsys.readouterr()


def test_label_command_errors_are_one_line_with_status_2(tmp_path: Path, capsys) -> None:
    path = make_store(tmp_path / "d.zarr", [constant_push(np.eye(3), np.ones(6))] * 2)
    ok = subprocess.run([sys.executable, "-m", "acp_drake.label", str(path), "--six_d"],
                        capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0, ok.stderr
    assert "labelled 2 episodes" in ok.stdout
    (path / "episode_0001" / "robot0" / "time" / "zarr.json").unlink()
    cases = {
        "damaged": ([str(path)], "episode_0001: robot0/time is missing"),
        "plot-without-out": ([str(path), "--plot", "0"], "--plot needs --out"),
        "no-such-episode": ([str(path), "--plot", "7", "--out", str(tmp_path)],
                            "no episode '7'"),
        "no-store": ([str(tmp_path / "none.zarr")], "no dataset"),
        "bad-config": ([str(path), "--config", str(tmp_path / "missing.yaml")], "not found"),
    }
    for name, (args, message) in cases.items():
        with pytest.raises(SystemExit) as exit_:
            label_main(args)
        stderr = capsys.readouterr().err
        assert exit_.value.code == 2, (name, stderr)
        assert message in stderr and len(stderr.strip().splitlines()) == 1, (name, stderr)
