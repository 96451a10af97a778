"""The image tower of CLIP's ViT (the paper's ViT-B/16), loadable from a local state dict.

The module and parameter names follow OpenAI's CLIP release (`visual.conv1.weight`,
`visual.transformer.resblocks.N.attn.in_proj_weight`, ..., `visual.proj`), so a user who has the
weights on disk can load them: `ClipVisionTower.from_weights(path, image_size)` reads the
architecture (width, depth, patch, output size) from the tensors' shapes, the way OpenAI's own
loader does, and resamples the positional embedding when the input size differs.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from pathlib import Path

import torch
from torch import nn
from torch.nn import functional

from acp_drake.errors import UserError

# CLIP's image normalisation (RGB mean and standard deviation of its training images).
CLIP_MEAN = (0.48145466, 0.4578275, 0.40821073)
CLIP_STD = (0.26862954, 0.26130258, 0.27577711)


class QuickGELU(nn.Module):
    """CLIP's activation x * sigmoid(1.702 x)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Elementwise."""
        return x * torch.sigmoid(1.702 * x)


class ResidualAttentionBlock(nn.Module):
    """Pre-norm self-attention and MLP block, named as in CLIP."""

    def __init__(self, width: int, heads: int) -> None:
        super().__init__()
        self.attn = nn.MultiheadAttention(width, heads, batch_first=True)
        self.ln_1 = nn.LayerNorm(width)
        self.mlp = nn.Sequential(OrderedDict([("c_fc", nn.Linear(width, 4 * width)),
                                              ("gelu", QuickGELU()),
                                              ("c_proj", nn.Linear(4 * width, width))]))
        self.ln_2 = nn.LayerNorm(width)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, N, width) -> (B, N, width)."""
        h = self.ln_1(x)
        x = x + self.attn(h, h, h, need_weights=False)[0]
        return x + self.mlp(self.ln_2(x))


class Transformer(nn.Module):
    """A stack of residual attention blocks (CLIP's `transformer.resblocks`)."""

    def __init__(self, width: int, layers: int, heads: int) -> None:
        super().__init__()
        self.resblocks = nn.Sequential(*[ResidualAttentionBlock(width, heads)
                                         for _ in range(layers)])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, N, width) -> (B, N, width)."""
        return self.resblocks(x)


class ClipVisionTower(nn.Module):
    """CLIP's ViT image encoder: (B, 3, H, W) normalised images -> (B, output_dim) from the class
    token. H and W must be multiples of `patch`."""

    def __init__(self, image_size: tuple[int, int] = (224, 224), patch: int = 16,
                 width: int = 768, layers: int = 12, heads: int = 12,
                 output_dim: int = 512) -> None:
        super().__init__()
        h, w = image_size
        if h % patch or w % patch:
            raise UserError(f"clip_vit: the encoder input {h}x{w} is not a multiple of the "
                            f"patch size {patch}")
        self.grid = (h // patch, w // patch)
        self.shape = (patch, width, layers, heads, output_dim)
        self.output_dim = output_dim
        scale = width**-0.5
        self.conv1 = nn.Conv2d(3, width, patch, patch, bias=False)
        self.class_embedding = nn.Parameter(scale * torch.randn(width))
        self.positional_embedding = nn.Parameter(
            scale * torch.randn(self.grid[0] * self.grid[1] + 1, width))
        self.ln_pre = nn.LayerNorm(width)
        self.transformer = Transformer(width, layers, heads)
        self.ln_post = nn.LayerNorm(width)
        self.proj = nn.Parameter(scale * torch.randn(width, output_dim))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, 3, H, W) -> (B, output_dim)."""
        x = self.conv1(x).flatten(2).transpose(1, 2)  # (B, grid, width)
        cls = self.class_embedding.expand(x.shape[0], 1, -1)
        x = torch.cat([cls, x], dim=1) + self.positional_embedding
        x = self.transformer(self.ln_pre(x))
        return self.ln_post(x[:, 0]) @ self.proj

    @classmethod
    def from_weights(cls, path: str | Path, image_size: tuple[int, int]) -> ClipVisionTower:
        """A tower shaped and initialised by the CLIP state dict at `path` (a full CLIP model's
        `visual.*` keys or the visual tower's own); a bad file is a UserError."""
        state = _read_state_dict(Path(path))
        try:
            width, _, patch, _ = state["conv1.weight"].shape
            layers = len({k.split(".")[2] for k in state if k.startswith("transformer.resblocks.")})
            output_dim = state["proj"].shape[1]
            n_pos = state["positional_embedding"].shape[0] - 1
        except (KeyError, IndexError, ValueError) as exc:
            raise UserError(f"{path}: not a CLIP visual state dict ({exc})") from None
        grid = int(round(math.sqrt(n_pos)))
        # OpenAI's rule: 64 channels per attention head.
        tower = cls(image_size, patch=patch, width=width, layers=layers,
                    heads=max(1, width // 64), output_dim=output_dim)
        if (grid, grid) != tower.grid:
            state = dict(state)
            state["positional_embedding"] = resample_positional_embedding(
                state["positional_embedding"], (grid, grid), tower.grid)
        try:
            tower.load_state_dict(state, strict=True)
        except RuntimeError as exc:
            first = str(exc).splitlines()[0]
            raise UserError(f"{path}: does not match a CLIP ViT image tower: {first}") from None
        return tower


def _read_state_dict(path: Path) -> dict[str, torch.Tensor]:
    """Tensors of the visual tower, 'visual.' prefix removed; UserError when unreadable."""
    if not path.is_file():
        raise UserError(f"CLIP weights not found: {path}")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # any unreadable file is a problem with the user's input
        raise UserError(f"{path}: cannot read the CLIP weights ({type(exc).__name__})") from None
    if isinstance(state, dict) and "state_dict" in state:
        state = state["state_dict"]
    if not isinstance(state, dict):
        raise UserError(f"{path}: expected a state dict of tensors")
    if any(k.startswith("visual.") for k in state):
        state = {k[len("visual."):]: v for k, v in state.items() if k.startswith("visual.")}
    return state


def resample_positional_embedding(embedding: torch.Tensor, old_grid: tuple[int, int],
                                  new_grid: tuple[int, int]) -> torch.Tensor:
    """Class-token embedding kept; the patch embeddings resampled bicubically to `new_grid`."""
    cls, patches = embedding[:1], embedding[1:]
    width = patches.shape[-1]
    patches = patches.reshape(1, *old_grid, width).permute(0, 3, 1, 2)
    patches = functional.interpolate(patches, size=new_grid, mode="bicubic", align_corners=False)
    return torch.cat([cls, patches.permute(0, 2, 3, 1).reshape(-1, width)])
