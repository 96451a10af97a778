"""Join whole stores into a new one (`python -m acp_drake.dataset merge OUT IN [IN ...]`), so
that a policy trains on several collections: their episodes, renumbered in the order given.

The inputs must record the same task, arms and wrist camera, and carry the same labels (the
same `LabelConfig`, or none), since one policy trains on the result. Two inputs may not hold
episodes of the same collection run (the same `collect` parameters): that is one collection
copied twice, not two. The new store is built under a temporary name beside OUT and renamed
when whole; the inputs are only read.
"""

from __future__ import annotations

import dataclasses as dc
import os
import shutil
from pathlib import Path
from typing import Any

from tqdm import tqdm

from acp_drake.dataset import layout, store
from acp_drake.errors import UserError


def _label_config(attrs: dict[str, Any]) -> dict[str, Any] | None:
    """The episode's label settings without the code version that wrote them."""
    labels = attrs.get(layout.LABELS_ATTR)
    return None if labels is None else {k: v for k, v in labels.items() if k != "code_version"}


@dc.dataclass
class _Input:
    """One store to merge, checked to be uniform within itself."""

    path: Path
    root: dict[str, Any]  # its root attributes
    names: list[str]  # its episodes, in order
    recording: tuple  # the arms and camera all its episodes share
    labels: dict[str, Any] | None  # the label settings all its episodes share
    runs: set[str]  # the collection runs behind its episodes and failed attempts


def _read_input(path: Path) -> _Input:
    """The store at `path`, UserError if it is empty or its episodes differ in camera or
    labels."""
    root = store.open_store(path)
    names = store.list_episodes(path)
    if not names:
        raise UserError(f"{path} holds no episodes")
    first = store.check_episode(path, names[0])
    recording, labels = layout.recorded_setup(first), _label_config(first)
    runs = set(root.get(layout.COLLECTION_ATTR, {}).get("runs", {}))
    for name in names:
        attrs = store.check_episode(path, name)
        if _label_config(attrs) != labels:
            raise UserError(f"{path}: {name} is labelled otherwise than {names[0]}; label the "
                            "store again with one config before merging")
        if layout.recorded_setup(attrs) != recording:
            raise UserError(f"{path}: {name} was recorded otherwise than {names[0]} (arms or "
                            "camera)")
        runs.add(attrs.get("collect", {}).get("run"))
    return _Input(path, root, names, recording, labels, runs - {None})


def merge_stores(out: Path, inputs: list[Path], progress: bool = True) -> int:
    """Write a new store at `out` holding every episode of `inputs` in order; return the
    episode count. UserError if `out` exists or the inputs cannot train one policy."""
    out = Path(out)
    if len(inputs) < 2:
        raise UserError("merge needs at least two stores")
    if out.exists():
        raise UserError(f"{out} exists; merge writes a new store")
    if not out.parent.is_dir():
        raise UserError(f"folder does not exist for {out}")
    if len({Path(p).resolve() for p in inputs}) < len(inputs):
        raise UserError("a store is named twice")
    stores = [_read_input(Path(p)) for p in inputs]
    first = stores[0]
    seen: set[str] = set()
    for other in stores:
        if other.root["task"] != first.root["task"]:
            raise UserError(f"{other.path} holds {other.root['task']!r} episodes, "
                            f"{first.path} {first.root['task']!r}")
        if other.recording != first.recording:
            raise UserError(f"{other.path} was recorded with (arms, camera size, field of "
                            f"view, mount) = {other.recording}, {first.path} with "
                            f"{first.recording}")
        if other.labels != first.labels:
            raise UserError(f"{other.path} is labelled with {other.labels}, {first.path} with "
                            f"{first.labels}; label both with one config before merging")
        if other.runs & seen:
            raise UserError(f"{other.path} holds episodes of collection run "
                            f"{sorted(other.runs & seen)[0]}, as an earlier store does: the "
                            "same collection twice")
        seen |= other.runs
    # the failed attempts of each run, so that a collect run resumes on the new store
    runs = {k: v for s in stores for k, v in s.root.get(layout.COLLECTION_ATTR, {})
            .get("runs", {}).items()}
    sources = [{"store": str(s.path), "episodes": len(s.names)} for s in stores]

    temp = out.parent / f"{layout.TEMP_PREFIX}{out.name}.{os.getpid()}"
    shutil.rmtree(temp, ignore_errors=True)
    total = sum(len(s.names) for s in stores)
    try:
        store.create_store(temp, first.root["task"])
        store.update_attrs(temp, set_={layout.COLLECTION_ATTR: {"runs": runs},
                                       "merged_from": sources})
        with tqdm(total=total, desc=f"merging into {out.name}", unit="episode",
                  disable=None if progress else True, dynamic_ncols=True) as bar:
            for index, (source, name) in enumerate((s, n) for s in stores for n in s.names):
                shutil.copytree(source.path / name, temp / layout.episode_name(index))
                bar.update()
        store.list_episodes(temp)  # contiguous, as a store must be
        os.rename(temp, out)
    except BaseException:
        shutil.rmtree(temp, ignore_errors=True)
        raise
    return total
