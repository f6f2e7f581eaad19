"""One episode end to end: instructions in one scene -> plan -> rollout -> episode record (+ video).

``run_episode`` plans each instruction from the character's state after the previous one (held
object, posture), rolls its stages out, and stops at the first failed stage. The episode is
saved under ``out`` (``episode.npz``, ``episode.json``; ``episode.mp4`` with ``video``).

One interrupt-safe path from the inputs to the saved record, in phases:

1. **inputs**: every number (start, goals, steps, seed) is checked and the output folder is
   proven usable without writing anything (:mod:`hsi_sim.validate`);
2. **setup**: scene, policy, start pose and the first instruction's grounding: a UserError or a
   Ctrl-C here leaves the disk untouched (:class:`Interrupted` with ``saved`` None);
3. **generation** (the stages), **finish** (IK, contacts, checks) and **saving**: on Ctrl-C what
   was generated is finished (without the checks when finish itself was interrupted) and saved
   with ``"interrupted": true`` and ``"interrupted_during"``; the save itself defers a second
   Ctrl-C, so episode.npz and episode.json always come from the same run;
4. **video**: a Ctrl-C keeps the frames rendered so far and marks the record (``"video"``).

A later instruction the planner refuses (its grounding depends on where the earlier ones left the
character) ends the episode there: the record is saved (``"refused"``: which one, why) and the
UserError raised names the folder.

Files of an earlier episode in ``out`` (``overwrite``) are replaced, a stale episode.mp4 removed."""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hsi_sim import skeleton as sk
from hsi_sim import validate
from hsi_sim.episode.record import JSON, NPZ, Episode, save_episode, save_meta
from hsi_sim.errors import UserError
from hsi_sim.paths import writable_folder
from hsi_sim.planner.stages import CharacterState
from hsi_sim.rollout.engine import OUT_FPS, RolloutEngine, RolloutSettings, start_pose
from hsi_sim.rollout.finish import finish
from hsi_sim.rollout.policy import load_policy
from hsi_sim.scene import Scene, load_scene

VIDEO = "episode.mp4"
MAX_SEED = 2 ** 63 - 1
MAX_INSTRUCTION_CHARS = 1000  # the text encoder reads 256 tokens; a longer instruction is a paste gone wrong


@dataclass
class Instruction:
    text: str
    goal: np.ndarray | None = None  # (3,) world m; overrides grounding


class Interrupted(KeyboardInterrupt):
    """Ctrl-C inside :func:`run_episode`: ``phase`` (setup, generation, finish, saving, video) and
    ``saved``, the folder holding the partial record (None: nothing was written)."""

    def __init__(self, phase: str, saved: Path | None = None) -> None:
        super().__init__(phase)
        self.phase, self.saved = phase, saved


def default_start(scene: Scene) -> tuple[float, float, float]:
    """The walkable spot nearest the room's centre, facing +x."""
    b = scene.index.bounds
    centre = np.array([(b[0] + b[2]) / 2, (b[1] + b[3]) / 2])
    spot = scene.walkable(0.25).nearest_walkable(centre, 5.0)
    if spot is None:
        raise UserError(f"{scene.name} has no walkable floor for the character to start on")
    return float(spot[0]), float(spot[1]), 0.0


