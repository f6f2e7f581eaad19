"""What is trained: one small class per network (build, loss, validation), like mink's tasks.

:class:`GeneratorTask` — x0-prediction diffusion loss on the generated frames:
  L = ‖x̂0 − x0‖² over frames H..W−1 + λ_vel ‖Δx̂0 − Δx0‖² over the frame differences from H−1 on,
  + λ_contact · mean over the windows holding a hand contact (grasp, touch, release) of
  ‖x̂0 − x0‖² of that hand's index knuckle at the contact frame and its neighbours (normalized units),
  + λ_bone · mean over bones and generated frames of (|x̂0_j − x̂0_parent(j)| − |x0_j − x0_parent(j)|)²
  in cm² (metres from the motion statistics; the data's bones are the skeleton's, so this holds the
  generated skeleton rigid),
  with x_t = √ᾱ_t x0 + √(1 − ᾱ_t) ε, t ~ U{1..T}, and x_t's history frames set to x0's (clean, as
  in sampling); the text is dropped with probability ``text_dropout`` and, independently, the whole
  goal with probability ``goal_dropout`` (classifier-free guidance on either).
  Validation: the same loss at fixed (t, ε) on the eval windows, and the error (m, mean per joint)
  of few-step samples against the data.
:class:`SchedulerTask` — BCE on ``stage_end`` with the positives weighted by neg / pos; validation:
  loss, precision, recall, F1 and accuracy at the config's threshold on every eval window."""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from hsi_sim import skeleton as sk
from hsi_sim.diffusion.schedule import NoiseSchedule
from hsi_sim.model.config import GeneratorConfig, SchedulerConfig
from hsi_sim.model.denoiser import MotionDenoiser
from hsi_sim.model.generator import MotionGenerator
from hsi_sim.model.stage_scheduler import StageScheduler
from hsi_sim.train.window_cache import WindowBatches

VALIDATION_WINDOWS = 2048
SAMPLED_WINDOWS = 64


def _chunks(n: int, size: int):
    for lo in range(0, n, size):
        yield np.arange(lo, min(n, lo + size))


def _validation_rows(n: int, count: int) -> np.ndarray:
    return np.unique(np.linspace(0, n - 1, min(n, count)).round().astype(np.int64))


def contact_error(pred: torch.Tensor, x0: torch.Tensor, frame: torch.Tensor, hand: torch.Tensor,
                  history: int) -> torch.Tensor:
    """Mean squared error (normalized units) of the contact hand's index knuckle at the contact frame
    and its generated neighbours, over the windows with a contact (``frame`` >= 0); 0 without any.
    pred / x0 (B, W, 28 · 3); frame, hand (B,) int64 (0 left, 1 right)."""
    rows = torch.nonzero(frame >= 0).flatten()
    if len(rows) == 0:
        return pred.new_zeros(())
    b, w = pred.shape[:2]
    joints = torch.tensor(sk.INDEX_FINGERS, device=pred.device)[hand[rows]]
    err = []
    for d in (-1, 0, 1):
        f = (frame[rows] + d).clamp(history, w - 1)
        p = pred.view(b, w, -1, 3)[rows, f, joints]
        t = x0.view(b, w, -1, 3)[rows, f, joints]
        err.append(((p - t) ** 2).mean(dim=-1))
    return torch.stack(err).mean()


def bone_error(pred: torch.Tensor, x0: torch.Tensor, mean: torch.Tensor, std: torch.Tensor, history: int) -> torch.Tensor:
    """Mean squared difference (cm²) between the predicted and the true bone lengths over the generated
    frames. pred / x0 (B, W, 28 · 3) normalized; mean / std (28, 3) m."""
    b, w = pred.shape[:2]
    parents = list(sk.PARENTS[1:])  # every joint but the pelvis ends the bone from its parent

    def lengths(x: torch.Tensor) -> torch.Tensor:
        m = x.view(b, w, -1, 3)[:, history:] * std + mean
        return (m[:, :, 1:] - m[:, :, parents]).norm(dim=-1)

    return (((lengths(pred) - lengths(x0)) * 100.0) ** 2).mean()


