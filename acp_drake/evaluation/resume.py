"""Finished trials kept across an interrupted evaluation: while it runs, `evaluate` saves
every finished trial in a partial results file beside `--out`; `--resume` reads that file (or
an earlier complete `--out`) and runs only the trials it lacks."""

from __future__ import annotations

import hashlib
from collections.abc import Iterable
from pathlib import Path

from acp_drake.errors import UserError
from acp_drake.evaluation.results_file import read_results
from acp_drake.evaluation.runner import Trial

# What must be equal for an earlier file's trials to be the trials this evaluation would run.
SETUP_FIELDS = ("task", "seed_base", "duration_s", "policy_settle_time_s")


def partial_path(out: Path) -> Path:
    """Where the finished trials of an evaluation that writes `out` are saved while it runs:
    results.json -> results.partial.json."""
    return out.with_name(f"{out.stem}.partial{out.suffix or '.json'}")


def file_digest(path: Path) -> str:
    """The SHA-256 of a checkpoint file: a resumed trial must come from the same weights."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def trial_key(policy_name: str, scenario: str, seed: int) -> tuple[str, str, int]:
    """What identifies a trial within one evaluation's setup."""
    return policy_name, scenario, int(seed)


def finished_trials(source: Path, setup: dict,
                    planned: Iterable[Trial]) -> tuple[list[dict], dict]:
    """The summaries in an earlier results file `source` that are trials of `planned`, with
    the same setup (SETUP_FIELDS) and checkpoint digests (`policy_sha256`; crashed trials are
    left out: they run again), and what that file recorded of where they ran: {'code_version',
    'machine'} (None where it has no record). UserError if the file is unreadable, was made with
    another setup or checkpoint, or holds trials outside `planned` (they would be lost)."""
    try:
        earlier = read_results(source)
    except UserError as e:
        raise UserError(f"--resume: {e}") from None
    trials = earlier["trials"]
    for field in SETUP_FIELDS:
        if earlier.get(field) != setup[field]:
            raise UserError(f"--resume: {source} has {field} {earlier.get(field)!r}, this "
                            f"evaluation {setup[field]!r}; use another --out")
    digests, earlier_digests = setup["policy_sha256"], earlier.get("policy_sha256") or {}
    for name, digest in digests.items():
        if name in earlier_digests and earlier_digests[name] != digest:
            raise UserError(f"--resume: {name} is not the checkpoint that {source} evaluated "
                            f"(its file changed); use another --out")
    wanted = {trial_key(t.policy_name, t.scenario, t.seed) for t in planned}
    named = {name for name in digests if name in earlier_digests}
    kept = {}
    for summary in trials:
        key = trial_key(summary["policy_name"], summary["scenario"], summary["seed"])
        if key not in wanted:  # resuming would drop it from the file it replaces
            raise UserError(f"--resume: {source} holds trials this evaluation does not plan "
                            f"({key[0]} on {key[1]}, seed {key[2]}); give at least its "
                            f"--policy, --scenarios and --trials, or use another --out")
        crashed = str(summary.get("failure") or "").startswith("crash")
        if key[0] in named and not crashed:
            kept[key] = summary
    return list(kept.values()), {"code_version": earlier.get("code_version"),
                                 "machine": earlier.get("machine")}
