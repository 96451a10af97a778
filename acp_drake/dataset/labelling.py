"""Compliance labels for every episode of a store (REFERENCE.md section 1, via
acp_drake.learning.labels): per arm and robot sample, the stiffness and the virtual target.

The wrench (sensor rate) is filtered at its own timestamps and interpolated to the pose times
(robot rate) inside compute_labels; both streams share the simulation clock. Rerunning replaces
the labels; the label parameters and the code version are stored in the episode's `labels`
attribute.
"""

from __future__ import annotations

import dataclasses as dc
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from tqdm import tqdm

from acp_drake.dataset import layout, store
from acp_drake.dataset.provenance import code_version
from acp_drake.dataset.streams import Episode
from acp_drake.errors import UserError
from acp_drake.learning.labels import LabelConfig, compute_labels


def load_label_config(path: Path | None = None, six_d: bool | None = None) -> LabelConfig:
    """LabelConfig from a YAML mapping of its fields (defaults: REFERENCE.md section 1), with
    `six_d` overriding the file; checked on a tiny input."""
    config = LabelConfig()
    if path is not None:
        config = dc.replace(config, **_read_fields(Path(path), config))
    if six_d is not None:
        config = dc.replace(config, six_d=six_d)
    pose = np.tile([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], (2, 1))
    try:
        compute_labels(pose, [0.0, 1.0], np.zeros((2, 6)), [0.0, 1.0], config)
    except ValueError as e:
        raise UserError(f"label configuration: {e}") from None
    return config


def _read_fields(path: Path, defaults: LabelConfig) -> dict[str, Any]:
    """The fields a label-configuration YAML file sets, typed like the defaults."""
    if not path.is_file():
        raise UserError(f"label configuration not found: {path}")
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as e:
        raise UserError(f"malformed label configuration ({path}): "
                        f"{str(e).splitlines()[0]}") from None
    if not isinstance(data, dict):
        raise UserError(f"malformed label configuration ({path}): expected a mapping of "
                        "LabelConfig fields")
    fields = {}
    for name, value in data.items():
        if not hasattr(defaults, name):
            known = ", ".join(f.name for f in dc.fields(LabelConfig))
            raise UserError(f"{path}: unknown label setting {name!r} (known: {known})")
        kind = type(getattr(defaults, name))
        if kind is float and isinstance(value, int | float) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kind):
            raise UserError(f"{path}: {name} must be a {kind.__name__}, got {value!r}")
        fields[name] = value
    return fields


def label_attrs(config: LabelConfig) -> dict[str, Any]:
    """What the episode's `labels` attribute records."""
    return {**dc.asdict(config), "code_version": code_version()}


INPUTS = (layout.ROBOT_TIME, layout.POSE, layout.WRENCH_TIME, layout.WRENCH)  # what labels read


def arm_labels(arm: dict[str, np.ndarray], config: LabelConfig) -> dict[str, np.ndarray]:
    """{stiffness (N,), virtual_target (N, 7)} of one arm's INPUTS (raises ValueError on
    streams compute_labels rejects)."""
    labels = compute_labels(arm[layout.POSE], arm[layout.ROBOT_TIME], arm[layout.WRENCH],
                            arm[layout.WRENCH_TIME], config)
    return {layout.STIFFNESS: labels["stiffness"],
            layout.VIRTUAL_TARGET: labels["virtual_target"]}


def episode_labels(episode: Episode, config: LabelConfig) -> list[dict[str, np.ndarray]]:
    """arm_labels of every arm of an episode in memory."""
    return [arm_labels({key: getattr(arm, key) for key in INPUTS}, config)
            for arm in episode.arms]


@dc.dataclass
class LabelReport:
    """What `label_store` did."""

    episodes: int
    pose_samples: int
    wrench_samples: int
    wall_time_s: float  # reading, labelling and writing
    compute_time_s: float  # labelling alone

    def line(self) -> str:
        """One line for the terminal."""
        rate = self.wrench_samples / self.wall_time_s if self.wall_time_s > 0 else 0.0
        return (f"labelled {self.episodes} episodes ({self.pose_samples} robot samples, "
                f"{self.wrench_samples} wrench samples) in {self.wall_time_s:.2f} s: "
                f"{rate:.3g} wrench samples/s end to end, "
                f"{self.compute_time_s:.2f} s computing")


def label_store(path: Path, config: LabelConfig, names: list[str] | None = None,
                progress: bool = True) -> LabelReport:
    """Compute and store the labels of the episodes `names` (default: all) of the store."""
    path = Path(path)
    store.open_store(path)
    attrs = label_attrs(config)
    start = time.perf_counter()
    computing = 0.0
    n_pose = n_wrench = 0
    with store.store_lock(path):
        names = store.list_episodes(path) if names is None else names
        for name in tqdm(names, desc="labelling", unit="episode",
                         disable=None if progress else True):
            _, arms = store.read_arms(path, name, INPUTS)
            t0 = time.perf_counter()
            try:
                labels = [arm_labels(arm, config) for arm in arms]
            except ValueError as e:
                raise store.EpisodeError(path, name, f"cannot be labelled: {e}") from None
            computing += time.perf_counter() - t0
            store.write_labels(path, name, labels, attrs)
            n_pose += sum(arm[layout.ROBOT_TIME].size for arm in arms)
            n_wrench += sum(arm[layout.WRENCH_TIME].size for arm in arms)
    return LabelReport(len(names), n_pose, n_wrench, time.perf_counter() - start, computing)
