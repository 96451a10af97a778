"""`python -m acp_drake.train`: train the Adaptive Compliance Policy or a baseline on a dataset.

    python -m acp_drake.train --task wipe --data demos.zarr --variant acp --out runs/acp \
        [--epochs E] [--device cpu|cuda] [--config FILE.yaml] [--resume] [--init-from CKPT]

Reads a labelled store, fits the normaliser on the training episodes, trains with AdamW and a
cosine schedule with warm-up, keeps EMA weights, reports the validation loss (EMA weights,
held-out episodes) every epoch, writes DIR/checkpoints/latest.pt every `checkpoint_every` epochs
and, at the end, DIR/policy.pt and DIR/loss.png. `--resume` continues from the latest
checkpoint. `--init-from` fine-tunes a trained policy instead of starting afresh: its weights
(EMA) and its normaliser are the start, and its configuration must be this run's but for the
training and execution settings. Under torchrun (WORLD_SIZE > 1) it trains with
DistributedDataParallel; rank 0 writes.
"""

from __future__ import annotations

import dataclasses as dc
import io
import math
import os
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch

from acp_drake.cli import UserErrorParser, exit_on_user_error, write_atomically
from acp_drake.errors import UserError
from acp_drake.policy.config import TASK_ARMS, VARIANTS, PolicyConfig, load_policy_config

if TYPE_CHECKING:
    from acp_drake.policy.acp_policy import ACPPolicy

CHECKPOINT = "checkpoints/latest.pt"
FINAL = "policy.pt"
PLOT = "loss.png"
MAX_FORCE_FIT_SAMPLES = 2000
MAX_FREE_SPACE_SAMPLES = 2000  # free-space force inputs kept for train.force_swap_prob


def parse_args(argv: list[str] | None) -> object:
    """The command line."""
    parser = UserErrorParser(prog="python -m acp_drake.train",
                             description=__doc__.splitlines()[0])
    parser.add_argument("--task", required=True, choices=sorted(TASK_ARMS))
    parser.add_argument("--data", required=True, type=Path, help="dataset store (PATH.zarr)")
    parser.add_argument("--variant", required=True, choices=VARIANTS)
    parser.add_argument("--out", required=True, type=Path, help="output folder")
    parser.add_argument("--epochs", type=int, help="overrides train.epochs")
    parser.add_argument("--device", default="cpu", choices=("cpu", "cuda"))
    parser.add_argument("--config", type=Path, help="YAML overrides of PolicyConfig")
    parser.add_argument("--resume", action="store_true",
                        help="continue from DIR/checkpoints/latest.pt")
    parser.add_argument("--init-from", type=Path, metavar="CKPT",
                        help="fine-tune this trained policy (its weights and normaliser) "
                             "instead of starting afresh")
    args = parser.parse_args(argv)
    if args.epochs is not None and args.epochs < 0:
        parser.error("--epochs must be >= 0")
    return args


def build_config(args, layout: dict) -> PolicyConfig:
    """Defaults, then the YAML file, then the command line, then what the store implies."""
    config = load_policy_config(args.config, PolicyConfig().for_task(args.task))
    config = config.for_task(args.task).for_variant(args.variant)
    if args.epochs is not None:
        config.train.epochs = args.epochs
    config.n_arms, config.n_cameras = layout["n_arms"], layout["n_cameras"]
    config.camera_fov_deg, config.camera_mount = layout["camera_fov_deg"], layout["camera_mount"]
    size = layout["image_size"]
    if size is not None and list(size) != list(config.image_size):
        # Scale the crop and encoder sizes with the store's camera size.
        ratio = [s / c for s, c in zip(size, config.image_size, strict=True)]
        config.crop_size = [max(1, round(c * r)) for c, r in zip(config.crop_size, ratio,
                                                                 strict=True)]
        if config.image_encoder != "clip_vit":
            config.encoder_input_size = list(config.crop_size)
        config.image_size = list(size)
    return config.validate()


