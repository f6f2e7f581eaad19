"""The motion denoiser: a transformer encoder over condition tokens and W motion tokens.

Tokens: [diffusion step t, text + progress, scene, goal, motion_1 .. motion_W]. A motion token is
the frame's normalized joints (28 · 3) through a linear layer, plus a learned position and a
learned "given / generated" embedding (the first ``history`` frames are given, clean). The
output at the motion tokens, through a linear layer, is the prediction of x0 (normalized
joints); the samplers (``hsi_sim.diffusion``) turn predictions into samples.

Conditions (a dict of tensors, batch first): ``text`` (B, text_dim) sentence embeddings,
``progress`` (B,) frames since the stage began (30 fps), ``voxels`` (B, 64, 32, 32), ``stage``
(B,) int64, ``hand_goal`` (B, 3), ``has_hand_goal`` (B,), ``pelvis_goal`` (B, 2),
``has_pelvis_goal`` (B,), ``need_scene`` (B,) bool (False: a learned null scene token); for
``goal_features`` "relative" also ``hands_now`` (B, 2, 3) the left / right index knuckle of the
last given frame and ``facing_goal`` (B, 2) (cos, sin) with ``has_facing_goal`` (B,); optionally
``drop_text`` / ``drop_goal`` (B,) bool (classifier-free guidance on the text / the goal). :meth:`condition_tokens` is
computed once per window and reused over all denoising steps."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from hsi_sim.model.config import GeneratorConfig
from hsi_sim.model.goal_encoder import GoalEncoder
from hsi_sim.model.scene_encoder import SceneEncoder, encoder_stack
from hsi_sim.model.text import TextProgressToken, sinusoid

CONDITION_TOKENS = 4


def single_conditions(text: np.ndarray, progress: int, voxels: np.ndarray, stage: int, hand_goal: np.ndarray,
                      has_hand_goal: bool, pelvis_goal: np.ndarray, has_pelvis_goal: bool,
                      need_scene: bool, facing_goal: np.ndarray | None = None) -> dict[str, torch.Tensor]:
    """The condition dict (module docstring) of one window, as a batch of one, from numpy values;
    ``facing_goal`` (cos, sin) in the window's frame or None (``hands_now`` is the sampler's: it
    comes from the history)."""
    def b(a, dtype=torch.float32) -> torch.Tensor:
        return torch.as_tensor(np.asarray(a), dtype=dtype)[None]
    return {"text": b(text), "progress": b(progress, torch.int64), "voxels": b(voxels),
            "stage": b(stage, torch.int64), "hand_goal": b(hand_goal), "has_hand_goal": b(has_hand_goal, torch.bool),
            "pelvis_goal": b(pelvis_goal), "has_pelvis_goal": b(has_pelvis_goal, torch.bool),
            "need_scene": b(need_scene, torch.bool),
            "facing_goal": b(np.zeros(2) if facing_goal is None else facing_goal),
            "has_facing_goal": b(facing_goal is not None, torch.bool)}


class MotionDenoiser(nn.Module):
    """x_t (B, W, 28 · 3), t (B,), condition tokens (B, 4, width) -> x0 prediction (B, W, 28 · 3)."""

    def __init__(self, cfg: GeneratorConfig) -> None:
        super().__init__()
        self.cfg = cfg
        w, d = cfg.width, cfg.joints * 3
        self.text = TextProgressToken(cfg.text_dim, w, cfg.use_progress)
        self.scene = SceneEncoder(cfg)
        self.null_scene = nn.Parameter(torch.zeros(w))
        self.goal = GoalEncoder(w, cfg.goal_features)
        self.time = nn.Sequential(nn.Linear(w, w), nn.SiLU(), nn.Linear(w, w))
        self.motion_in = nn.Linear(d, w)
        self.given = nn.Embedding(2, w)
        self.pos = nn.Parameter(torch.randn(1, CONDITION_TOKENS + cfg.frames, w) * 0.02)
        self.blocks = encoder_stack(w, cfg.heads, cfg.ff, cfg.layers, cfg.dropout)
        self.norm = nn.LayerNorm(w)
        self.motion_out = nn.Linear(w, d)
        given = torch.zeros(cfg.frames, dtype=torch.long)
        given[: cfg.history] = 1
        self.register_buffer("given_index", given, persistent=False)

    def condition_tokens(self, cond: dict[str, torch.Tensor]) -> torch.Tensor:
        """(B, 3, width): text + progress, scene (null where not needed), goal."""
        text = self.text(cond["text"], cond["progress"], cond.get("drop_text"))
        scene = self.scene(cond["voxels"])
        scene = torch.where(cond["need_scene"][:, None], scene, self.null_scene.to(scene.dtype).expand_as(scene))
        goal = self.goal(cond["stage"], cond["hand_goal"], cond["has_hand_goal"], cond["pelvis_goal"],
                         cond["has_pelvis_goal"], cond.get("hands_now"), cond.get("facing_goal"),
                         cond.get("has_facing_goal"), cond.get("drop_goal"))
        return torch.stack([text, scene, goal], dim=1)

    def forward(self, x_t: torch.Tensor, t: torch.Tensor, tokens: torch.Tensor | dict) -> torch.Tensor:
        """``tokens``: :meth:`condition_tokens` output, or the condition dict itself (computed here, so
        one forward call holds every parameter, as DistributedDataParallel wants)."""
        if isinstance(tokens, dict):
            tokens = self.condition_tokens(tokens)
        time = self.time(sinusoid(t, self.cfg.width))[:, None]
        motion = self.motion_in(x_t) + self.given(self.given_index)[None]
        h = torch.cat([time, tokens, motion], dim=1) + self.pos
        h = self.norm(self.blocks(h))
        return self.motion_out(h[:, CONDITION_TOKENS:])
