"""CoordConv (Liu et al. 2018): a convolution that also sees each pixel's coordinates."""

from __future__ import annotations

import torch
from torch import nn


def coordinate_channels(x: torch.Tensor) -> torch.Tensor:
    """(B, 2, H, W) channels of row and column coordinates in [-1, 1], matching x."""
    b, _, h, w = x.shape
    rows = torch.linspace(-1.0, 1.0, h, device=x.device, dtype=x.dtype)
    cols = torch.linspace(-1.0, 1.0, w, device=x.device, dtype=x.dtype)
    grid = torch.stack(torch.meshgrid(rows, cols, indexing="ij"))
    return grid.expand(b, 2, h, w)


class CoordConv2d(nn.Module):
    """Conv2d over the input plus two coordinate channels, so the filters can tell where in the
    spectrogram (which frequency, how long ago) a pattern sits."""

    def __init__(self, in_channels: int, out_channels: int, kernel_size: int, stride: int = 1,
                 padding: int = 0, bias: bool = True) -> None:
        super().__init__()
        self.conv = nn.Conv2d(in_channels + 2, out_channels, kernel_size, stride=stride,
                              padding=padding, bias=bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, C_in, H, W) -> (B, C_out, H', W')."""
        return self.conv(torch.cat([x, coordinate_channels(x)], dim=1))
