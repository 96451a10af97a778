"""Fusion of the image and force tokens by self-attention (paper sec. III-D)."""

from __future__ import annotations

import torch
from torch import nn


class TokenFusion(nn.Module):
    """Learned per-token embeddings, then transformer encoder layer(s) over the tokens; the
    output tokens are flattened (B, n_tokens * d_model) for the global condition."""

    def __init__(self, n_tokens: int, d_model: int, n_heads: int, n_layers: int = 1,
                 dropout: float = 0.0) -> None:
        super().__init__()
        self.token_embedding = nn.Parameter(torch.randn(n_tokens, d_model) * 0.02)
        layer = nn.TransformerEncoderLayer(d_model, n_heads, 4 * d_model, dropout,
                                           activation="gelu", batch_first=True, norm_first=True)
        self.encoder = nn.TransformerEncoder(layer, n_layers, enable_nested_tensor=False)
        self.output_dim = n_tokens * d_model

    def forward(self, tokens: torch.Tensor) -> torch.Tensor:
        """(B, n_tokens, d_model) -> (B, n_tokens * d_model)."""
        return self.encoder(tokens + self.token_embedding).flatten(1)