def check_out_folder(out: str | os.PathLike, overwrite: bool) -> Path:
    """``out`` usable as an episode folder, checked without writing anything: not a file, not an
    earlier episode unless ``overwrite``, and inside a folder this user may write to."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UserError(f"the output folder {out} is a file; choose another --out")
    if not overwrite and ((out / NPZ).exists() or (out / JSON).exists()):
        raise UserError(f"{out} already holds an episode; pass --overwrite to replace it or choose another --out")
    parent = out
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise UserError(f"cannot write to the output folder {out} ({parent} is not a writable folder); "
                        "choose another --out")
    return out


@contextlib.contextmanager
def deferred_interrupt():
    """Ctrl-C held back until the block is done (main thread only; elsewhere a no-op). Yields a
    list that holds True when one came."""
    came: list[bool] = []
    if threading.current_thread() is not threading.main_thread():
        yield came
        return
    previous = signal.signal(signal.SIGINT, lambda *_: came.append(True))
    try:
        yield came
    finally:
        signal.signal(signal.SIGINT, previous)


def _inputs(instructions: list[Instruction], start, seed, steps) -> tuple:
    if not instructions:
        raise UserError("no instruction given")
    for k, ins in enumerate(instructions):
        if not isinstance(ins.text, str) or not ins.text.strip():
            raise UserError(f"instruction {k + 1} is empty; say what to do, e.g. 'walk to the sofa'")
        if len(ins.text) > MAX_INSTRUCTION_CHARS:
            raise UserError(f"instruction {k + 1} has {len(ins.text)} characters, more than {MAX_INSTRUCTION_CHARS}; "
                            "say it in fewer words or split it into steps (`hsi-sim run`)")
        ins.goal = validate.goal(ins.goal, "the goal" if len(instructions) == 1 else f"the goal of step {k + 1}")
    seed = validate.integer(seed, "the seed", 0, MAX_SEED, "e.g. --seed 0")
    if steps is not None:
        steps = validate.integer(steps, "the denoising steps", 1, None, "e.g. --steps 10, or leave it out")
    return validate.start(start), seed, steps


def run_instruction(engine: RolloutEngine, planner, state, char: CharacterState, ins: Instruction,
                    plans: list[dict], plan=None, on_stage=None) -> tuple[CharacterState, bool]:
    """Plan one instruction from ``char`` (``plan``: already planned) and run its stages into
    ``state``, appending the plan's JSON to ``plans``. Returns (the character's state after it, whether
    every stage ran and passed by the rollout's own verdict). A planner refusal raises its UserError."""
    if plan is None:
        # the objects where the simulation has them: a planner reused across episodes (the eval's workers)
        # would otherwise plan the next episode's first instruction with the last one's put-downs
        plan = planner.plan(ins.text, char, ins.goal, object_poses=engine.objects.poses)
    plans.append(plan.as_json())
    before = len(state.stages)
    engine.run(state, plan.stages, progress=on_stage)
    done = state.stages[before:]
    if len(done) < len(plan.stages) or not all(r.success for r in done):
        return char, False
    char = plan.final_state
    if engine.objects.held is not None:  # the hand that grasped it (the generator chose it)
        char.hand = engine.objects.held.hand
    last = state.joints[-1]
    char.pelvis_xy, char.heading = last[sk.PELVIS, :2].copy(), float(sk.heading(last))
    return char, True


def hold_last_stage(engine: RolloutEngine, state) -> None:
    """A last stage that passed and is not a walk goes on ``hold_windows`` more windows, so the
    episode ends settled in it."""
    last_stage = state.stages[-1] if state.stages else None
    if last_stage is not None and last_stage.success and last_stage.stage.kind != "locomotion":
        engine.hold(state, last_stage, engine.settings.hold_windows)


def roll_out(engine: RolloutEngine, planner, state, char: CharacterState, instructions: list[Instruction],
             plans: list[dict], first_plan=None, on_stage=None) -> None:
    """Plan each instruction from the state the one before left (posture, held object, where the
    character stands) and run its stages into ``state`` (:func:`run_instruction`), appending each
    plan's JSON to ``plans``; stop at the first failed stage (the rollout's own verdict), then
    :func:`hold_last_stage`. A planner refusal of a later instruction raises its UserError (``state``
    keeps what was done)."""
    for k, ins in enumerate(instructions):
        char, ok = run_instruction(engine, planner, state, char, ins, plans,
                                   first_plan if k == 0 else None, on_stage)
        if not ok:
            break
    hold_last_stage(engine, state)


def episode_meta(engine: RolloutEngine, instructions: list[str], seed: int, start: tuple[float, float, float]) -> dict:
    """The episode record's story before anything ran: scene, instructions, seed, policy and sampler,
    start (x m, y m, heading degrees), speed; ``plans`` filled as instructions are planned."""
    pol = engine.policy
    return {"scene": engine.scene.name, "instructions": list(instructions), "seed": seed,
            "policy": str(pol.folder), "sampler": type(pol.generator.sampler).__name__,
            "sampler_steps": len(pol.generator.sampler.timesteps()),
            "stage_generators": {k: g.folder for k, g in pol.stage_generators.items()},
            "start": [float(v) for v in start],
            "speed_m": engine.settings.speed_m, "plans": [], "interrupted": False}


