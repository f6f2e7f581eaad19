"""One episode end to end: instructions in one scene -> plan -> rollout -> episode record (+ video).

``run_episode`` plans each instruction from the character's state after the previous one (held
object, posture), rolls its stages out, and stops at the first failed stage. The episode is
saved under ``out`` (``episode.npz``, ``episode.json``; ``episode.mp4`` with ``video``); on Ctrl-C
what was generated so far is finished and saved (``"interrupted": true``) before the interrupt
propagates. Nothing is written before the inputs are checked (scene, policy, start, grounding)."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hsi_sim import skeleton as sk
from hsi_sim.episode.record import Episode, save_episode
from hsi_sim.errors import UserError
from hsi_sim.paths import writable_folder
from hsi_sim.planner.stages import CharacterState
from hsi_sim.rollout.engine import OUT_FPS, RolloutEngine, RolloutSettings, start_pose
from hsi_sim.rollout.finish import finish
from hsi_sim.rollout.policy import load_policy
from hsi_sim.scene import Scene, load_scene


@dataclass
class Instruction:
    text: str
    goal: np.ndarray | None = None  # (3,) world m; overrides grounding


def default_start(scene: Scene) -> tuple[float, float, float]:
    """The walkable spot nearest the room's centre, facing +x."""
    b = scene.index.bounds
    centre = np.array([(b[0] + b[2]) / 2, (b[1] + b[3]) / 2])
    spot = scene.walkable(0.25).nearest_walkable(centre, 5.0)
    if spot is None:
        raise UserError(f"{scene.name} has no walkable floor for the character to start on")
    return float(spot[0]), float(spot[1]), 0.0


def run_episode(scene_ref: str, instructions: list[Instruction], out: str | Path, policy: str | None = None,
                start: tuple[float, float, float] | None = None, seed: int = 0, steps: int | None = None,
                video: bool = False, settings: RolloutSettings | None = None, on_stage=None,
                checks: bool = True) -> Episode:
    """``start`` = (x m, y m, heading degrees). ``on_stage(result)`` after each stage (progress)."""
    from hsi_sim.planner.planner import Planner

    if not instructions:
        raise UserError("no instruction given")
    t0 = time.perf_counter()
    out = writable_folder(out)
    scene = load_scene(scene_ref)
    pol = load_policy(policy, steps=steps, guide_steps=2)
    engine = RolloutEngine(scene, pol, settings or RolloutSettings(seed=seed))
    x, y, heading_deg = start if start is not None else default_start(scene)
    state = engine.begin(start_pose(pol.start_pose, np.array([x, y]), np.deg2rad(heading_deg)))
    char = CharacterState(np.array([x, y]), float(np.deg2rad(heading_deg)))
    planner = Planner(scene)
    first_plan = planner.plan(instructions[0].text, char, instructions[0].goal)  # grounding errors before any work
    t_setup = time.perf_counter() - t0
    meta = {"scene": scene.name, "instructions": [i.text for i in instructions], "seed": seed,
            "policy": str(pol.folder), "sampler": type(pol.generator.sampler).__name__,
            "sampler_steps": len(pol.generator.sampler.timesteps()), "start": [x, y, heading_deg],
            "speed_m": engine.settings.speed_m,
            "plans": [], "interrupted": False}
    t_gen = time.perf_counter()
    interrupted = False
    try:
        for k, ins in enumerate(instructions):
            plan = first_plan if k == 0 else planner.plan(ins.text, char, ins.goal, object_poses=engine.objects.poses)
            meta["plans"].append(plan.as_json())
            before = len(state.stages)
            engine.run(state, plan.stages, progress=on_stage)
            done = state.stages[before:]
            if len(done) < len(plan.stages) or not all(r.success for r in done):
                break
            char = plan.final_state
            last = state.joints[-1]
            char.pelvis_xy, char.heading = last[sk.PELVIS, :2].copy(), float(sk.heading(last))
        last_stage = state.stages[-1] if state.stages else None
        if last_stage is not None and last_stage.success and last_stage.stage.kind != "locomotion":
            engine.hold(state, last_stage, engine.settings.hold_windows)
    except KeyboardInterrupt:
        interrupted = True
    t_gen = time.perf_counter() - t_gen
    results = [r.as_json() for r in state.stages]
    planned = sum(len(p["stages"]) for p in meta["plans"])
    meta.update(stages=results, interrupted=interrupted,
                success=bool(results) and not interrupted and len(results) == planned
                and all(r["success"] for r in results) and len(meta["plans"]) == len(instructions))
    ep = finish(scene, state, meta, checks=checks)
    frames = ep.frames
    ep.meta["timings"].update({"setup_s": round(t_setup, 3), "generate_s": round(t_gen, 3),
                               **{k: round(v, 3) for k, v in state.timings.items()},
                               "frames": frames, "seconds_of_motion": round(frames / OUT_FPS, 2),
                               "frames_per_s": round((frames - 1) / max(t_gen, 1e-9), 1),
                               "total_s": round(time.perf_counter() - t0, 3)})
    save_episode(out, ep)
    if video and not interrupted:
        render_episode(scene, ep, out / "episode.mp4")
    if interrupted:
        raise KeyboardInterrupt
    return ep


def render_episode(scene: Scene, ep: Episode, path: Path, width: int = 640, height: int = 480) -> Path:
    """MP4 of the episode, each frame captioned with its stage's text."""
    from hsi_sim.render.video import FollowCamera, TrajectoryRenderer, caption, write_mp4

    data = scene.make_data()
    qpos = np.repeat(data.qpos[None], ep.frames, axis=0)
    qpos[:, scene.qpos_index] = ep.qpos
    if ep.object_names:
        qpos[:, scene.object_qpos_index(ep.object_names)] = ep.object_qpos
    texts = [s["text"] for s in ep.meta.get("stages", [])]
    label = [texts[k] if 0 <= k < len(texts) else "" for k in ep.stage]
    with TrajectoryRenderer(scene.model, width, height, camera=FollowCamera(), track_body="humanoid/pelvis",
                            max_geom=40000, bounds=scene.index.bounds) as r:
        frames = (caption(img, label[i]) for i, img in enumerate(r.frames(qpos)))
        video, _ = write_mp4(frames, path, fps=ep.fps)
    return video