class GeneratorTask:
    kind = "generator"

    def __init__(self, cfg: GeneratorConfig, velocity_loss: float = 1.0, contact_loss: float = 0.0,
                 bone_loss: float = 0.0, stats: dict | None = None) -> None:
        self.cfg, self.velocity_loss, self.contact_loss = cfg, float(velocity_loss), float(contact_loss)
        self.bone_loss = float(bone_loss)
        if self.bone_loss > 0 and stats is None:
            raise ValueError("the bone loss needs the motion statistics (metres from normalized units)")
        self.mean, self.std = ((torch.as_tensor(np.asarray(stats[k]), dtype=torch.float32) for k in ("mean", "std"))
                               if stats is not None else (None, None))
        self.schedule = NoiseSchedule(cfg.diffusion_steps)

    def build(self) -> MotionDenoiser:
        return MotionDenoiser(self.cfg)

    def _loss(self, model: MotionDenoiser, batch: dict, t: torch.Tensor, noise: torch.Tensor,
              drop: torch.Tensor, drop_goal: torch.Tensor | None = None) -> torch.Tensor:
        h = self.cfg.history
        x0 = batch["motion"]
        x_t = self.schedule.q_sample(x0, t, noise)
        x_t[:, :h] = x0[:, :h]
        pred = model(x_t, t, {**batch, "drop_text": drop, "drop_goal": drop_goal})
        loss = F.mse_loss(pred[:, h:], x0[:, h:])
        if self.velocity_loss > 0:
            loss = loss + self.velocity_loss * F.mse_loss(pred[:, h:] - pred[:, h - 1:-1], x0[:, h:] - x0[:, h - 1:-1])
        if self.contact_loss > 0 and "contact_frame" in batch:
            loss = loss + self.contact_loss * contact_error(pred, x0, batch["contact_frame"], batch["contact_hand"], h)
        if self.bone_loss > 0:
            loss = loss + self.bone_loss * bone_error(pred, x0, self.mean, self.std, h)
        return loss

    def loss(self, model: MotionDenoiser, batch: dict, gen: torch.Generator) -> torch.Tensor:
        b = len(batch["motion"])
        t = torch.randint(1, self.cfg.diffusion_steps + 1, (b,), generator=gen)
        noise = torch.randn(batch["motion"].shape, generator=gen)
        drop = torch.rand(b, generator=gen) < self.cfg.text_dropout
        drop_goal = torch.rand(b, generator=gen) < self.cfg.goal_dropout if self.cfg.goal_dropout > 0 else None
        return self._loss(model, batch, t, noise, drop, drop_goal)

    @torch.no_grad()
    def validate(self, model: MotionDenoiser, batches: WindowBatches, stats: dict) -> dict[str, float]:
        model.eval()
        rows = _validation_rows(len(batches), VALIDATION_WINDOWS)
        gen = torch.Generator().manual_seed(1234)
        total, count = 0.0, 0
        for chunk in np.array_split(rows, max(1, len(rows) // 256)):
            batch = batches.batch(chunk, np.random.default_rng(0))
            b = len(chunk)
            t = torch.randint(1, self.cfg.diffusion_steps + 1, (b,), generator=gen)
            noise = torch.randn(batch["motion"].shape, generator=gen)
            total += float(self._loss(model, batch, t, noise, torch.zeros(b, dtype=torch.bool))) * b
            count += b
        sample_rows = _validation_rows(len(batches), SAMPLED_WINDOWS)
        batch = batches.batch(sample_rows, np.random.default_rng(0))
        generator = MotionGenerator(model, stats)
        h, b = self.cfg.history, len(sample_rows)
        true = generator.denormalize(batch["motion"].reshape(b, self.cfg.frames, self.cfg.joints, 3))
        out = generator.sample(true[:, :h].numpy(), batch, torch.Generator().manual_seed(0))
        err = np.linalg.norm(out[:, h:] - true[:, h:].numpy(), axis=-1).mean()
        model.train()
        return {"val_loss": total / max(count, 1), "val_sample_error_m": float(err)}


class SchedulerTask:
    kind = "scheduler"

    def __init__(self, cfg: SchedulerConfig, pos_weight: float = 1.0) -> None:
        self.cfg, self.pos_weight = cfg, float(pos_weight)

    def build(self) -> StageScheduler:
        return StageScheduler(self.cfg)

    def loss(self, model: StageScheduler, batch: dict, gen: torch.Generator) -> torch.Tensor:
        logit = model(batch["motion"], batch["text"], batch["progress"])
        return F.binary_cross_entropy_with_logits(logit, batch["stage_end"],
                                                  pos_weight=torch.tensor(self.pos_weight))

    @torch.no_grad()
    def validate(self, model: StageScheduler, batches: WindowBatches, stats: dict) -> dict[str, float]:
        model.eval()
        probs, labels = [], []
        for chunk in _chunks(len(batches), 512):
            batch = batches.batch(chunk, np.random.default_rng(0))
            probs.append(torch.sigmoid(model(batch["motion"], batch["text"], batch["progress"])).numpy())
            labels.append(batch["stage_end"].numpy())
        model.train()
        return scheduler_metrics(np.concatenate(probs), np.concatenate(labels), self.cfg.threshold)


def scheduler_metrics(prob: np.ndarray, label: np.ndarray, threshold: float) -> dict[str, float]:
    """BCE, precision, recall, F1 and accuracy of ``prob >= threshold`` against 0/1 labels."""
    pred, pos = prob >= threshold, label > 0.5
    tp, fp, fn = int((pred & pos).sum()), int((pred & ~pos).sum()), int((~pred & pos).sum())
    precision = tp / (tp + fp) if tp + fp else 0.0
    recall = tp / (tp + fn) if tp + fn else 0.0
    f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
    p = np.clip(prob, 1e-7, 1 - 1e-7)
    bce = float(-(pos * np.log(p) + ~pos * np.log(1 - p)).mean())
    return {"val_loss": bce, "precision": precision, "recall": recall, "f1": f1,
            "accuracy": float((pred == pos).mean()), "threshold": threshold}
