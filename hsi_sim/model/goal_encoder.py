"""Goal encoder: the stage-specific goal as one token.

Per stage (``vocabulary.stages.STAGES``): locomotion — the pelvis goal (x, y), the direction to the
goal with length min(distance, 0.8 m), i.e. direction × a speed proxy; reach and release — the
index-finger goal (x, y, z); scene interaction — the pelvis goal and/or the hand goal; hand-held
interaction — nothing (zeros). Coordinates in the window's canonical frame, metres. Each stage
has its own MLP over [hand goal · has, pelvis goal · has, has flags] (the goal vector's meaning
differs by stage); the outputs are selected by stage."""

from __future__ import annotations

import torch
from torch import nn

from hsi_sim.vocabulary.stages import STAGES


class GoalEncoder(nn.Module):
    """(stage (B,), hand_goal (B, 3), has_hand (B,), pelvis_goal (B, 2), has_pelvis (B,)) -> (B, width)."""

    def __init__(self, width: int) -> None:
        super().__init__()
        self.mlps = nn.ModuleList([nn.Sequential(nn.Linear(7, width), nn.SiLU(), nn.Linear(width, width))
                                   for _ in STAGES])
        self.stage_embedding = nn.Embedding(len(STAGES), width)

    def forward(self, stage: torch.Tensor, hand_goal: torch.Tensor, has_hand: torch.Tensor,
                pelvis_goal: torch.Tensor, has_pelvis: torch.Tensor) -> torch.Tensor:
        h, p = has_hand.to(hand_goal.dtype)[:, None], has_pelvis.to(hand_goal.dtype)[:, None]
        v = torch.cat([hand_goal * h, pelvis_goal * p, h, p], dim=-1)
        out = torch.stack([mlp(v) for mlp in self.mlps], dim=1)  # (B, stages, width)
        out = out.gather(1, stage.view(-1, 1, 1).expand(-1, 1, out.shape[-1]))[:, 0]
        return out + self.stage_embedding(stage)
