"""Goal encoder: the stage-specific goal as one token.

Per stage (``vocabulary.stages.STAGES``): locomotion — the pelvis goal (x, y), the direction to the
goal with length min(distance, 0.8 m), i.e. direction × a speed proxy; reach and release — the
index-finger goal (x, y, z); scene interaction — the pelvis goal and/or the hand goal; hand-held
interaction — nothing (zeros). Coordinates in the window's canonical frame, metres. Each stage
has its own MLP over the goal vector (its meaning differs by stage); the outputs are selected by
stage, plus a learned stage embedding.

Goal vector, ``GeneratorConfig.goal_features``:
- "position" (7): [hand goal · has, pelvis goal · has, has_hand, has_pelvis] (the paper's goal point);
- "relative" (16): the same, then the hand goal minus the left and the right index knuckle of the
  last given frame (3 + 3, · has_hand: where the hand still has to go, so a reach need not learn
  a subtraction), then the facing goal (cos ψ, sin ψ) · has and has_facing: the heading the body
  ends in when seated, the yaw of its pelvis→head axis when lying (the seat's or bed's anchor
  facing), the heading a turn on the spot ends in (the way ahead), ψ in the window's frame.
``drop`` (B,) bool zeroes the whole vector (goal dropout / guidance on the goal); the stage
embedding stays."""

from __future__ import annotations

import torch
from torch import nn

from hsi_sim.vocabulary.stages import STAGES

GOAL_INPUTS = {"position": 7, "relative": 16}


class GoalEncoder(nn.Module):
    """(stage (B,), hand_goal (B, 3), has_hand (B,), pelvis_goal (B, 2), has_pelvis (B,)[, hands_now (B, 2, 3),
    facing (B, 2), has_facing (B,), drop (B,)]) -> (B, width)."""

    def __init__(self, width: int, features: str = "position") -> None:
        super().__init__()
        self.features = features
        n = GOAL_INPUTS[features]
        self.mlps = nn.ModuleList([nn.Sequential(nn.Linear(n, width), nn.SiLU(), nn.Linear(width, width))
                                   for _ in STAGES])
        self.stage_embedding = nn.Embedding(len(STAGES), width)

    def forward(self, stage: torch.Tensor, hand_goal: torch.Tensor, has_hand: torch.Tensor,
                pelvis_goal: torch.Tensor, has_pelvis: torch.Tensor, hands_now: torch.Tensor | None = None,
                facing: torch.Tensor | None = None, has_facing: torch.Tensor | None = None,
                drop: torch.Tensor | None = None) -> torch.Tensor:
        keep = torch.ones_like(has_hand, dtype=torch.bool) if drop is None else ~drop.to(torch.bool)
        h = (has_hand.to(torch.bool) & keep).to(hand_goal.dtype)[:, None]
        p = (has_pelvis.to(torch.bool) & keep).to(hand_goal.dtype)[:, None]
        parts = [hand_goal * h, pelvis_goal * p, h, p]
        if self.features == "relative":
            b = len(stage)
            if hands_now is None:
                raise ValueError("a 'relative' goal encoder needs hands_now (the last given frame's index knuckles)")
            if facing is None or has_facing is None:
                facing, has_facing = hand_goal.new_zeros(b, 2), torch.zeros(b, dtype=torch.bool, device=stage.device)
            f = (has_facing.to(torch.bool) & keep).to(hand_goal.dtype)[:, None]
            parts += [(hand_goal[:, None] - hands_now).reshape(b, 6) * h, facing * f, f]
        v = torch.cat(parts, dim=-1)
        out = torch.stack([mlp(v) for mlp in self.mlps], dim=1)  # (B, stages, width)
        out = out.gather(1, stage.view(-1, 1, 1).expand(-1, 1, out.shape[-1]))[:, 0]
        return out + self.stage_embedding(stage)