def _distributed() -> tuple[int, int, int]:
    """(rank, world size, local rank) from torchrun's environment; (0, 1, 0) without it."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    return int(os.environ.get("RANK", "0")), world, int(os.environ.get("LOCAL_RANK", "0"))


def _device(name: str, local_rank: int) -> torch.device:
    if name == "cuda":
        if not torch.cuda.is_available():
            raise UserError("--device cuda: no CUDA device is available")
        torch.cuda.set_device(local_rank)
        return torch.device("cuda", local_rank)
    return torch.device("cpu")


def _to(batch: dict, device: torch.device) -> dict:
    return {k: v.to(device, non_blocking=True) for k, v in batch.items()}


def _mean_loss(policy, loader, device, seed: int) -> float:
    """Mean diffusion loss over a loader with fixed noise (comparable between epochs)."""
    generator = torch.Generator(device=device).manual_seed(seed)
    total, count = 0.0, 0
    with torch.no_grad():
        for batch in loader:
            batch = _to(batch, device)
            n = batch["action"].shape[0]
            total += float(policy.compute_loss(batch, generator=generator)) * n
            count += n
    return total / max(count, 1)


def plot_losses(history: dict, path: Path, prediction_type: str = "epsilon") -> None:
    """The training and validation loss per epoch as a PNG (matplotlib, Agg)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4), dpi=100)
    epochs = np.arange(1, len(history["train_loss"]) + 1)
    ax.plot(epochs, history["train_loss"], label="train")
    val = [np.nan if v is None else v for v in history["val_loss"]]
    if not np.all(np.isnan(val)):
        ax.plot(epochs, val, label="validation (EMA)")
    ax.set_xlabel("epoch")
    target = "noise" if prediction_type == "epsilon" else "clean actions"
    ax.set_ylabel(f"diffusion loss (MSE of the predicted {target})")
    if np.all(np.asarray(history["train_loss"]) > 0):
        ax.set_yscale("log")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    plt.close(fig)
    write_atomically(path, buffer.getvalue())


def _check_resumable(record: dict, config: PolicyConfig, info: dict) -> None:
    """A checkpoint may be resumed only with the same data and the same settings."""
    from acp_drake.policy.config import config_from_dict

    if record["dataset"].get("fingerprint") != info["fingerprint"]:
        raise UserError("--resume: the dataset changed since the checkpoint was written")
    saved = config_from_dict(record["config"])
    saved.train.epochs = config.train.epochs
    if dc.asdict(saved) != dc.asdict(config):
        raise UserError("--resume: the configuration differs from the checkpoint's")


def initial_policy(path: Path, config: PolicyConfig) -> tuple[ACPPolicy, dict]:
    """The policy that `--init-from` starts from (its inference weights, normaliser included)
    and a record of its file; UserError unless its configuration is `config` but for the
    training and execution settings, which the fine-tuning may change."""
    from acp_drake.evaluation.resume import file_digest
    from acp_drake.policy.checkpoint import load_checkpoint, policy_from_record
    from acp_drake.policy.config import EXECUTION_FIELDS

    record = load_checkpoint(path)
    source = policy_from_record(record)
    mine, theirs = dc.asdict(config), dc.asdict(source.config)
    for fields in (mine, theirs):
        for key in ("train", *EXECUTION_FIELDS):
            fields.pop(key, None)
        fields["clip"].pop("weights", None)
    differing = sorted(key for key in mine if mine[key] != theirs.get(key))
    if differing:
        raise UserError(f"--init-from {path}: its configuration differs from this run's in "
                        f"{', '.join(differing)} (give the --variant and --config it was "
                        f"trained with)")
    return source, {"file": path.name, "sha256": file_digest(path), "epoch": record["epoch"],
                    "dataset": record.get("dataset", {}).get("path")}


def warn_of_stray_episodes(train_set, shown: int = 5) -> list[str]:
    """Warn (stderr) of training episodes that alone widen an action or pose range that the
    min-max normaliser maps to [-1, 1] (normalizer.stray_episodes); returns the lines."""
    from acp_drake.policy.normalizer import WIDENING_FACTOR, stray_episodes

    found = stray_episodes(train_set.config, train_set.actions, train_set.pose_features,
                           train_set.sample_episodes())
    lines = [f"warning: {train_set.episodes[e].name} alone widens the {key} range of column "
             f"{col} {ratio:.1f} times (more than {WIDENING_FACTOR}): the normaliser leaves the "
             f"other episodes that much less of [-1, 1]; check that episode"
             for key, e, col, ratio in found]
    for line in lines[:shown]:
        print(line, file=sys.stderr)
    if len(lines) > shown:
        print(f"warning: and {len(lines) - shown} more such columns", file=sys.stderr)
    return lines


