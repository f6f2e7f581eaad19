"""The generator: denoiser + noise schedule + sampler + normalization, one window at a time.

:meth:`MotionGenerator.sample` takes the canonical history (B, H, 28, 3) in metres and the
conditions (``denoiser`` docstring) and returns the canonical window (B, W, 28, 3) in metres whose
first H frames are the history exactly. Classifier-free guidance on the text:
x0 = x0(∅) + s · (x0(text) − x0(∅)) for ``guidance`` s ≠ 1; on the goal (a policy trained with
``goal_dropout``): x0 = x0(no goal) + g · (x0 − x0(no goal)) for ``goal_guidance`` g ≠ 1 (default
the config's; per stage kind :meth:`MotionGenerator.goal_scale`), applied after the text's; the
guided variants share one network call. The "relative" goal's ``hands_now`` is taken from the history here."""

from __future__ import annotations

import os

import numpy as np
import torch

from hsi_sim import skeleton as sk
from hsi_sim.diffusion.samplers import Guide, make_sampler
from hsi_sim.diffusion.schedule import NoiseSchedule
from hsi_sim.errors import UserError
from hsi_sim.model.checkpoint import load_network
from hsi_sim.model.config import GeneratorConfig
from hsi_sim.model.denoiser import MotionDenoiser


def hands_now(history: torch.Tensor) -> torch.Tensor:
    """(B, 2, 3): the left and right index knuckles of the last frame of canonical history (B, H, 28, 3), m."""
    return history[:, -1, list(sk.INDEX_FINGERS)]


class MotionGenerator:
    """A trained (or fresh) denoiser with its sampling settings and motion statistics."""

    def __init__(self, network: MotionDenoiser, stats: dict, sampler: str | None = None, steps: int | None = None,
                 guidance: float = 1.0, guide_steps: int = 0, goal_guidance: float | None = None) -> None:
        cfg = network.cfg
        self.network, self.cfg = network.eval(), cfg
        self.mean = torch.as_tensor(np.asarray(stats["mean"]), dtype=torch.float32)
        self.std = torch.as_tensor(np.asarray(stats["std"]), dtype=torch.float32)
        self.schedule = NoiseSchedule(cfg.diffusion_steps)
        name = sampler or cfg.sampler
        steps = cfg.sampler_steps if steps is None else steps  # 0 is a value to refuse, not "the default"
        if not 1 <= steps <= cfg.diffusion_steps:
            raise UserError(f"the denoising steps must be 1..{cfg.diffusion_steps} for this policy, got {steps}; "
                            f"leave --steps out for its {cfg.sampler_steps}")
        self.sampler = make_sampler(name, self.schedule, steps, guide_steps)
        self.guidance = float(guidance)
        self.goal_guidance = float(cfg.goal_guidance if goal_guidance is None else goal_guidance)
        self.goal_guidance_stages = {} if goal_guidance is not None else dict(cfg.goal_guidance_stages)

    def goal_scale(self, stage_kind: str | None) -> float:
        """The goal-guidance scale g for a window of ``stage_kind``: the config's per-stage scale where
        it names that kind (unless an explicit ``goal_guidance`` was given), else ``goal_guidance``."""
        return float(self.goal_guidance_stages.get(stage_kind, self.goal_guidance))

    source: str = "this generator"  # what to name when its output is unusable
    folder: str | None = None  # the folder it was loaded from (None: made in memory)

    @classmethod
    def load(cls, folder: str | os.PathLike, **kwargs) -> "MotionGenerator":
        network, meta = load_network(folder, "generator", MotionDenoiser)
        gen = cls(network, meta["stats"], **kwargs)
        gen.source, gen.folder = f"the generator in {folder}", str(folder)
        return gen

    def normalize(self, motion: torch.Tensor) -> torch.Tensor:
        return (motion - self.mean) / self.std

    def denormalize(self, motion: torch.Tensor) -> torch.Tensor:
        return motion * self.std + self.mean

    @torch.no_grad()
    def sample(self, history: np.ndarray | torch.Tensor, cond: dict[str, torch.Tensor],
               generator: torch.Generator | None = None, guide: Guide | None = None,
               stage_kind: str | None = None) -> np.ndarray:
        """history (B, H, 28, 3) canonical metres -> window (B, W, 28, 3) canonical metres (float32).

        ``guide(x0, t)`` sees and returns normalized predictions (B, W, 28 · 3); ``stage_kind`` picks
        the goal-guidance scale (:meth:`goal_scale`)."""
        cfg = self.cfg
        g_goal = self.goal_scale(stage_kind)
        metres = torch.as_tensor(np.asarray(history), dtype=torch.float32)
        b = metres.shape[0]
        hist = self.normalize(metres).reshape(b, cfg.history, -1)
        cond = {**cond, "hands_now": hands_now(metres)}
        tokens = self.network.condition_tokens(cond)
        if self.guidance != 1.0:
            null = self.network.condition_tokens({**cond, "drop_text": torch.ones(b, dtype=torch.bool)})
        if g_goal != 1.0:
            no_goal = self.network.condition_tokens({**cond, "drop_goal": torch.ones(b, dtype=torch.bool)})

        extra = ([null] if self.guidance != 1.0 else []) + ([no_goal] if g_goal != 1.0 else [])
        variants, k = (torch.cat([tokens, *extra]), 1 + len(extra)) if extra else (tokens, 1)

        def denoise(x: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
            # the conditioned, text-free and goal-free predictions in one batch of k·B
            out = self.network(x.repeat(k, 1, 1), t.repeat(k), variants).split(b) if k > 1 else [self.network(x, t, tokens)]
            x0, rest = out[0], list(out[1:])
            if self.guidance != 1.0:
                x0_null = rest.pop(0)
                x0 = x0_null + self.guidance * (x0 - x0_null)
            if g_goal != 1.0:
                x0_free = rest.pop(0)
                x0 = x0_free + g_goal * (x0 - x0_free)
            return x0

        x0 = self.sampler.sample(denoise, (b, cfg.frames, cfg.joints * 3), hist, generator, guide)
        out = self.denormalize(x0.reshape(b, cfg.frames, cfg.joints, 3)).numpy()
        if not np.isfinite(out).all():  # finite but wild weights (a damaged file) overflow here
            raise UserError(f"{self.source} produced NaN or infinite motion: its weights are damaged or diverged; "
                            "retrain it or copy it again")
        return out
