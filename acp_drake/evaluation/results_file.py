"""Reading an `evaluate` results file back (for `compare` and the bench scripts): its JSON
with the list of trial summaries, or a one-line UserError for a file that is not one."""

from __future__ import annotations

import json
from pathlib import Path

from acp_drake.errors import UserError

TRIAL_FIELDS = ("policy_name", "scenario", "seed", "success")  # what every summary has


def read_results(path: Path, task: str | None = None) -> dict:
    """The results file at `path`: a dict whose `trials` is a list of summaries that each
    have TRIAL_FIELDS. UserError if it cannot be read, is not such a file, or (with `task`)
    is another task's."""
    try:
        results = json.loads(Path(path).read_text())
        trials = results["trials"]
        if not isinstance(trials, list):
            raise TypeError("`trials` is not a list")
        for trial in trials:
            missing = [f for f in TRIAL_FIELDS if f not in trial]
            if missing:
                raise KeyError(f"a trial lacks {', '.join(missing)}")
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise UserError(f"cannot read the trials of {path} ({e})") from None
    if task is not None and results.get("task") != task:
        raise UserError(f"{path} is a results file of task {results.get('task')!r}, "
                        f"not {task!r}")
    return results
