"""ResNet-18 with GroupNorm instead of BatchNorm, trained from scratch (as diffusion policy does:
batch statistics are a poor fit for small, correlated robot batches and for EMA weights)."""

from __future__ import annotations

import torch
from torch import nn

from acp_drake.policy.model.coordconv import CoordConv2d

WIDTHS = (64, 128, 256, 512)


def group_norm(channels: int) -> nn.GroupNorm:
    """GroupNorm with 16 channels per group (at least one group)."""
    return nn.GroupNorm(max(1, channels // 16), channels)


class BasicBlock(nn.Module):
    """Two 3x3 convolutions with a residual connection (projected when the shape changes)."""

    def __init__(self, in_channels: int, out_channels: int, stride: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(in_channels, out_channels, 3, stride, 1, bias=False)
        self.norm1 = group_norm(out_channels)
        self.conv2 = nn.Conv2d(out_channels, out_channels, 3, 1, 1, bias=False)
        self.norm2 = group_norm(out_channels)
        self.relu = nn.ReLU(inplace=True)
        self.shortcut = nn.Identity()
        if stride != 1 or in_channels != out_channels:
            self.shortcut = nn.Sequential(
                nn.Conv2d(in_channels, out_channels, 1, stride, bias=False),
                group_norm(out_channels))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Residual block."""
        h = self.relu(self.norm1(self.conv1(x)))
        h = self.norm2(self.conv2(h))
        return self.relu(h + self.shortcut(x))


class ResNet18GN(nn.Module):
    """ResNet-18 trunk (2-2-2-2 basic blocks) with global average pooling -> (B, widths[-1]),
    (B, 512) with the standard widths.

    stem "imagenet": 7x7 stride-2 convolution and max-pool (camera images);
    stem "small": a 3x3 stride-1 convolution and max-pool (small inputs such as the 30 x 17
    spectrogram: the stages then see 15 x 9, 8 x 5, 4 x 3 and 2 x 2 instead of collapsing to
    1 x 1).
    `coordconv` makes the first convolution a CoordConv (the paper's FFT force encoder).
    """

    def __init__(self, in_channels: int = 3, stem: str = "imagenet", coordconv: bool = False,
                 widths: tuple[int, ...] = WIDTHS) -> None:
        super().__init__()
        self.output_dim = widths[-1]
        if stem not in ("imagenet", "small"):
            raise ValueError(f"stem must be 'imagenet' or 'small', got {stem!r}")
        k, s, p = (7, 2, 3) if stem == "imagenet" else (3, 1, 1)
        conv = CoordConv2d if coordconv else nn.Conv2d
        layers: list[nn.Module] = [conv(in_channels, widths[0], k, stride=s, padding=p,
                                        bias=False), group_norm(widths[0]), nn.ReLU(inplace=True)]
        layers.append(nn.MaxPool2d(3, 2, 1))
        self.stem = nn.Sequential(*layers)
        stages, channels = [], widths[0]
        for i, width in enumerate(widths):
            stride = 1 if i == 0 else 2
            stages.append(nn.Sequential(BasicBlock(channels, width, stride),
                                        BasicBlock(width, width, 1)))
            channels = width
        self.stages = nn.Sequential(*stages)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """(B, C, H, W) -> (B, widths[-1], H', W'): the last stage's map."""
        return self.stages(self.stem(x))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, C, H, W) -> (B, 512)."""
        return self.features(x).mean(dim=(-2, -1))
