"""Rollout throughput: output frames (30 fps) per wall second of a full rollout.

A walk across living_room_01 (a fixed 8 windows = 336 output frames: the arrival rule is off so
both configurations do the same work) through everything a rollout does per window — dual voxels,
diffusion with the guides, turning on the spot when the way lies behind, the stage scheduler,
object bookkeeping — and the IK of all frames at the end (the checks report is not included, nor
the engine's setup: the scene SDF is computed when the engine is made; until 2026-12-13 the first
window computed it, about 0.35 s of a 1.4 s run). ``rollout_frames_per_s`` uses the trained
default policy when ``policies/default`` has one (fresh default-size weights otherwise; speed
does not depend on weight values); ``rollout_frames_per_s_release`` the release configuration
(8 layers, width 512, 100 DDPM steps) with fresh weights, measured in the same run."""

from __future__ import annotations

import time

import numpy as np
import torch

from benchmarks import Result
from hsi_sim.humanoid.shape import BodyShape
from hsi_sim.model.config import PRESETS
from hsi_sim.model.denoiser import MotionDenoiser
from hsi_sim.model.generator import MotionGenerator
from hsi_sim.model.stage_scheduler import StageScheduler
from hsi_sim.model.text import text_encoder
from hsi_sim.planner.stages import Stage
from hsi_sim.rollout.engine import RolloutEngine, RolloutSettings, start_pose
from hsi_sim.rollout.finish import finish
from hsi_sim.rollout.policy import Policy, load_policy
from hsi_sim.scene import load_scene

METRICS = ("rollout_frames_per_s", "rollout_frames_per_s_release")
WINDOWS = 8


def _fresh(preset: str) -> Policy:
    torch.manual_seed(0)
    g, s = PRESETS[preset]["generator"], PRESETS[preset]["scheduler"]
    stats = {"mean": np.zeros((28, 3)), "std": np.ones((28, 3))}
    pose = BodyShape.default().rest - BodyShape.default().rest[0] * (1, 1, 0)
    return Policy(None, MotionGenerator(MotionDenoiser(g), stats, guide_steps=2), StageScheduler(s).eval(), stats,
                  text_encoder(g.text_encoder), pose)


def _frames_per_s(policy: Policy) -> float:
    scene = load_scene("living_room_01")
    scene.grid()
    engine = RolloutEngine(scene, policy, RolloutSettings(seed=0, arrive_m=-1.0, max_windows=WINDOWS))
    policy.text.encode(["walk to the sofa"])
    nav = scene.walkable(0.25)
    a, b = nav.nearest_walkable(np.array([-2.0, 0.0]), 2.0), nav.nearest_walkable(np.array([2.0, 0.0]), 2.0)
    state = engine.begin(start_pose(policy.start_pose, a, 0.0))
    t0 = time.perf_counter()
    engine.run(state, [Stage("locomotion", "walk", "walk to the sofa", pelvis_goal=b)])
    finish(scene, state, {}, checks=False)
    return (len(state.joints) - 1) / (time.perf_counter() - t0)


def run() -> list[Result]:
    try:
        default = load_policy(None, guide_steps=2)
    except Exception:  # no trained policy here: the same network size with fresh weights
        default = _fresh("default")
    _frames_per_s(default)  # warm-up: caches, allocations
    fps = float(np.median([_frames_per_s(default) for _ in range(3)]))
    release = _fresh("release")
    fps_release = _frames_per_s(release)
    return [Result("rollout_frames_per_s", fps, "frames/s", "higher", 300.0),
            Result("rollout_frames_per_s_release", fps_release, "frames/s", "higher")]
