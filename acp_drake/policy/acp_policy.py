"""The Adaptive Compliance Policy (paper sec. III-D): observation encoder + 1-D conditional
U-Net, trained as a DDPM (epsilon prediction, squared-cosine betas) and sampled with DDIM, both
through diffusers' schedulers. The same class is each of the four variants (config.variant).

DDIM keeps diffusers' default "leading" timestep spacing (e.g. 42, 36, ..., 0 for 8 of 50
steps): with squared-cosine betas the last training step has a signal-to-noise ratio of about
1e-6, where an epsilon prediction says nothing about the actions, so sampling does not start
there.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict

import numpy as np
import torch
from diffusers import DDIMScheduler, DDPMScheduler
from torch import nn
from torch.nn import functional

from acp_drake.policy.actions import decode_actions
from acp_drake.policy.config import PolicyConfig
from acp_drake.policy.contact_height import HEIGHT_SCALE
from acp_drake.policy.features import model_inputs
from acp_drake.policy.model.conditional_unet1d import ConditionalUnet1D
from acp_drake.policy.model.obs_encoder import ObservationEncoder
from acp_drake.policy.normalizer import Normalizer
from acp_drake.policy.plan_selection import select_plan


class ACPPolicy(nn.Module):
    """compute_loss(batch) for training (forward() is the same, for DistributedDataParallel);
    predict_action(obs) for deployment: one raw observation -> world waypoints per arm."""

    def __init__(self, config: PolicyConfig) -> None:
        super().__init__()
        self.config = config.validate()
        self.normalizer = Normalizer(config)
        self.obs_encoder = ObservationEncoder(config)
        u = config.unet
        self.unet = ConditionalUnet1D(config.action_dim, self.obs_encoder.output_dim,
                                      u.down_dims, u.kernel_size, u.n_groups, u.step_embed_dim)
        common = {"num_train_timesteps": config.num_train_timesteps,
                  "beta_schedule": config.beta_schedule, "clip_sample": True,
                  "prediction_type": config.prediction_type}
        # Training only: the auxiliary contact-height regression (acp_drake.policy.
        # contact_height), absent unless its weight is positive.
        self.contact_height_head = (
            nn.Sequential(nn.Linear(config.d_model, config.d_model), nn.Mish(),
                          nn.Linear(config.d_model, 1))
            if config.contact_height_weight > 0.0 else None)
        self.train_scheduler = DDPMScheduler(**common)
        self.sample_scheduler = DDIMScheduler(**common, set_alpha_to_one=True, steps_offset=0)
        # Deployment only: image tokens of recent frames, keyed by (camera, frame digest), so a
        # re-plan encodes only the frames it has not seen (see `observe`).
        self._frame_tokens: OrderedDict[tuple[int, bytes], torch.Tensor] = OrderedDict()
        self._frame_tokens_version = -1
        # Deployment only: the noise that predict_action's sampling starts from (see `reseed`).
        self._generator: torch.Generator | None = None

    def reseed(self, seed: int) -> None:
        """Seed the noise of every later predict_action without its own generator with `seed`
        plus config.sampling_seed_offset, so that an episode's plans are a function of its seed
        (the PolicySystem reseeds at initialisation)."""
        self._generator = torch.Generator(device=self.device).manual_seed(
            int(seed) + int(self.config.sampling_seed_offset))

    @property
    def device(self) -> torch.device:
        """Where the parameters live."""
        return next(self.parameters()).device

    def _condition(self, batch: dict[str, torch.Tensor],
                   image_tokens: list[torch.Tensor] | None = None) -> torch.Tensor:
        """Global condition from a batch of model inputs (normalised here)."""
        norm = {"image": batch["image"], "pose": self.normalizer.normalize("pose", batch["pose"])}
        if self.config.force_encoder != "none":
            for key in ("force", "force_recent"):
                if key in batch:
                    norm[key] = self.normalizer.normalize(key, batch[key])
        return self.obs_encoder(norm, image_tokens)

    @torch.no_grad()
    def _cached_image_tokens(self, image: torch.Tensor, newest_only: bool = False,
                             ) -> list[torch.Tensor]:
        """Per camera (1, T, d) tokens of one observation's frames (1, cams, T, 3, H, W; on
        the CPU) in evaluation mode, encoding only frames not seen since the weights last
        changed (with newest_only: just cache the newest frames, return nothing)."""
        version = sum(p._version for p in self.parameters())
        if version != self._frame_tokens_version:
            self._frame_tokens.clear()
            self._frame_tokens_version = version
        tokens = []
        frames = image[0]
        first = frames.shape[1] - 1 if newest_only else 0
        for c, encoder in enumerate(self.obs_encoder.images):
            keys = [(c, hashlib.blake2b(frames[c, t].numpy().tobytes(), digest_size=16).digest())
                    for t in range(frames.shape[1])]
            missing = [t for t in range(first, len(keys)) if keys[t] not in self._frame_tokens]
            if missing:
                new = encoder(frames[c, missing][None].to(self.device))[0]
                for t, token in zip(missing, new, strict=True):
                    self._frame_tokens[keys[t]] = token
            for key in keys[first:]:
                self._frame_tokens.move_to_end(key)
            if not newest_only:
                tokens.append(torch.stack([self._frame_tokens[k] for k in keys])[None])
        limit = 2 * max(1, len(self.obs_encoder.images)) * self.config.image_history_ticks
        while len(self._frame_tokens) > limit:
            self._frame_tokens.popitem(last=False)
        return tokens

    def observe(self, obs: dict) -> None:
        """Encode and keep the newest frames of an observation (the PolicySystem calls this on
        ticks without a re-plan), so the next re-plan encodes only the frames after it."""
        if self.training or not self.obs_encoder.images:
            return
        images = np.asarray(obs["images"])
        image = torch.from_numpy(np.ascontiguousarray(np.moveaxis(images[..., :3], -1, 2)))
        self._cached_image_tokens(image[None], newest_only=True)

    def compute_loss(self, batch: dict[str, torch.Tensor],
                     generator: torch.Generator | None = None) -> torch.Tensor:
        """Mean squared error of the prediction (the noise, or the clean actions for
        prediction_type "sample") on noised, normalised actions; in training mode plus the
        weighted contact-height loss where the config asks for it (so a validation loss in
        evaluation mode is the diffusion loss alone)."""
        action = self.normalizer.normalize("action", batch["action"])
        tokens = self.obs_encoder.encode_images(batch["image"]) if self.obs_encoder.images \
            else None
        cond = self._condition(batch, tokens)
        noise = torch.randn(action.shape, generator=generator, device=action.device)
        steps = torch.randint(0, self.config.num_train_timesteps, (action.shape[0],),
                              generator=generator, device=action.device)
        noisy = self.train_scheduler.add_noise(action, noise, steps)
        target = noise if self.config.prediction_type == "epsilon" else action
        loss = functional.mse_loss(self.unet(noisy, steps, cond), target)
        if self.training and self.contact_height_head is not None:
            loss = loss + self.config.contact_height_weight * self._contact_height_loss(
                tokens[0][:, -1], batch["contact_height"])
        return loss

    def _contact_height_loss(self, token: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """Mean squared error, in units of HEIGHT_SCALE, of the contact height predicted from
        camera 0's newest frame tokens (B, d) over the samples whose target applies
        (target (B, 2): height [m], mask)."""
        predicted = self.contact_height_head(token)[:, 0]
        mask = target[:, 1]
        error = (predicted - target[:, 0] / HEIGHT_SCALE) ** 2
        return (error * mask).sum() / mask.sum().clamp(min=1.0)

    def forward(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """compute_loss(batch)."""
        return self.compute_loss(batch)

    @torch.no_grad()
    def sample(self, batch: dict[str, torch.Tensor], generator: torch.Generator | None = None,
               num_inference_steps: int | None = None,
               image_tokens: list[torch.Tensor] | None = None,
               samples_per_observation: int = 1) -> torch.Tensor:
        """Unnormalised actions (B * samples_per_observation, horizon, action_dim) by DDIM from
        Gaussian noise; each observation's samples are consecutive and share its encoding."""
        cfg = self.config
        cond = self._condition(batch, image_tokens).repeat_interleave(samples_per_observation,
                                                                       dim=0)
        x = torch.randn((cond.shape[0], cfg.horizon, cfg.action_dim), generator=generator,
                        device=cond.device)
        scheduler = self.sample_scheduler
        scheduler.set_timesteps(num_inference_steps or cfg.num_inference_steps)
        cached = self.unet.precompute(cond)  # the condition's FiLM terms, once per plan
        for t in scheduler.timesteps:
            eps = self.unet(x, t.to(cond.device), cached=cached)
            x = scheduler.step(eps, t, x).prev_sample
        return self.normalizer.unnormalize("action", x)

    def predict_action(self, obs: dict, generator: torch.Generator | None = None,
                       ) -> dict[str, np.ndarray]:
        """One raw observation (see acp_drake.policy.features) -> world `reference_pose`
        (arms, H, 7), `virtual_target` (arms, H, 7) and `stiffness` k (arms, H) [N/m]; the
        baselines return the reference as virtual target and their uniform k.

        With config.plan_samples > 1 it samples that many plans and returns the one that
        config.plan_selection picks (acp_drake.policy.plan_selection), reading the replaced
        plan from obs['previous_plan'] ({'reference_pose', 'virtual_target'}: (arms, m, 7) at
        the times of the first m new waypoints) where the caller gives it."""
        cfg = self.config
        inputs = model_inputs(obs, cfg)
        device = self.device
        batch = {key: torch.from_numpy(value)[None].to(device) for key, value in inputs.items()}
        was_training = self.training
        self.eval()
        try:
            tokens = (self._cached_image_tokens(torch.from_numpy(inputs["image"])[None])
                      if self.obs_encoder.images else None)
            generator = self._generator if generator is None else generator
            actions = self.sample(batch, generator=generator, image_tokens=tokens,
                                  samples_per_observation=cfg.plan_samples
                                  ).double().cpu().numpy()
        finally:
            self.train(was_training)
        poses = np.asarray(obs["poses"], dtype=float)
        plans = [self._decode(action, poses) for action in actions]
        if len(plans) == 1:
            return plans[0]
        stacked = {key: np.stack([plan[key] for plan in plans]) for key in plans[0]}
        return plans[select_plan(stacked, cfg.plan_selection, obs.get("previous_plan"))]

    def _decode(self, action: np.ndarray, poses: np.ndarray) -> dict[str, np.ndarray]:
        """One sampled plan (horizon, action_dim) as world waypoints per arm, from the
        observed poses (arms, T, 7)."""
        cfg = self.config
        per_arm = action.reshape(cfg.horizon, cfg.n_arms, cfg.action_dim_per_arm)
        decoded = [decode_actions(per_arm[:, i], poses[i, -1], cfg.uniform_stiffness,
                                  cfg.virtual_target_encoding) for i in range(cfg.n_arms)]
        return {key: np.stack([d[key] for d in decoded]) for key in decoded[0]}
