"""Which checkpoints an evaluation runs (`--policy PATH|VARIANT|all`), checked before any
trial starts: the right task, and no trial seed among the seeds it was trained on."""

from __future__ import annotations

import dataclasses as dc
from collections.abc import Iterable
from pathlib import Path

from acp_drake.errors import UserError
from acp_drake.policy.config import VARIANTS
from acp_drake.policy.shipped import policy_file


@dc.dataclass(frozen=True)
class PolicyEntry:
    """A policy under evaluation: its name in the results and its checkpoint file."""

    name: str  # a variant ("acp") or the path as given
    path: Path


def resolve_policies(task: str, spec: str) -> list[PolicyEntry]:
    """`all` (the four shipped variants), or comma-separated variant names and checkpoint
    paths; a missing shipped checkpoint or file is a UserError."""
    names = list(VARIANTS) if spec == "all" else [s for s in spec.split(",") if s]
    if not names:
        raise UserError("--policy is empty (give a checkpoint PATH, a variant or all)")
    entries = []
    for name in dict.fromkeys(names):
        if name in VARIANTS or Path(name).is_file():
            entries.append(PolicyEntry(name, policy_file(name, task)))
        else:
            raise UserError(f"--policy {name}: neither a checkpoint file nor a variant (choose "
                            f"from {', '.join(VARIANTS)}, all, or give a PATH)")
    return entries


def training_seeds(record: dict) -> set[int] | None:
    """The seeds of the episodes the checkpoint was trained (and validated) on, or None when
    they cannot be known: from `dataset.episode_seeds` when the checkpoint records them, else
    from the episodes' `seed` attributes in the training store, if it is still there."""
    dataset = record.get("dataset") or {}
    if dataset.get("episode_seeds") is not None:
        return {int(s) for s in dataset["episode_seeds"]}
    names = list(dataset.get("train_episodes", [])) + list(dataset.get("val_episodes", []))
    path = dataset.get("path")
    if not names or not path or not Path(path).is_dir():
        return None
    try:
        import zarr

        root = zarr.open_group(str(path), mode="r")
        seeds = [root[name].attrs.get("seed") for name in names]
    except Exception:  # a moved, changed or damaged store: the seeds are unknown
        return None
    return None if any(s is None for s in seeds) else {int(s) for s in seeds}


def check_policy(entry: PolicyEntry, task: str, seeds: Iterable[int]) -> None:
    """UserError if the checkpoint is unreadable, of another task, or was trained on any of
    `seeds` (an evaluation must run on unseen episodes)."""
    from acp_drake.policy.checkpoint import load_checkpoint  # torch only once needed

    record = load_checkpoint(entry.path)
    trained_for = (record.get("config") or {}).get("task")
    if trained_for != task:
        raise UserError(f"{entry.path} is a {trained_for} policy, not {task}")
    trained = training_seeds(record)
    overlap = sorted(trained & set(seeds)) if trained else []
    if overlap:
        raise UserError(f"{entry.name}: {len(overlap)} trial seed(s) were training episodes' "
                        f"seeds (e.g. {overlap[0]}); choose another --seed-base")
