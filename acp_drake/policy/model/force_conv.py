"""The causal temporal convolution force encoder (paper sec. III-D, after WaveNet)."""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional


class CausalConv1d(nn.Conv1d):
    """A Conv1d padded on the left only, so output t depends on inputs <= t."""

    def __init__(self, in_channels: int, out_channels: int, kernel_size: int,
                 dilation: int = 1) -> None:
        super().__init__(in_channels, out_channels, kernel_size, dilation=dilation)
        self.left_pad = (kernel_size - 1) * dilation

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, C_in, T) -> (B, C_out, T)."""
        return super().forward(functional.pad(x, (self.left_pad, 0)))


class CausalConvEncoder(nn.Module):
    """Five causal convolutions with dilations 1, 2, 4, 8, 16 (kernel 2: a receptive field of
    exactly 32 samples) over the newest wrench samples -> the last step's (B, 768) feature.

    No normalisation layer: GroupNorm would pool statistics over time and break causality; the
    wrench is normalised beforehand.
    """

    def __init__(self, in_channels: int = 6, channels: int = 64, output_dim: int = 768,
                 n_layers: int = 5, kernel_size: int = 2) -> None:
        super().__init__()
        widths = [channels] * (n_layers - 1) + [output_dim]
        layers, c_in = [], in_channels
        for i, width in enumerate(widths):
            layers.append(CausalConv1d(c_in, width, kernel_size, dilation=2**i))
            c_in = width
        self.layers = nn.ModuleList(layers)
        self.output_dim = output_dim
        self.receptive_field = 1 + sum(layer.left_pad for layer in layers)

    def forward_sequence(self, wrench: torch.Tensor) -> torch.Tensor:
        """(B, T, 6) wrench, oldest first -> (B, output_dim, T) causal features."""
        x = wrench.transpose(1, 2)
        for i, layer in enumerate(self.layers):
            h = layer(x)
            if i < len(self.layers) - 1:
                h = functional.mish(h)
                if h.shape == x.shape:
                    h = h + x
            x = h
        return x

    def forward(self, wrench: torch.Tensor) -> torch.Tensor:
        """(B, T, 6) -> (B, output_dim): the feature at the newest sample."""
        return self.forward_sequence(wrench)[..., -1]
