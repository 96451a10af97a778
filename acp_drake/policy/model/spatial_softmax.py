"""Spatial soft-argmax pooling (Levine et al. 2016; the image pooling of Diffusion Policy's
ResNets): where in the image each learned keypoint sits, which an average keeps only loosely."""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional

from acp_drake.policy.model.coordconv import coordinate_channels


class SpatialSoftmax(nn.Module):
    """(B, C, H, W) feature map -> (B, 2 K): the expected (row, column) in [-1, 1] of each of K
    keypoint maps (a 1x1 convolution of the features), under a softmax over the pixels with a
    learned temperature."""

    def __init__(self, in_channels: int, keypoints: int = 32) -> None:
        super().__init__()
        self.keypoints = nn.Conv2d(in_channels, keypoints, 1)
        self.log_temperature = nn.Parameter(torch.zeros(()))
        self.output_dim = 2 * keypoints

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        """(B, C, H, W) -> (B, 2 K)."""
        logits = self.keypoints(features).flatten(2) / self.log_temperature.exp()
        weights = functional.softmax(logits, dim=-1)  # (B, K, H W)
        grid = coordinate_channels(features[:, :1]).flatten(2)  # (B, 2, H W)
        return torch.einsum("bkn,bcn->bkc", weights, grid).flatten(1)
