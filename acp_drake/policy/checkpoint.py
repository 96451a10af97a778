"""Policy checkpoints: what was trained (config, normaliser, weights), on what (dataset
fingerprint) and by which code (package version, git commit), plus what resuming needs."""

from __future__ import annotations

import dataclasses as dc
import importlib.metadata
import io
from pathlib import Path

import torch

from acp_drake.cli import write_atomically
from acp_drake.config import REPO_ROOT
from acp_drake.errors import UserError
from acp_drake.machine import machine_record
from acp_drake.policy.acp_policy import ACPPolicy
from acp_drake.policy.config import BASELINE_STIFFNESS, config_from_dict

FORMAT = "acp_drake.policy"
VERSION = 1


def _git_commit(root: Path = REPO_ROOT) -> str | None:
    """The checked-out commit, read from .git without running git; None outside a checkout."""
    git = root / ".git"
    try:
        if git.is_file():  # a worktree or submodule: "gitdir: PATH"
            git = (root / git.read_text().split(":", 1)[1].strip()).resolve()
        head = (git / "HEAD").read_text().strip()
        if not head.startswith("ref:"):
            return head or None
        ref = head.split(None, 1)[1]
        common = git
        if (git / "commondir").is_file():
            common = (git / (git / "commondir").read_text().strip()).resolve()
        for base in dict.fromkeys([git, common]):
            if (base / ref).is_file():
                return (base / ref).read_text().strip()
            packed = base / "packed-refs"
            if packed.is_file():
                for line in packed.read_text().splitlines():
                    if line.endswith(" " + ref):
                        return line.split(" ", 1)[0]
    except (OSError, IndexError):
        return None
    return None


def code_version() -> dict[str, str | None]:
    """{'package': acp_drake's version, 'git_commit': the commit or None}."""
    try:
        package = importlib.metadata.version("acp_drake")
    except importlib.metadata.PackageNotFoundError:
        package = None
    return {"package": package, "git_commit": _git_commit()}


def ema_state_dict(policy: ACPPolicy, ema) -> dict[str, torch.Tensor]:
    """The policy's state dict with the EMA weights in place of the raw ones."""
    params = list(policy.parameters())
    ema.store(params)
    ema.copy_to(params)
    try:
        return {k: v.detach().clone() for k, v in policy.state_dict().items()}
    finally:
        ema.restore(params)


def save_checkpoint(path: str | Path, policy: ACPPolicy, *, ema=None, optimizer=None,
                    lr_scheduler=None, final: bool = False, epoch: int = 0,
                    global_step: int = 0, history: dict | None = None,
                    dataset: dict | None = None, init_from: dict | None = None) -> None:
    """Write a checkpoint atomically (temporary file, then rename). `raw_model` holds the
    trained weights; a `final` one also `model`, the weights for inference (EMA when `ema` is
    given), and a resumable one instead the EMA state (its shadow weights are the inference
    weights, see `policy_from_record`) with the optimiser and schedule. `init_from` records
    the policy that a fine-tuning started from (train --init-from)."""
    raw = policy.state_dict()
    inference = (ema_state_dict(policy, ema) if ema is not None else raw) if final else None
    record = {
        "format": FORMAT, "version": VERSION,
        "config": dc.asdict(policy.config),
        "normalizer": policy.normalizer.summary(),
        "model": inference,
        "raw_model": raw,
        "ema": ema.state_dict() if ema is not None and not final else None,
        "optimizer": optimizer.state_dict() if optimizer is not None else None,
        "lr_scheduler": lr_scheduler.state_dict() if lr_scheduler is not None else None,
        "epoch": epoch, "global_step": global_step,
        "history": history or {},
        "dataset": dataset or {},
        "init_from": init_from,
        "code_version": code_version(),
        "machine": machine_record(),
        "rng": {"torch": torch.get_rng_state()},
    }
    buffer = io.BytesIO()
    torch.save(record, buffer)
    write_atomically(Path(path), buffer.getvalue())


# The two baselines are one network (reference poses from the same observations, trained on
# the same data with the same budget and seed); only the stiffness that executes it differs.
BASELINES = tuple(BASELINE_STIFFNESS)


