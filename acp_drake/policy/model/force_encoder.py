"""Per-arm force encoder: the FFT spectrogram ResNet or the causal convolution, -> one token."""

from __future__ import annotations

import torch
from torch import nn

from acp_drake.policy.config import PolicyConfig
from acp_drake.policy.model.force_conv import CausalConvEncoder
from acp_drake.policy.model.resnet import ResNet18GN


class ForceEncoder(nn.Module):
    """fft: (B, 6, 30, 17) log spectrogram -> ResNet-18 (6 input channels, its first
    convolution a CoordConv) -> 512; conv: (B, 32, 6) wrench -> causal convolution -> 768; each
    projected to (B, d_model)."""

    def __init__(self, config: PolicyConfig) -> None:
        super().__init__()
        if config.force_encoder == "fft":
            self.backbone: nn.Module = ResNet18GN(6, stem=config.fft_stem, coordconv=True,
                                                    widths=tuple(config.resnet_widths))
        elif config.force_encoder == "conv":
            self.backbone = CausalConvEncoder(6, config.conv_channels, config.conv_output_dim)
        else:
            raise ValueError(f"no force encoder for {config.force_encoder!r}")
        self.proj = nn.Linear(self.backbone.output_dim, config.d_model)

    def forward(self, force: torch.Tensor) -> torch.Tensor:
        """Normalised spectrogram or wrench window -> (B, d_model)."""
        return self.proj(self.backbone(force))
