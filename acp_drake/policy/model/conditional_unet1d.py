"""The diffusion head: a 1-D temporal U-Net over the waypoints, conditioned by FiLM on the
diffusion step and the observation (after Chi et al., diffusion policy)."""

from __future__ import annotations

import itertools
import math

import torch
from torch import nn
from torch.nn import functional


class StepEmbedding(nn.Module):
    """Sinusoidal embedding of the diffusion step, then a two-layer MLP -> (B, dim)."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.dim = dim
        self.mlp = nn.Sequential(nn.Linear(dim, 4 * dim), nn.Mish(), nn.Linear(4 * dim, dim))

    def forward(self, step: torch.Tensor) -> torch.Tensor:
        """(B,) integer or float steps -> (B, dim)."""
        half = self.dim // 2
        freqs = torch.exp(-math.log(10000.0) * torch.arange(half, device=step.device) / half)
        angles = step.float()[:, None] * freqs[None, :]
        return self.mlp(torch.cat([angles.sin(), angles.cos()], dim=-1))


class ConvNormAct(nn.Module):
    """Conv1d (same length) -> GroupNorm -> Mish."""

    def __init__(self, in_channels: int, out_channels: int, kernel_size: int,
                 n_groups: int) -> None:
        super().__init__()
        self.block = nn.Sequential(
            nn.Conv1d(in_channels, out_channels, kernel_size, padding=kernel_size // 2),
            nn.GroupNorm(min(n_groups, out_channels), out_channels), nn.Mish())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, C_in, T) -> (B, C_out, T)."""
        return self.block(x)


class FiLMResidualBlock(nn.Module):
    """Two conv blocks; between them the condition scales and shifts each channel (FiLM).

    The condition is [step embedding, global condition]; since Mish acts elementwise, its
    FiLM term splits into a step part and a global part, and `global_film` lets the sampler
    compute the global part once per plan instead of once per denoising step.
    """

    def __init__(self, in_channels: int, out_channels: int, cond_dim: int, kernel_size: int,
                 n_groups: int, step_dim: int) -> None:
        super().__init__()
        self.step_dim = step_dim
        self.conv1 = ConvNormAct(in_channels, out_channels, kernel_size, n_groups)
        self.conv2 = ConvNormAct(out_channels, out_channels, kernel_size, n_groups)
        self.film = nn.Sequential(nn.Mish(), nn.Linear(cond_dim, 2 * out_channels))
        self.shortcut = (nn.Conv1d(in_channels, out_channels, 1)
                         if in_channels != out_channels else nn.Identity())

    def global_film(self, global_cond: torch.Tensor) -> torch.Tensor:
        """The global condition's share of the FiLM parameters (B, 2 C_out), bias included."""
        linear = self.film[1]
        return functional.linear(functional.mish(global_cond), linear.weight[:, self.step_dim:],
                                 linear.bias)

    def forward(self, x: torch.Tensor, cond: torch.Tensor,
                global_film: torch.Tensor | None = None) -> torch.Tensor:
        """(B, C_in, T), condition (B, cond_dim) -> (B, C_out, T); with `global_film` given,
        `cond` is the step embedding alone (B, step_dim)."""
        if global_film is None:
            film = self.film(cond)
        else:
            film = functional.linear(functional.mish(cond),
                                     self.film[1].weight[:, :self.step_dim]) + global_film
        scale, shift = film[..., None].chunk(2, dim=1)
        h = self.conv1(x) * (1.0 + scale) + shift
        return self.conv2(h) + self.shortcut(x)


class ConditionalUnet1D(nn.Module):
    """Predicts the noise (B, T, action_dim) of noisy actions given the diffusion step and the
    global condition. Each level halves the length (T must be divisible by 2^(levels-1)) and
    every skip connection is used on the way up."""

    def __init__(self, action_dim: int, global_cond_dim: int, down_dims: list[int],
                 kernel_size: int = 5, n_groups: int = 8, step_embed_dim: int = 128) -> None:
        super().__init__()
        self.step_embedding = StepEmbedding(step_embed_dim)
        cond_dim = step_embed_dim + global_cond_dim
        self.levels = len(down_dims)

        def block(c_in: int, c_out: int) -> FiLMResidualBlock:
            return FiLMResidualBlock(c_in, c_out, cond_dim, kernel_size, n_groups, step_embed_dim)

        self.down = nn.ModuleList()
        self.downsample = nn.ModuleList()
        channels = action_dim
        for i, width in enumerate(down_dims):
            self.down.append(nn.ModuleList([block(channels, width), block(width, width)]))
            if i < self.levels - 1:
                self.downsample.append(nn.Conv1d(width, width, 3, 2, 1))
            channels = width
        self.mid = nn.ModuleList([block(channels, channels), block(channels, channels)])
        self.up = nn.ModuleList()
        self.upsample = nn.ModuleList()
        for i in reversed(range(self.levels)):
            width = down_dims[i]
            self.up.append(nn.ModuleList([block(2 * width, width), block(width, width)]))
            if i > 0:
                self.upsample.append(nn.ConvTranspose1d(width, down_dims[i - 1], 4, 2, 1))
        self.final = nn.Sequential(ConvNormAct(down_dims[0], down_dims[0], kernel_size, n_groups),
                                   nn.Conv1d(down_dims[0], action_dim, 1))

    def blocks(self) -> list[FiLMResidualBlock]:
        """The FiLM blocks in the order forward() applies them."""
        return [b for pair in (*self.down, self.mid, *self.up) for b in pair]

    def precompute(self, global_cond: torch.Tensor) -> list[torch.Tensor]:
        """Per block, the global condition's FiLM term: pass it to forward() as `cached` to
        save recomputing it at every denoising step of one plan."""
        return [block.global_film(global_cond) for block in self.blocks()]

    def forward(self, sample: torch.Tensor, step: torch.Tensor,
                global_cond: torch.Tensor | None = None,
                cached: list[torch.Tensor] | None = None) -> torch.Tensor:
        """(B, T, action_dim), (B,) or scalar step, (B, global_cond_dim) or its `precompute`
        -> (B, T, action_dim)."""
        if step.ndim == 0:
            step = step.expand(sample.shape[0])
        step_embed = self.step_embedding(step.to(sample.device))
        if cached is None:
            cond, terms = torch.cat([step_embed, global_cond], dim=-1), itertools.repeat(None)
        else:
            cond, terms = step_embed, iter(cached)

        def apply(block: FiLMResidualBlock, x: torch.Tensor) -> torch.Tensor:
            return block(x, cond, next(terms))

        x = sample.transpose(1, 2)
        skips = []
        for i, (first, second) in enumerate(self.down):
            x = apply(second, apply(first, x))
            skips.append(x)
            if i < self.levels - 1:
                x = self.downsample[i](x)
        for layer in self.mid:
            x = apply(layer, x)
        for j, (first, second) in enumerate(self.up):
            x = torch.cat([x, skips.pop()], dim=1)
            x = apply(second, apply(first, x))
            if j < self.levels - 1:
                x = self.upsample[j](x)
        return self.final(x).transpose(1, 2)
