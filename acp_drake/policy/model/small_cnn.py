"""A four-layer CNN image encoder for fast CPU experiments."""

from __future__ import annotations

import torch
from torch import nn


class SmallCNN(nn.Module):
    """Four convolutions (32-64-128-128 channels, GroupNorm, ReLU), stride 2 but the last
    `final_stride`; `features` is their map, `forward` its average -> (B, 128)."""

    output_dim = 128

    def __init__(self, in_channels: int = 3, final_stride: int = 2) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        channels = in_channels
        for i, (width, kernel) in enumerate(((32, 5), (64, 3), (128, 3), (128, 3))):
            stride = final_stride if i == 3 else 2
            layers += [nn.Conv2d(channels, width, kernel, stride, kernel // 2),
                       nn.GroupNorm(8, width), nn.ReLU(inplace=True)]
            channels = width
        self.net = nn.Sequential(*layers)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """(B, C, H, W) -> (B, 128, H', W')."""
        return self.net(x)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, C, H, W) -> (B, 128)."""
        return self.features(x).mean(dim=(-2, -1))