def export_for_inference(source: str | Path, destination: str | Path,
                         as_variant: str | None = None, execution: dict | None = None) -> dict:
    """A final checkpoint reduced to what inference needs, for shipping: its inference
    weights in float16 (half the bytes; loading casts them back to float32), the configuration,
    normaliser, training history, dataset record (the store by file name) and code version.
    The raw weights and the random state are dropped. `as_variant` ships a baseline as the
    other baseline (stiff as compliant or back), whose training is the same; the record keeps
    `trained_as`. `execution` overrides execution settings (PolicyConfig's
    `EXECUTION_FIELDS`) in the exported config. Written atomically; returns the exported
    record."""
    record = load_checkpoint(source)
    if record.get("model") is None:
        raise UserError(f"{source}: not a final checkpoint (train's DIR/policy.pt is one)")
    exported = {key: record[key] for key in ("format", "version", "config", "normalizer",
                                              "epoch", "global_step", "history", "dataset",
                                              "code_version")}
    exported["machine"] = record.get("machine")  # None in checkpoints older than the field
    exported["init_from"] = record.get("init_from")
    trained = record["config"]["variant"]
    exported["trained_as"] = record.get("trained_as", trained)
    if as_variant is not None and as_variant != trained:
        if trained not in BASELINES or as_variant not in BASELINES:
            raise UserError(f"{source}: a {trained} policy cannot be shipped as {as_variant} "
                            f"(only the baselines, {' and '.join(BASELINES)}, share a network)")
        exported["config"] = dict(exported["config"], variant=as_variant)
    if execution:
        config = dict(exported["config"], **execution)
        try:
            config_from_dict(config).validate()
        except (UserError, RuntimeError, ValueError, TypeError) as exc:
            raise UserError(f"bad execution settings {execution}: "
                            f"{str(exc).strip().splitlines()[0]}") from None
        exported["config"] = config
    # The store is named by its file name alone: its path is the training machine's. Its
    # fingerprint, episode split and seeds stay.
    exported["dataset"] = dict(exported["dataset"])
    if exported["dataset"].get("path"):
        exported["dataset"]["path"] = Path(exported["dataset"]["path"]).name
    exported.update(model={k: v.half() if v.is_floating_point() else v
                           for k, v in record["model"].items()},
                    raw_model=None, ema=None, optimizer=None, lr_scheduler=None)
    buffer = io.BytesIO()
    torch.save(exported, buffer)
    write_atomically(Path(destination), buffer.getvalue())
    return exported


def load_checkpoint(path: str | Path) -> dict:
    """The checkpoint's record (tensors on the CPU); a missing or foreign file is a UserError."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"checkpoint not found: {path}")
    try:
        record = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:  # any unreadable file is a problem with the user's input
        raise UserError(f"{path}: cannot read the checkpoint ({type(exc).__name__})") from None
    if not isinstance(record, dict) or record.get("format") != FORMAT:
        raise UserError(f"{path}: not an acp_drake policy checkpoint")
    return record


def policy_from_record(record: dict, weights: str = "model",
                       device: str | torch.device = "cpu") -> ACPPolicy:
    """A policy built from a checkpoint record; weights 'model' (for inference: EMA) or
    'raw_model' (as trained)."""
    try:
        config = config_from_dict(record["config"])
    except RuntimeError as exc:  # a field this code version does not know
        raise UserError(f"the checkpoint's configuration does not match this code: "
                        f"{str(exc).splitlines()[0]}") from None
    # The weights carry the CLIP tower's tensors: do not read the original CLIP file again.
    config.clip.weights = ""
    policy = ACPPolicy(config)
    try:
        _load_weights(policy, record, weights)
    except RuntimeError as exc:  # tensors of another architecture
        raise UserError(f"the checkpoint's weights do not match its configuration: "
                        f"{str(exc).splitlines()[0]}") from None
    return policy.to(device)


def _load_weights(policy: ACPPolicy, record: dict, weights: str) -> None:
    """Copies the record's `weights` ('model' or 'raw_model') into `policy`."""
    if weights == "model" and record.get("model") is None:
        # A resumable checkpoint: the EMA's shadow weights over the raw ones.
        policy.load_state_dict(record["raw_model"])
        if record.get("ema") is not None:
            shadow = record["ema"]["shadow_params"]
            with torch.no_grad():
                for param, value in zip(policy.parameters(), shadow, strict=True):
                    param.copy_(value)
    else:
        policy.load_state_dict(record[weights])


def load_policy(path: str | Path, device: str | torch.device = "cpu",
                weights: str = "model") -> ACPPolicy:
    """The trained policy in evaluation mode, EMA weights by default: ready for
    predict_action and for PolicySystem.from_policy."""
    return policy_from_record(load_checkpoint(path), weights, device).eval()
