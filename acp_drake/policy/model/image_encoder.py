"""Per-camera image encoder: crop (random in training, centre in evaluation), resize, normalise,
backbone, projection to one token per frame."""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional

from acp_drake.policy.config import PolicyConfig
from acp_drake.policy.model.clip_vit import CLIP_MEAN, CLIP_STD, ClipVisionTower
from acp_drake.policy.model.resnet import ResNet18GN
from acp_drake.policy.model.small_cnn import SmallCNN
from acp_drake.policy.model.spatial_softmax import SpatialSoftmax


def crop_images(images: torch.Tensor, size: tuple[int, int], random: bool) -> torch.Tensor:
    """(N, C, H, W) -> (N, C, h, w): an independent random crop per image, or the centre."""
    n, _, height, width = images.shape
    h, w = size
    if (h, w) == (height, width):
        return images
    if not random:
        top, left = (height - h) // 2, (width - w) // 2
        return images[:, :, top:top + h, left:left + w]
    top = torch.randint(0, height - h + 1, (n,), device=images.device)
    left = torch.randint(0, width - w + 1, (n,), device=images.device)
    rows = (top[:, None] + torch.arange(h, device=images.device))[:, :, None]
    cols = (left[:, None] + torch.arange(w, device=images.device))[:, None, :]
    batch = torch.arange(n, device=images.device)[:, None, None]
    return images.permute(0, 2, 3, 1)[batch, rows, cols].permute(0, 3, 1, 2)


def make_backbone(config: PolicyConfig) -> nn.Module:
    """The image backbone named by config.image_encoder; each has an `output_dim`."""
    if config.image_encoder == "resnet18_gn":
        return ResNet18GN(3, widths=tuple(config.resnet_widths))
    if config.image_encoder == "small_cnn":
        return SmallCNN(3, final_stride=1 if config.image_pool == "spatial_softmax" else 2)
    clip = config.clip
    size = tuple(config.encoder_input_size)
    if clip.weights:
        tower = ClipVisionTower.from_weights(clip.weights, size)
        # Record the shape read from the weights, so a checkpoint rebuilds the same tower.
        clip.patch, clip.width, clip.layers, clip.heads, clip.output_dim = tower.shape
        return tower
    return ClipVisionTower(size, patch=clip.patch, width=clip.width, layers=clip.layers,
                           heads=clip.heads, output_dim=clip.output_dim)


class ImageEncoder(nn.Module):
    """(B, T, 3, H, W) uint8 frames of one camera -> (B, T, d_model) tokens."""

    def __init__(self, config: PolicyConfig) -> None:
        super().__init__()
        self.crop_size = tuple(config.crop_size)
        self.input_size = tuple(config.encoder_input_size)
        self.backbone = make_backbone(config)
        # Spatial soft-argmax over a CNN's map (config.image_pool); None: the backbone's own
        # output (an average pool, or CLIP's embedding).
        soft_argmax = config.image_pool == "spatial_softmax" and config.image_encoder != "clip_vit"
        self.pool = (SpatialSoftmax(self.backbone.output_dim, config.spatial_keypoints)
                     if soft_argmax else None)
        width = self.pool.output_dim if self.pool is not None else self.backbone.output_dim
        self.proj = nn.Linear(width, config.d_model)
        if config.image_encoder == "clip_vit":
            mean, std = torch.tensor(CLIP_MEAN), torch.tensor(CLIP_STD)
        else:  # from scratch: [0, 1] -> [-1, 1]
            mean, std = torch.full((3,), 0.5), torch.full((3,), 0.5)
        self.register_buffer("mean", mean.view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", std.view(1, 3, 1, 1), persistent=False)

    def preprocess(self, frames: torch.Tensor) -> torch.Tensor:
        """(N, 3, H, W) uint8 -> (N, 3, h, w) normalised floats; random crops only in training."""
        x = crop_images(frames, self.crop_size, random=self.training)
        x = x.float() / 255.0
        if tuple(x.shape[-2:]) != self.input_size:
            x = functional.interpolate(x, size=self.input_size, mode="bilinear",
                                       align_corners=False)
        return (x - self.mean) / self.std

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        """(B, T, 3, H, W) uint8 -> (B, T, d_model)."""
        b, t = frames.shape[:2]
        x = self.preprocess(frames.flatten(0, 1))
        features = self.backbone(x) if self.pool is None else self.pool(self.backbone.features(x))
        return self.proj(features).view(b, t, -1)