def train(args) -> Path:
    """Run the training described by `args`; returns the final checkpoint's path."""
    from diffusers.optimization import get_scheduler
    from diffusers.training_utils import EMAModel
    from torch.utils.data import DataLoader, DistributedSampler
    from tqdm import tqdm

    from acp_drake.policy.acp_policy import ACPPolicy
    from acp_drake.policy.checkpoint import load_checkpoint, save_checkpoint
    from acp_drake.policy.dataset import (
        episode_names,
        load_dataset,
        open_store,
        store_layout,
    )
    from acp_drake.policy.force_swap import free_space_bank, swap_forces

    rank, world, local_rank = _distributed()
    device = _device(args.device, local_rank)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out} is a file")
    if (out / CHECKPOINT).exists() and not args.resume:
        raise UserError(f"{out} already holds a training run; pass --resume to continue it or "
                        "choose another --out")
    root = open_store(args.data, args.task)
    names = episode_names(root)
    if not names:
        raise UserError(f"{args.data}: no successful episodes")
    config = build_config(args, store_layout(root, names[0]))
    source, init_from = (initial_policy(args.init_from, config) if args.init_from is not None
                         else (None, None))
    tc = config.train
    torch.manual_seed(tc.seed)
    np.random.seed(tc.seed)
    train_set, val_set, info = load_dataset(args.data, config, tc.seed)
    if len(train_set) == 0:
        raise UserError(f"{args.data}: the training episodes hold no samples")

    policy = ACPPolicy(config)
    if source is not None:  # fine-tuning: the source's weights and normaliser
        policy.load_state_dict(source.state_dict())
        if rank == 0:
            outside = float((policy.normalizer.normalize(
                "action", torch.from_numpy(train_set.actions)).abs() > 1.0).float().mean())
            print(f"fine-tuning {args.init_from} (epoch {init_from['epoch']}; its weights and "
                  f"normaliser): {outside:.1%} of the training action values lie outside its "
                  f"range [-1, 1]", file=sys.stderr)
    else:
        if rank == 0:
            warn_of_stray_episodes(train_set)
        policy.normalizer.fit(train_set.actions, train_set.pose_features,
                              **train_set.force_samples(MAX_FORCE_FIT_SAMPLES, tc.seed))
    free_forces = (free_space_bank(train_set, MAX_FREE_SPACE_SAMPLES, tc.seed)
                   if tc.force_swap_prob > 0.0 else None)
    swap_draws = torch.Generator()
    policy.to(device)
    optimizer = torch.optim.AdamW(policy.parameters(), lr=tc.lr, betas=tuple(tc.betas),
                                  weight_decay=tc.weight_decay)
    per_rank = math.ceil(len(train_set) / world)
    steps_per_epoch = math.ceil(per_rank / tc.batch_size)
    lr_scheduler = get_scheduler(tc.lr_schedule, optimizer, num_warmup_steps=tc.warmup_steps,
                                 num_training_steps=max(1, tc.epochs * steps_per_epoch))
    ema = EMAModel(policy.parameters(), decay=tc.ema_max_decay, use_ema_warmup=True,
                   inv_gamma=1.0, power=tc.ema_power)
    history = {"train_loss": [], "val_loss": [], "lr": [], "samples_per_s": []}
    start_epoch = 0
    if args.resume and (out / CHECKPOINT).exists():
        record = load_checkpoint(out / CHECKPOINT)
        _check_resumable(record, config, info)
        policy.load_state_dict(record["raw_model"])
        ema.load_state_dict(record["ema"])
        ema.to(device)
        optimizer.load_state_dict(record["optimizer"])
        lr_scheduler.load_state_dict(record["lr_scheduler"])
        start_epoch, history = record["epoch"], record["history"]
        torch.set_rng_state(record["rng"]["torch"])
        if rank == 0:
            print(f"resuming {out / CHECKPOINT} after epoch {start_epoch}", file=sys.stderr)
    elif args.resume and rank == 0:
        print(f"--resume: no checkpoint in {out}, starting afresh", file=sys.stderr)

    model = policy
    sampler = None
    if world > 1:
        import torch.distributed as dist
        from torch.nn.parallel import DistributedDataParallel

        if not dist.is_initialized():
            dist.init_process_group("nccl" if device.type == "cuda" else "gloo")
        model = DistributedDataParallel(
            policy, device_ids=[local_rank] if device.type == "cuda" else None)
        sampler = DistributedSampler(train_set, num_replicas=world, rank=rank, shuffle=True,
                                     seed=tc.seed)
    order = torch.Generator().manual_seed(tc.seed)
    loader = DataLoader(train_set, batch_size=tc.batch_size, shuffle=sampler is None,
                        sampler=sampler, generator=order if sampler is None else None,
                        num_workers=tc.num_workers, pin_memory=device.type == "cuda")
    val_loader = DataLoader(val_set, batch_size=tc.batch_size, shuffle=False,
                            num_workers=tc.num_workers)
    if rank == 0:
        out.mkdir(parents=True, exist_ok=True)
        (out / CHECKPOINT).parent.mkdir(exist_ok=True)
        if free_forces is not None:
            share = np.mean([train_set.swappable(i) for i in range(len(train_set))])
            after = (f" {tc.force_swap_after_contact_s:g} s or more after their first contact "
                     f"({share:.0%} of them)" if tc.force_swap_after_contact_s >= 0.0 else "")
            print(f"force swap: {tc.force_swap_prob:.0%} of the training samples{after} see one "
                  f"of {len(free_forces)} free-space force inputs", file=sys.stderr)
        if tc.skip_deliberate_tries:
            tries = sum(e.train_from > -math.inf for e in train_set.episodes + val_set.episodes)
            print(f"deliberate tries: {train_set.skipped_samples + val_set.skipped_samples} "
                  f"samples of {tries} episodes left out (those before each spoiled first try "
                  f"was over)", file=sys.stderr)
        print(f"{config.variant} on {args.data}: {len(train_set)} train samples "
              f"({len(info['train_episodes'])} episodes), {len(val_set)} validation "
              f"({len(info['val_episodes'])}); {sum(p.numel() for p in policy.parameters()):,} "
              f"parameters; {tc.epochs} epochs on {device}", file=sys.stderr)
    bar = tqdm(total=tc.epochs * steps_per_epoch, initial=start_epoch * steps_per_epoch,
               desc=f"train {config.variant}", unit="step", disable=rank != 0,
               dynamic_ncols=True)
    params = list(policy.parameters())
    for epoch in range(start_epoch, tc.epochs):
        if sampler is not None:
            sampler.set_epoch(epoch)
        order.manual_seed(tc.seed * 100003 + epoch)  # the same batches after a resume
        swap_draws.manual_seed((tc.seed * 100019 + epoch) * world + rank)  # and the same swaps
        model.train()
        total, count, t0 = 0.0, 0, time.perf_counter()
        for batch in loader:
            if free_forces is not None:
                batch["force"] = swap_forces(batch["force"], free_forces, tc.force_swap_prob,
                                             swap_draws, batch.pop("force_swap_ok"))
            batch = _to(batch, device)
            loss = model(batch)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            lr_scheduler.step()
            ema.step(params)
            n = batch["action"].shape[0]
            total, count = total + loss.detach().item() * n, count + n
            bar.update(1)
            bar.set_postfix(epoch=epoch + 1, loss=f"{total / count:.4f}",
                            val=f"{history['val_loss'][-1]:.4f}" if history["val_loss"]
                            and history["val_loss"][-1] is not None else "-")
        rate = count * world / max(time.perf_counter() - t0, 1e-9)
        train_loss = total / max(count, 1)
        if world > 1:
            import torch.distributed as dist

            pair = torch.tensor([total, count], device=device, dtype=torch.float64)
            dist.all_reduce(pair)
            train_loss = float(pair[0] / pair[1])
        val_loss = None
        if len(val_set) and rank == 0:
            ema.store(params)
            ema.copy_to(params)
            policy.eval()
            val_loss = _mean_loss(policy, val_loader, device, tc.seed)
            ema.restore(params)
        history["train_loss"].append(train_loss)
        history["val_loss"].append(val_loss)
        history["lr"].append(lr_scheduler.get_last_lr()[0])
        history["samples_per_s"].append(rate)
        last = epoch + 1 == tc.epochs
        if rank == 0 and ((epoch + 1) % tc.checkpoint_every == 0 or last):
            save_checkpoint(out / CHECKPOINT, policy, ema=ema, optimizer=optimizer,
                            lr_scheduler=lr_scheduler, epoch=epoch + 1,
                            global_step=(epoch + 1) * steps_per_epoch, history=history,
                            dataset=info, init_from=init_from)
            plot_losses(history, out / PLOT, config.prediction_type)
        if world > 1:
            torch.distributed.barrier()
    bar.close()
    if rank == 0:
        save_checkpoint(out / FINAL, policy, ema=ema, final=True, epoch=tc.epochs,
                        global_step=tc.epochs * steps_per_epoch, history=history,
                        dataset=info, init_from=init_from)
        if history["train_loss"]:
            plot_losses(history, out / PLOT, config.prediction_type)
        rates = history["samples_per_s"][start_epoch:] or [float("nan")]
        print(f"wrote {out / FINAL} (train loss {history['train_loss'][-1]:.4f}, "
              f"{np.mean(rates):.1f} samples/s)" if history["train_loss"]
              else f"wrote {out / FINAL} (no epochs)", file=sys.stderr)
    if world > 1:
        torch.distributed.destroy_process_group()
    return out / FINAL


@exit_on_user_error
def main(argv: list[str] | None = None) -> None:
    """Entry point."""
    train(parse_args(argv))


if __name__ == "__main__":
    main()
