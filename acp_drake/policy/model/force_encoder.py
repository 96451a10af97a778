"""Per-arm force encoder: the FFT spectrogram ResNet, the causal convolution, or both side by
side (fft_conv) -> one token per history it sees."""

from __future__ import annotations

import torch
from torch import nn

from acp_drake.policy.config import SPECTROGRAM_ENCODERS, PolicyConfig
from acp_drake.policy.model.force_conv import CausalConvEncoder
from acp_drake.policy.model.resnet import ResNet18GN


class ForceEncoder(nn.Module):
    """fft: (B, 6, 30, 17) log spectrogram -> ResNet-18 (6 input channels, its first
    convolution a CoordConv) -> 512; conv: (B, 32, 6) wrench -> causal convolution -> 768; each
    projected to a (B, 1, d_model) token. fft_conv: both, the spectrogram of the last second
    and the convolution of the newest 32 samples, as two tokens (B, 2, d_model), so that the
    fusion's attention can weigh the long history against the short."""

    def __init__(self, config: PolicyConfig) -> None:
        super().__init__()
        if config.force_encoder in SPECTROGRAM_ENCODERS:
            self.backbone: nn.Module = ResNet18GN(6, stem=config.fft_stem, coordconv=True,
                                                    widths=tuple(config.resnet_widths))
        elif config.force_encoder == "conv":
            self.backbone = CausalConvEncoder(6, config.conv_channels, config.conv_output_dim)
        else:
            raise ValueError(f"no force encoder for {config.force_encoder!r}")
        self.proj = nn.Linear(self.backbone.output_dim, config.d_model)
        self.recent: nn.Module | None = None
        if config.force_encoder == "fft_conv":
            self.recent = nn.Sequential(
                CausalConvEncoder(6, config.conv_channels, config.conv_output_dim),
                nn.Linear(config.conv_output_dim, config.d_model))
        self.n_tokens = 1 if self.recent is None else 2

    def forward(self, force: torch.Tensor, recent: torch.Tensor | None = None) -> torch.Tensor:
        """Normalised spectrogram or wrench window (and, for fft_conv, the normalised newest
        wrench samples `recent`) -> (B, n_tokens, d_model)."""
        tokens = [self.proj(self.backbone(force))]
        if self.recent is not None:
            if recent is None:
                raise ValueError("the fft_conv force encoder needs the newest wrench samples")
            tokens.append(self.recent(recent))
        return torch.stack(tokens, dim=1)
