"""Where the shipped, trained checkpoints live: `policies/<task>/<variant>.pt` at the
repository root, one per task and variant (the names `evaluate --policy` accepts)."""

from __future__ import annotations

from pathlib import Path

from acp_drake.config import REPO_ROOT, TASKS
from acp_drake.errors import UserError
from acp_drake.policy.config import VARIANTS

SHIPPED_DIR = REPO_ROOT / "policies"


def repo_relative(path: str | Path) -> str:
    """`path` relative to the repository root when it lies inside it (a shipped policy), else
    as given: what summaries and results files record, the same on every machine."""
    try:
        return str(Path(path).resolve().relative_to(REPO_ROOT.resolve()))
    except ValueError:
        return str(path)


def shipped_policy_path(task: str, variant: str) -> Path:
    """The shipped checkpoint of `variant` for `task` (whether or not it exists yet)."""
    if task not in TASKS:
        raise UserError(f"unknown task {task!r} (choose from {', '.join(TASKS)})")
    if variant not in VARIANTS:
        raise UserError(f"unknown variant {variant!r} (choose from {', '.join(VARIANTS)})")
    return SHIPPED_DIR / task / f"{variant}.pt"


def require_shipped_policy(task: str, variant: str) -> Path:
    """The shipped checkpoint's path; a UserError saying how to train it when it is missing."""
    path = shipped_policy_path(task, variant)
    if not path.is_file():
        raise UserError(f"no shipped {variant} policy for {task}: {path} is missing; train it "
                        f"with `python -m acp_drake.train --task {task} --data DATA.zarr "
                        f"--variant {variant} --out runs/{variant}` and `python -m "
                        f"acp_drake.export runs/{variant}/policy.pt {path}`")
    return path


def policy_file(policy: str, task: str) -> Path:
    """The checkpoint that `--policy` names: a shipped variant's (acp, acp_conv, stiff,
    compliant; a UserError saying how to train it when it is missing) or the PATH as given."""
    return require_shipped_policy(task, policy) if policy in VARIANTS else Path(policy)
