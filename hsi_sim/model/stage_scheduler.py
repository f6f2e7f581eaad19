"""The autonomous stage scheduler: does the current stage end in this window?

A transformer encoder over [text + progress token, W motion tokens] (motion as in the denoiser:
normalized canonical joints per frame, a linear layer, learned positions); the first token's
output through a linear layer is the logit of p(stage ends within the window's generated
frames). Trained with BCE; at inference the stage ends when p ≥ ``threshold`` (0.7)."""

from __future__ import annotations

import torch
from torch import nn

from hsi_sim.model.config import SchedulerConfig
from hsi_sim.model.scene_encoder import encoder_stack
from hsi_sim.model.text import TextProgressToken


class StageScheduler(nn.Module):
    """(motion (B, W, 28 · 3), text (B, text_dim), progress (B,)) -> logit (B,)."""

    def __init__(self, cfg: SchedulerConfig) -> None:
        super().__init__()
        self.cfg = cfg
        w = cfg.width
        self.text = TextProgressToken(cfg.text_dim, w, cfg.use_progress)
        self.motion_in = nn.Linear(cfg.joints * 3, w)
        self.pos = nn.Parameter(torch.randn(1, 1 + cfg.frames, w) * 0.02)
        self.blocks = encoder_stack(w, cfg.heads, cfg.ff, cfg.layers, cfg.dropout)
        self.norm = nn.LayerNorm(w)
        self.head = nn.Linear(w, 1)

    def forward(self, motion: torch.Tensor, text: torch.Tensor, progress: torch.Tensor) -> torch.Tensor:
        h = torch.cat([self.text(text, progress)[:, None], self.motion_in(motion)], dim=1) + self.pos
        return self.head(self.norm(self.blocks(h))[:, 0])[:, 0]

    @torch.no_grad()
    def probability(self, motion: torch.Tensor, text: torch.Tensor, progress: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.forward(motion, text, progress))
