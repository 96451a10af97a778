"""Compliance labels for every episode of a store (REFERENCE.md section 1, via
acp_drake.learning.labels): per arm and robot sample, the stiffness and the virtual target.

The wrench (sensor rate) is filtered at its own timestamps and interpolated to the pose times
(robot rate) inside compute_labels; both streams share the simulation clock. Rerunning replaces
the labels; the label parameters and the code version are stored in the episode's `labels`
attribute. The settings may label an arm with parameters of its own (LabelSettings.arms).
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


@dc.dataclass
class LabelSettings:
    """A store's label settings: the LabelConfig of every arm, and those of the arms (by index)
    labelled otherwise, e.g. the wiping task's holding arm (arm 1) on its own force ramp."""

    default: LabelConfig = dc.field(default_factory=LabelConfig)
    arms: dict[int, LabelConfig] = dc.field(default_factory=dict)

    def for_arm(self, i: int) -> LabelConfig:
        """The settings arm `i` is labelled with."""
        return self.arms.get(i, self.default)


# Per-arm settings may change the ramp and the filter, not what a label is.
ARM_FIXED_FIELDS = ("six_d", "characteristic_length")


def load_label_settings(path: Path | None = None, six_d: bool | None = None) -> LabelSettings:
    """LabelSettings from a YAML mapping of LabelConfig fields (defaults: REFERENCE.md section
    1) and an optional `arms` mapping of arm index to the fields that arm sets on top of them;
    `six_d` overrides the file; each arm's settings checked on a tiny input."""
    default, arms = LabelConfig(), {}
    if path is not None:
        data = _read_mapping(Path(path))
        per_arm = data.pop("arms", None) or {}
        default = dc.replace(default, **_typed_fields(data, default, path))
        if not isinstance(per_arm, dict):
            raise UserError(f"{path}: arms must map an arm index to label settings, "
                            f"got {per_arm!r}")
        for index, fields in per_arm.items():
            if not isinstance(index, int) or isinstance(index, bool) or index < 0:
                raise UserError(f"{path}: arms: {index!r} is not an arm index (0, 1, ...)")
            if not isinstance(fields, dict):
                raise UserError(f"{path}: arms: {index}: expected a mapping of LabelConfig "
                                f"fields, got {fields!r}")
            fixed = sorted(set(fields) & set(ARM_FIXED_FIELDS))
            if fixed:
                raise UserError(f"{path}: arms: {index}: {', '.join(fixed)} must be the same "
                                "for every arm")
            arms[index] = dc.replace(default, **_typed_fields(fields, default, path))
    if six_d is not None:
        default = dc.replace(default, six_d=six_d)
        arms = {i: dc.replace(c, six_d=six_d) for i, c in arms.items()}
    settings = LabelSettings(default, arms)
    pose = np.tile([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], (2, 1))
    for i, config in [(None, default), *arms.items()]:
        try:
            compute_labels(pose, [0.0, 1.0], np.zeros((2, 6)), [0.0, 1.0], config)
        except ValueError as e:
            where = "" if i is None else f" of arm {i}"
            raise UserError(f"label configuration{where}: {e}") from None
    return settings


def _read_mapping(path: Path) -> dict[str, Any]:
    """The YAML mapping of a label-configuration file."""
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
    return data


def _typed_fields(data: dict[str, Any], defaults: LabelConfig, path: Path) -> dict[str, Any]:
    """The LabelConfig fields `data` sets, typed like the defaults."""
    fields = {}
    for name, value in data.items():
        if not hasattr(defaults, name):
            known = ", ".join(f.name for f in dc.fields(LabelConfig))
            raise UserError(f"{path}: unknown label setting {name!r} (known: {known}, arms)")
        kind = type(getattr(defaults, name))
        if kind is float and isinstance(value, int | float) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kind):
            raise UserError(f"{path}: {name} must be a {kind.__name__}, got {value!r}")
        fields[name] = value
    return fields


def label_attrs(settings: LabelSettings) -> dict[str, Any]:
    """What the episode's `labels` attribute records: the default settings' fields, the
    per-arm settings under `arms` (keyed by the arm's index as text) where there are any."""
    attrs: dict[str, Any] = dc.asdict(settings.default)
    if settings.arms:
        attrs["arms"] = {str(i): dc.asdict(c) for i, c in sorted(settings.arms.items())}
    return {**attrs, "code_version": code_version()}


def settings_from_attrs(attrs: dict[str, Any]) -> LabelSettings:
    """The LabelSettings an episode's `labels` attribute records (label_attrs' inverse)."""
    def config(record: dict[str, Any]) -> LabelConfig:
        return LabelConfig(**{f.name: record[f.name] for f in dc.fields(LabelConfig)
                              if f.name in record})
    return LabelSettings(config(attrs), {int(i): config(c)
                                         for i, c in attrs.get("arms", {}).items()})


INPUTS = (layout.ROBOT_TIME, layout.POSE, layout.WRENCH_TIME, layout.WRENCH)  # what labels read


def arm_labels(arm: dict[str, np.ndarray], config: LabelConfig) -> dict[str, np.ndarray]:
    """{stiffness (N,), virtual_target (N, 7)} of one arm's INPUTS (raises ValueError on
    streams compute_labels rejects)."""
    labels = compute_labels(arm[layout.POSE], arm[layout.ROBOT_TIME], arm[layout.WRENCH],
                            arm[layout.WRENCH_TIME], config)
    return {layout.STIFFNESS: labels["stiffness"],
            layout.VIRTUAL_TARGET: labels["virtual_target"]}


def arms_labels(arms: list[dict[str, np.ndarray]],
                settings: LabelSettings) -> list[dict[str, np.ndarray]]:
    """arm_labels of every arm, each with its own settings (ValueError where the settings
    name an arm the episode does not have)."""
    missing = sorted(i for i in settings.arms if i >= len(arms))
    if missing:
        raise ValueError(f"the label settings name arm {missing[0]}, but the episode has "
                         f"{len(arms)} arm{'s' if len(arms) != 1 else ''}")
    return [arm_labels(arm, settings.for_arm(i)) for i, arm in enumerate(arms)]


def episode_labels(episode: Episode,
                   settings: LabelSettings | LabelConfig) -> list[dict[str, np.ndarray]]:
    """arms_labels of an episode in memory."""
    return arms_labels([{key: getattr(arm, key) for key in INPUTS} for arm in episode.arms],
                       as_settings(settings))


def as_settings(settings: LabelSettings | LabelConfig) -> LabelSettings:
    """One LabelConfig as the settings of every arm; LabelSettings as they are."""
    return LabelSettings(settings) if isinstance(settings, LabelConfig) else settings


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


def label_store(path: Path, settings: LabelSettings | LabelConfig,
                names: list[str] | None = None, progress: bool = True) -> LabelReport:
    """Compute and store the labels of the episodes `names` (default: all) of the store."""
    path = Path(path)
    settings = as_settings(settings)
    store.open_store(path)
    attrs = label_attrs(settings)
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
                labels = arms_labels(arms, settings)
            except ValueError as e:
                raise store.EpisodeError(path, name, f"cannot be labelled: {e}") from None
            computing += time.perf_counter() - t0
            store.write_labels(path, name, labels, attrs)
            n_pose += sum(arm[layout.ROBOT_TIME].size for arm in arms)
            n_wrench += sum(arm[layout.WRENCH_TIME].size for arm in arms)
    return LabelReport(len(names), n_pose, n_wrench, time.perf_counter() - start, computing)
