"""Join whole stores into a new one (`python -m acp_drake.dataset merge OUT IN [IN ...]`), so
that a policy trains on several collections: their episodes, renumbered in the order given.

The inputs must record the same task, arms and wrist camera, and carry the same labels (the
same `LabelConfig`, or none), since one policy trains on the result. Two inputs may not hold
episodes of the same collection run (the same `collect` parameters): that is one collection
copied twice, not two. The new store is built under a temporary name beside OUT and renamed
when whole; the inputs are only read.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any

from tqdm import tqdm

from acp_drake.dataset import layout, store
from acp_drake.dataset.streams import jsonable
from acp_drake.errors import UserError


def _recording(attrs: dict[str, Any]) -> tuple:
    """What one policy needs all episodes to share: arms, camera size, field of view, mount."""
    return (int(attrs["n_arms"]), list(attrs["camera_size"]), *layout.recorded_camera(attrs))


def _label_config(attrs: dict[str, Any]) -> dict[str, Any] | None:
    """The episode's label settings without the code version that wrote them."""
    labels = attrs.get(layout.LABELS_ATTR)
    return None if labels is None else {k: v for k, v in labels.items() if k != "code_version"}


def _describe(path: Path) -> tuple[dict[str, Any], list[str], tuple, dict | None]:
    """(root attributes, episode names, recording, label settings) of one input, checked to be
    uniform within it."""
    root = store.open_store(path)
    names = store.list_episodes(path)
    if not names:
        raise UserError(f"{path} holds no episodes")
    first = store.check_episode(path, names[0])
    recording, labels = _recording(first), _label_config(first)
    for name in names[1:]:
        attrs = store.check_episode(path, name)
        if _label_config(attrs) != labels:
            raise UserError(f"{path}: {name} is labelled otherwise than {names[0]}; label the "
                            "store again with one config before merging")
        if _recording(attrs) != recording:
            raise UserError(f"{path}: {name} was recorded otherwise than {names[0]} (arms or "
                            "camera)")
    return root, names, recording, labels


def merge_stores(out: Path, inputs: list[Path], progress: bool = True) -> int:
    """Write a new store at `out` holding every episode of `inputs` in order; return the
    episode count. UserError if `out` exists or the inputs cannot train one policy."""
    out, inputs = Path(out), [Path(p) for p in inputs]
    if len(inputs) < 2:
        raise UserError("merge needs at least two stores")
    if out.exists():
        raise UserError(f"{out} exists; merge writes a new store")
    if not out.parent.is_dir():
        raise UserError(f"folder does not exist for {out}")
    if len({p.resolve() for p in inputs}) < len(inputs):
        raise UserError("a store is named twice")
    described = [_describe(p) for p in inputs]
    task = described[0][0]["task"]
    recording, labels = described[0][2], described[0][3]
    for path, (root, _, other_recording, other_labels) in zip(inputs, described, strict=True):
        if root["task"] != task:
            raise UserError(f"{path} holds {root['task']!r} episodes, {inputs[0]} {task!r}")
        if other_recording != recording:
            raise UserError(f"{path} was recorded with (arms, camera size, field of view, "
                            f"mount) = {other_recording}, {inputs[0]} with {recording}")
        if other_labels != labels:
            raise UserError(f"{path} is labelled with {other_labels}, {inputs[0]} with "
                            f"{labels}; label both with one config before merging")
    seen: set[str] = set()  # collection runs, from the episodes and the failed attempts
    runs: dict[str, Any] = {}  # the failed attempts of each run, so that collect resumes
    for path, (root, names, _, _) in zip(inputs, described, strict=True):
        own_runs = root.get(layout.COLLECTION_ATTR, {}).get("runs", {})
        own = {store.check_episode(path, n).get("collect", {}).get("run") for n in names}
        own = (own | set(own_runs)) - {None}
        if own & seen:
            raise UserError(f"{path} holds episodes of collection run {sorted(own & seen)[0]},"
                            " as an earlier store does: the same collection twice")
        seen |= own
        runs.update(own_runs)

    temp = out.parent / f"{layout.TEMP_PREFIX}{out.name}.{os.getpid()}"
    shutil.rmtree(temp, ignore_errors=True)
    store.create_store(temp, task)
    sources = [{"store": str(p), "episodes": len(d[1])} for p, d in zip(inputs, described,
                                                                         strict=True)]
    store.update_attrs(temp, set_={layout.COLLECTION_ATTR: {"runs": runs},
                                   "merged_from": jsonable(sources)})
    total = sum(len(d[1]) for d in described)
    try:
        with tqdm(total=total, desc=f"merging into {out.name}", unit="episode",
                  disable=None if progress else True, dynamic_ncols=True) as bar:
            index = 0
            for path, (_, names, _, _) in zip(inputs, described, strict=True):
                for name in names:
                    shutil.copytree(path / name, temp / layout.episode_name(index))
                    index += 1
                    bar.update()
        store.list_episodes(temp)  # contiguous, as a store must be
        os.rename(temp, out)
    except BaseException:
        shutil.rmtree(temp, ignore_errors=True)
        raise
    return total
