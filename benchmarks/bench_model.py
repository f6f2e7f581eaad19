"""Generator speed: one window (W = 16, history 2) at batch 1, the voxels given, CPU threads as set.

- ``window_ms_default``: the default preset (its DDIM steps), condition tokens computed once and
  the denoiser run once per sampler step; median of 20 windows after 3 warm-up windows.
- ``window_ms_release``: the release preset (8 layers, width 512, 100 DDPM steps), median of 5,
  in the same run, so ``window_speedup_default_vs_release`` is a ratio measured on one machine state.
- ``scheduler_ms``: one stage-scheduler evaluation of a window (default preset).
Weights are freshly initialised: the timing does not depend on their values. Torch runs one
intra-op thread, the rollout's setting (``RolloutSettings.threads``): at batch 1 a second thread
costs more in hand-offs than it gains (``window_ms_default_2_threads``, same run)."""

from __future__ import annotations

import numpy as np
import torch

from benchmarks import Result, median_seconds
from hsi_sim.model.config import PRESETS
from hsi_sim.model.denoiser import MotionDenoiser
from hsi_sim.model.generator import MotionGenerator
from hsi_sim.model.stage_scheduler import StageScheduler

METRICS = ("window_ms_default", "window_ms_release", "window_speedup_default_vs_release", "scheduler_ms",
           "window_ms_default_2_threads")


def _conditions(cfg) -> dict:
    g = torch.Generator().manual_seed(0)
    return {"text": torch.randn(1, cfg.text_dim, generator=g), "progress": torch.tensor([42]),
            "voxels": (torch.rand(1, 64, 32, 32, generator=g) < 0.1).float(), "stage": torch.tensor([0]),
            "hand_goal": torch.zeros(1, 3), "has_hand_goal": torch.tensor([False]),
            "pelvis_goal": torch.tensor([[0.8, 0.0]]), "has_pelvis_goal": torch.tensor([True]),
            "need_scene": torch.tensor([True])}


def _window_ms(preset: str, repeats: int) -> float:
    torch.manual_seed(0)
    cfg = PRESETS[preset]["generator"]
    gen = MotionGenerator(MotionDenoiser(cfg), {"mean": np.zeros((28, 3)), "std": np.ones((28, 3))})
    cond, hist = _conditions(cfg), np.zeros((1, cfg.history, 28, 3), np.float32)
    return 1000.0 * median_seconds(lambda: gen.sample(hist, cond, torch.Generator().manual_seed(1)),
                                   repeats=repeats, warmup=3 if repeats > 5 else 1)


def run() -> list[Result]:
    threads = torch.get_num_threads()
    torch.set_num_threads(2)
    default_2 = _window_ms("default", 20)
    torch.set_num_threads(1)
    default = _window_ms("default", 20)
    release = _window_ms("release", 5)
    cfg = PRESETS["default"]["scheduler"]
    net = StageScheduler(cfg).eval()
    x, text, prog = torch.randn(1, cfg.frames, cfg.joints * 3), torch.randn(1, cfg.text_dim), torch.tensor([42])
    with torch.no_grad():
        sched = 1000.0 * median_seconds(lambda: net(x, text, prog), repeats=50, warmup=5)
    torch.set_num_threads(threads)
    return [
        Result("window_ms_default", default, "ms", "lower", 50.0),
        Result("window_ms_release", release, "ms", "lower"),
        Result("window_speedup_default_vs_release", release / default, "x", "higher"),
        Result("scheduler_ms", sched, "ms", "lower"),
        Result("window_ms_default_2_threads", default_2, "ms", "lower"),
    ]
