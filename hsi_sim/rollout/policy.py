"""A policy folder as the rollout uses it: the generator and the stage scheduler, loaded together.

``policies/NAME/`` holds ``generator.*`` and ``scheduler.*`` (``hsi_sim.model.checkpoint``). Both
must share the text encoder and the window length; a folder without a scheduler still rolls out,
with stages ended by their goals and the length guard only."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from hsi_sim import paths
from hsi_sim.errors import UserError
from hsi_sim.model.checkpoint import load_network
from hsi_sim.model.generator import MotionGenerator
from hsi_sim.model.stage_scheduler import StageScheduler
from hsi_sim.model.text import TextEncoder, text_encoder

DEFAULT_POLICY = "default"


@dataclass
class Policy:
    folder: Path
    generator: MotionGenerator
    scheduler: StageScheduler | None
    scheduler_stats: dict | None
    text: TextEncoder
    start_pose: np.ndarray  # (28, 3) canonical standing pose the rollout starts from

    @property
    def threshold(self) -> float:
        return self.scheduler.cfg.threshold if self.scheduler is not None else 1.0

    def stage_end_probability(self, window: np.ndarray, text: np.ndarray, progress: int) -> float:
        """p(stage ends) for a canonical window (W, 28, 3) m, a text embedding, the progress frame."""
        if self.scheduler is None:
            return 0.0
        mean, std = self.scheduler_stats["mean"], self.scheduler_stats["std"]
        x = torch.as_tensor(((window - mean) / std).reshape(1, len(window), -1), dtype=torch.float32)
        return float(self.scheduler.probability(x, torch.as_tensor(text[None]), torch.tensor([progress]))[0])


def resolve_policy(name_or_path: str | os.PathLike | None) -> Path:
    """A folder path, or a name under ``policies/`` (default ``policies/default``)."""
    p = Path(name_or_path) if name_or_path else paths.policies_dir() / DEFAULT_POLICY
    if not p.is_dir() and not p.is_absolute() and (paths.policies_dir() / p).is_dir():
        p = paths.policies_dir() / p
    if not (p / "generator.json").is_file():
        raise UserError(f"no trained policy in {p} (generator.json missing); train one with `hsi-sim train generator "
                        f"--out {p}` or pass --policy")
    return p


def load_policy(name_or_path: str | os.PathLike | None = None, sampler: str | None = None, steps: int | None = None,
                guidance: float = 1.0, guide_steps: int = 0, goal_guidance: float | None = None) -> Policy:
    """The policy folder's networks; ``goal_guidance`` None: the generator config's scale."""
    folder = resolve_policy(name_or_path)
    generator = MotionGenerator.load(folder, sampler=sampler, steps=steps, guidance=guidance, guide_steps=guide_steps,
                                     goal_guidance=goal_guidance)
    scheduler, stats = None, None
    if (folder / "scheduler.json").is_file():
        scheduler, meta = load_network(folder, "scheduler", StageScheduler)
        stats = meta["stats"]
        if scheduler.cfg.text_encoder != generator.cfg.text_encoder or scheduler.cfg.frames != generator.cfg.frames:
            raise UserError(f"the scheduler and the generator in {folder} do not match (text encoder or window "
                            "length differ); train them on the same settings")
    pose_file = folder / "start_pose.json"
    try:
        pose = np.asarray(json.loads(pose_file.read_text())["joints"], np.float64).reshape(28, 3)
    except (OSError, KeyError, ValueError) as e:
        raise UserError(f"{pose_file} is missing or damaged ({e}); retrain or copy the policy folder again") from None
    if not np.isfinite(pose).all():
        raise UserError(f"{pose_file} holds NaN or infinite joint positions; retrain or copy the policy folder again")
    return Policy(folder, generator, scheduler, stats, text_encoder(generator.cfg.text_encoder), pose)
