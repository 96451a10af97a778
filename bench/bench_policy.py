"""Inference latency (one re-plan) and training throughput of the policy variants on this CPU.

    python bench/bench_policy.py [--task wipe|flip] [--repeats 20] [--threads N] [--no-paper]
        [--plan-samples N]

One re-plan is `predict_action` on one observation: the image, force and pose encoders, the
fusion layer and the whole DDIM loop, then the decoding to world waypoints. As in the
PolicySystem, the previous frame of each camera was encoded when it arrived, so a re-plan
encodes one new frame per camera; "cold" encodes both. "CPU time" is the process's CPU time
per re-plan: with one thread on a shared machine it is what the re-plan costs without the
other jobs. It is timed for the
default (CPU-sized) configuration and the paper-sized one (CLIP ViT-B/16 at 224 px, U-Net
[256, 512, 1024], 16 DDIM steps) with random weights, which cost the same as trained ones.
Training throughput is samples per second of forward, backward, AdamW and EMA steps.
Target: a default re-plan within 100 ms on the development machine's 2 cores. With
`--plan-samples N` each re-plan samples N plans in one DDIM batch and picks one (the execution
setting `plan_samples`).
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import os
import platform
import time

import numpy as np
import torch

from acp_drake.cli import exit_on_user_error
from acp_drake.policy.acp_policy import ACPPolicy
from acp_drake.policy.config import VARIANTS, PolicyConfig
from acp_drake.policy.features import model_inputs


def random_obs(config: PolicyConfig, rng: np.random.Generator) -> dict:
    """A raw observation of the right shapes (RGBA frames, poses, 1 s of wrench)."""
    h, w = config.image_size
    poses = np.tile([0.5, 0.0, 0.2, 0.0, 1.0, 0.0, 0.0], (config.n_arms, config.n_obs_poses, 1))
    return {"images": rng.integers(0, 256, (config.n_cameras, config.n_obs_images, h, w, 4),
                                   dtype=np.uint8),
            "poses": poses + rng.normal(scale=1e-3, size=poses.shape) * np.r_[[1.0] * 3, [0.0] * 4],
            "force": rng.normal(size=(config.n_arms, 1000, 6))}


def timings(fn, repeats: int, warmup: int = 2) -> tuple[float, float, float]:
    """(median, 95th percentile) wall time and median CPU time of fn() in milliseconds. On a
    shared machine the CPU time of one thread is what the call costs without the others."""
    for _ in range(warmup):
        fn()
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return (1e3 * float(np.median(wall)), 1e3 * float(np.percentile(wall, 95)),
            1e3 * float(np.median(cpu)))


def replan_latency(config: PolicyConfig, repeats: int) -> dict:
    """Latency of predict_action for `config`, as in the PolicySystem: each re-plan sees one
    new frame per camera, the previous one having been encoded when it arrived (`observe`);
    'cold' encodes every frame (no cache). Also the encoders (all frames) and one U-Net step."""
    torch.manual_seed(0)
    policy = ACPPolicy(config).eval()
    rng = np.random.default_rng(0)
    obs = random_obs(config, rng)

    def new_frame() -> np.ndarray:
        h, w = config.image_size
        return rng.integers(0, 256, (config.n_cameras, h, w, 4), dtype=np.uint8)

    def replan(cold: bool) -> tuple[float, float]:
        obs["images"] = np.stack([obs["images"][:, -1], new_frame()], axis=1)
        if cold:
            obs["images"][:, 0] = new_frame()
        t0, c0 = time.perf_counter(), time.process_time()
        policy.predict_action(obs)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        policy.observe({"images": obs["images"]})  # nothing new: already encoded
        return wall, cpu

    for _ in range(2):
        replan(False)
    steady = np.array([replan(False) for _ in range(repeats)]) * 1e3
    cold = np.array([replan(True) for _ in range(max(3, repeats // 2))]) * 1e3
    inputs = model_inputs(obs, config)
    batch = {k: torch.from_numpy(v)[None] for k, v in inputs.items()}
    with torch.no_grad():
        enc = timings(lambda: policy._condition(batch), max(3, repeats // 2))[0]
        cached = policy.unet.precompute(policy._condition(batch))
        x = torch.randn(1, config.horizon, config.action_dim)
        step = timings(lambda: policy.unet(x, torch.tensor(10), cached=cached), repeats)[0]
    return {"median_ms": float(np.median(steady[:, 0])),
            "p95_ms": float(np.percentile(steady[:, 0], 95)),
            "cpu_ms": float(np.median(steady[:, 1])), "cold_ms": float(np.median(cold[:, 0])),
            "encoders_ms": enc, "unet_step_ms": step, "ddim_steps": config.num_inference_steps,
            "parameters_M": sum(p.numel() for p in policy.parameters()) / 1e6}


def train_throughput(config: PolicyConfig, batch_size: int, steps: int) -> float:
    """Training samples per second (forward, backward, AdamW, EMA) on random batches."""
    from diffusers.training_utils import EMAModel

    torch.manual_seed(0)
    policy = ACPPolicy(config).train()
    rng = np.random.default_rng(0)
    items = [model_inputs(random_obs(config, rng), config) for _ in range(batch_size)]
    batch = {k: torch.from_numpy(np.stack([i[k] for i in items])) for k in items[0]}
    batch["action"] = torch.randn(batch_size, config.horizon, config.action_dim)
    optimizer = torch.optim.AdamW(policy.parameters(), lr=1e-4)
    ema = EMAModel(policy.parameters(), use_ema_warmup=True, power=0.75)

    def step() -> None:
        loss = policy.compute_loss(batch)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        ema.step(policy.parameters())

    median = timings(step, steps, warmup=1)[0]
    return batch_size / (median / 1e3)


@exit_on_user_error
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="wipe", choices=("wipe", "flip"))
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--threads", type=int, help="torch intra-op threads (default: torch's)")
    parser.add_argument("--variants", default=",".join(VARIANTS))
    parser.add_argument("--no-paper", action="store_true", help="skip the paper-sized config")
    parser.add_argument("--train-batch", type=int, default=32)
    parser.add_argument("--train-steps", type=int, default=5)
    parser.add_argument("--plan-samples", type=int, default=1,
                        help="plans sampled per re-plan (the execution setting plan_samples)")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    configs = {"default": PolicyConfig().for_task(args.task)}
    if not args.no_paper:
        configs["paper"] = PolicyConfig.paper(args.task)
    configs = {name: dc.replace(c, plan_samples=args.plan_samples).validate()
               for name, c in configs.items()}
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, torch "
          f"{torch.__version__}, {torch.get_num_threads()} threads, load average "
          f"{os.getloadavg()[0]:.2f}; task {args.task}, {args.plan_samples} plan(s) per re-plan")
    print("config   variant    re-plan median  p95      CPU time  cold      encoders  "
          "U-Net step  DDIM steps  params  train samples/s")
    for name, base in configs.items():
        for variant in args.variants.split(","):
            config = base.for_variant(variant)
            repeats = args.repeats if name == "default" else max(3, args.repeats // 4)
            r = replan_latency(config, repeats)
            batch = args.train_batch if name == "default" else max(2, args.train_batch // 8)
            steps = args.train_steps if name == "default" else 2
            rate = train_throughput(dc.replace(config), batch, steps)
            print(f"{name:8s} {variant:10s} {r['median_ms']:9.1f} ms {r['p95_ms']:7.1f} ms "
                  f"{r['cpu_ms']:7.1f} ms {r['cold_ms']:7.1f} ms {r['encoders_ms']:7.1f} ms "
                  f"{r['unet_step_ms']:7.1f} ms"
                  f"  {r['ddim_steps']:6d}"
                  f"      {r['parameters_M']:5.1f}M  {rate:8.3g} (batch {batch})", flush=True)


if __name__ == "__main__":
    main()
