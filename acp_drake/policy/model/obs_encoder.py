"""The observation encoder: image and force tokens fused by self-attention, concatenated with
the pose history into the diffusion head's global condition (paper sec. III-D)."""

from __future__ import annotations

import torch
from torch import nn

from acp_drake.policy.actions import pose_features_dim
from acp_drake.policy.config import PolicyConfig
from acp_drake.policy.model.force_encoder import ForceEncoder
from acp_drake.policy.model.fusion import TokenFusion
from acp_drake.policy.model.image_encoder import ImageEncoder


class ObservationEncoder(nn.Module):
    """{'image': (B, cams, T, 3, H, W) uint8, 'force': (B, arms, ...), 'pose': (B, P)} and, for
    fft_conv, 'force_recent': (B, arms, conv_samples, 6) (force and pose normalised)
    -> (B, cond_dim)."""

    def __init__(self, config: PolicyConfig) -> None:
        super().__init__()
        self.images = nn.ModuleList([ImageEncoder(config) for _ in range(config.n_cameras)])
        self.forces = nn.ModuleList()
        if config.force_encoder != "none":
            self.forces.extend(ForceEncoder(config) for _ in range(config.n_arms))
        n_tokens = (config.n_cameras * config.n_obs_images
                    + sum(encoder.n_tokens for encoder in self.forces))
        if n_tokens == 0:
            raise ValueError("the policy needs at least one camera or force token")
        self.fusion = TokenFusion(n_tokens, config.d_model, config.n_heads,
                                  config.fusion_layers, config.dropout)
        self.pose_dim = config.n_arms * pose_features_dim(config.n_obs_poses,
                                                          config.absolute_pose_obs)
        self.output_dim = self.fusion.output_dim + self.pose_dim

    def encode_images(self, image: torch.Tensor) -> list[torch.Tensor]:
        """Per camera, the frames' tokens (B, T, d_model) of images (B, cams, T, 3, H, W)."""
        return [encoder(image[:, i]) for i, encoder in enumerate(self.images)]

    def forward(self, batch: dict[str, torch.Tensor],
                image_tokens: list[torch.Tensor] | None = None) -> torch.Tensor:
        """The global condition (B, cond_dim); `image_tokens` (from encode_images) may be
        given instead of encoding batch['image'] again."""
        tokens = self.encode_images(batch["image"]) if image_tokens is None else image_tokens
        recent = batch.get("force_recent")
        tokens = tokens + [encoder(batch["force"][:, i], None if recent is None else recent[:, i])
                           for i, encoder in enumerate(self.forces)]
        fused = self.fusion(torch.cat(tokens, dim=1))
        return torch.cat([fused, batch["pose"]], dim=-1)
