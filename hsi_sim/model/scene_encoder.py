"""Scene encoder: a ViT over the dual 32³ voxel grid with heights as channels.

Input voxels (B, 64, 32, 32) = (grid · 32 + height, x, y) (``conditions.voxels.as_channels``).
``dual``: all 64 channels; ``single``: the current grid's 32 channels only; both cut into
(32 / patch)² patches of patch × patch cells, each a token (linear in its C · patch² cells) plus a
learned position, a class token in front, ``layers`` transformer layers; the class token's output
is the scene token. ``walkable`` (the paper's ablation): the current grid reduced to a free-floor
map (a column is free when none of its cells is occupied), flattened (1024) through an MLP."""

from __future__ import annotations

import torch
from torch import nn

from hsi_sim.model.config import GeneratorConfig


def encoder_stack(width: int, heads: int, ff: int, layers: int, dropout: float) -> nn.TransformerEncoder:
    """Pre-norm transformer encoder, GELU, batch first."""
    layer = nn.TransformerEncoderLayer(width, heads, ff, dropout, activation="gelu", batch_first=True, norm_first=True)
    return nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)


class SceneEncoder(nn.Module):
    """voxels (B, 64, n, n) float in {0, 1} -> scene token (B, width)."""

    def __init__(self, cfg: GeneratorConfig) -> None:
        super().__init__()
        self.mode, n, p, w = cfg.scene_input, cfg.grid_cells, cfg.patch, cfg.width
        self.cells, self.patch = n, p
        if self.mode == "walkable":
            self.mlp = nn.Sequential(nn.Linear(n * n, w), nn.SiLU(), nn.Linear(w, w))
            return
        channels = 2 * n if self.mode == "dual" else n
        self.embed = nn.Conv2d(channels, w, kernel_size=p, stride=p)
        self.cls = nn.Parameter(torch.zeros(1, 1, w))
        self.pos = nn.Parameter(torch.randn(1, (n // p) ** 2 + 1, w) * 0.02)
        self.blocks = encoder_stack(w, cfg.heads, cfg.ff, cfg.vit_layers, cfg.dropout)
        self.norm = nn.LayerNorm(w)

    def forward(self, voxels: torch.Tensor) -> torch.Tensor:
        n = self.cells
        if self.mode == "walkable":
            free = 1.0 - voxels[:, :n].amax(dim=1)  # (B, n, n)
            return self.mlp(free.flatten(1))
        x = voxels if self.mode == "dual" else voxels[:, :n]
        tokens = self.embed(x).flatten(2).transpose(1, 2)  # (B, patches, w)
        tokens = torch.cat([self.cls.expand(len(tokens), -1, -1), tokens], dim=1) + self.pos
        return self.norm(self.blocks(tokens)[:, 0])