def run_episode(scene_ref: str, instructions: list[Instruction], out: str | Path, policy: str | None = None,
                start: tuple[float, float, float] | None = None, seed: int = 0, steps: int | None = None,
                video: bool = False, settings: RolloutSettings | None = None, on_stage=None,
                checks: bool = True, overwrite: bool = True) -> Episode:
    """``start`` = (x m, y m, heading degrees). ``on_stage(result)`` after each stage (progress).
    ``overwrite`` False refuses an ``out`` that already holds an episode. Ctrl-C: :class:`Interrupted`."""
    from hsi_sim.planner.planner import Planner

    start, seed, steps = _inputs(instructions, start, seed, steps)
    out = check_out_folder(out, overwrite)
    t0 = time.perf_counter()
    try:
        scene = load_scene(scene_ref)
        pol = load_policy(policy, steps=steps, guide_steps=2)
        engine = RolloutEngine(scene, pol, settings or RolloutSettings(seed=seed))
        x, y, heading_deg = start if start is not None else default_start(scene)
        state = engine.begin(start_pose(pol.start_pose, np.array([x, y]), np.deg2rad(heading_deg)))
        char = CharacterState(np.array([x, y]), float(np.deg2rad(heading_deg)))
        planner = Planner(scene)
        first_plan = planner.plan(instructions[0].text, char, instructions[0].goal)  # grounding errors before work
        out = writable_folder(out)
    except KeyboardInterrupt:
        raise Interrupted("setup") from None
    t_setup = time.perf_counter() - t0
    meta = episode_meta(engine, [i.text for i in instructions], seed, (x, y, heading_deg))
    t_gen = time.perf_counter()
    phase = None  # the phase a Ctrl-C stopped
    refused = None  # a later instruction the planner refused: the episode up to it is still saved
    try:
        roll_out(engine, planner, state, char, instructions, meta["plans"], first_plan, on_stage)
    except KeyboardInterrupt:
        phase = "generation"
    except UserError as e:
        refused = e
        meta["refused"] = {"instruction": len(meta["plans"]) + 1, "reason": str(e)}
    t_gen = time.perf_counter() - t_gen
    meta.update(stages=[r.as_json() for r in state.stages], interrupted=phase is not None)
    try:  # finish judges every stage and sets meta["success"]
        ep = finish(scene, state, meta, checks=checks)
    except KeyboardInterrupt:
        phase = "finish"
        meta.update(interrupted=True, success=False)
        with deferred_interrupt():
            ep = finish(scene, state, meta, checks=False)  # the motion is kept; the checks are what was cut
    if phase is not None:
        ep.meta.update(interrupted=True, interrupted_during=phase, success=False)
    frames = ep.frames
    ep.meta.setdefault("timings", {}).update({
        "setup_s": round(t_setup, 3), "generate_s": round(t_gen, 3),
        **{k: round(v, 3) for k, v in state.timings.items()},
        "frames": frames, "seconds_of_motion": round(frames / OUT_FPS, 2),
        "frames_per_s": round((frames - 1) / max(t_gen, 1e-9), 1), "total_s": round(time.perf_counter() - t0, 3)})
    with deferred_interrupt() as came:
        (out / VIDEO).unlink(missing_ok=True)  # an earlier run's video would pass for this one's
        save_episode(out, ep)
    if phase is None and came:
        phase = "saving"  # the record is complete; the Ctrl-C came while it was written
    if phase is not None:
        raise Interrupted(phase, out)
    if refused is not None:
        raise UserError(f"instruction {meta['refused']['instruction']}: {refused}; the episode up to it is saved "
                        f"in {out}") from None
    if video:
        counted: list[int] = []
        try:
            render_episode(scene, ep, out / VIDEO, frames_written=counted)
            ep.meta["video"] = {"file": VIDEO, "frames": ep.frames, "complete": True}
        except KeyboardInterrupt:
            ep.meta.update(interrupted=True, interrupted_during="video",
                           video={"file": VIDEO if counted and counted[0] else None,
                                  "frames": counted[0] if counted else 0, "complete": False})
            with deferred_interrupt():
                save_meta(out, ep.meta)
            raise Interrupted("video", out) from None
        save_meta(out, ep.meta)
    return ep


def render_episode(scene: Scene, ep: Episode, path: Path, width: int = 640, height: int = 480,
                   frames_written: list[int] | None = None) -> Path:
    """MP4 of the episode, each frame captioned with its stage's text. ``frames_written`` (a list)
    gets the number of frames encoded, also when a Ctrl-C stops the encoding (the MP4 keeps them)."""
    from hsi_sim.render.video import FollowCamera, TrajectoryRenderer, caption, write_mp4

    from hsi_sim.episode.record import scene_qpos

    qpos = scene_qpos(scene, ep)
    texts = [s["text"] for s in ep.meta.get("stages", [])]
    label = [texts[k] if 0 <= k < len(texts) else "" for k in ep.stage]
    count = frames_written if frames_written is not None else []
    count[:] = [0]

    def captioned(r):
        for i, img in enumerate(r.frames(qpos)):
            yield caption(img, label[i])
            count[0] = i + 1  # resumed: the encoder has taken frame i

    with TrajectoryRenderer(scene.model, width, height, camera=FollowCamera(), track_body="humanoid/pelvis",
                            max_geom=40000, bounds=scene.index.bounds) as r:
        video, _ = write_mp4(captioned(r), path, fps=ep.fps)
    return video
