"""A four-layer CNN image encoder for fast CPU experiments."""

from __future__ import annotations

import torch
from torch import nn


class SmallCNN(nn.Module):
    """Four stride-2 convolutions (32-64-128-128 channels, GroupNorm, ReLU), average pool ->
    (B, 128)."""

    output_dim = 128

    def __init__(self, in_channels: int = 3) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        channels = in_channels
        for width, kernel in ((32, 5), (64, 3), (128, 3), (128, 3)):
            layers += [nn.Conv2d(channels, width, kernel, 2, kernel // 2),
                       nn.GroupNorm(8, width), nn.ReLU(inplace=True)]
            channels = width
        self.net = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, C, H, W) -> (B, 128)."""
        return self.net(x).mean(dim=(-2, -1))
