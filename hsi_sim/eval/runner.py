"""One trial × one row -> a record: what the rollout did and its metrics on the played body.

Rows are the variants a table compares (``ROWS``): the rollout as shipped ("ours"), the model
alone (every guide off), the scene-blind straight-line baseline, the scene token zeroed with the
path planner kept, the stage scheduler replaced by distance / time rules. Every figure comes from
the played skeleton (forward kinematics of the retargeted qpos), as the strict rules do.

Metrics (DESIGN.md): penetration after DIMOS on 10,475 skin points (the floor excluded), foot
sliding after NeMF (cm per frame at 30 fps), arrival = the final pelvis within ``ARRIVE_M`` of the
goal; reaching (the paper's object reaching: walk towards the object, then reach it) error = index
knuckle to target where the reach ended (``checks.success.reach_end``), time used = first frame
within ``REACHED_M`` from the trial's start, success within ``REACH_OK_M``; a sit trial that ends
seated is held ``SEATED_HOLD_S`` more (``seated_hold``, on a copy: the episode is unchanged)."""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from hsi_sim import skeleton as sk
from hsi_sim.checks.success import FINGER, StageJudge, reach_end
from hsi_sim.rollout.engine import OUT_FPS, RolloutSettings

ARRIVE_M = 0.5  # the paper's locomotion success radius
REACHED_M, REACH_OK_M = 0.20, 0.06
SEATED_HOLD_S = 3  # s a sit that ended seated is held in the hold test (issue 12: "stay down for 3 s")

#: suite -> row -> (what it is, settings change, need_scene)
ROWS: dict[str, dict[str, str]] = {
    "locomotion": {"ours": "the rollout as shipped (planner path, guides)",
                   "no_guides": "ours with every guide off (the model alone on the planner's path)",
                   "straight_line": "scene-blind baseline: no path, the goal straight ahead, scene token zeroed, no guides",
                   "scene_zeroed": "ours with the scene token zeroed (path and guides kept): what the voxels add"},
    "reaching": {"model_alone": "the model alone (no guides): the headline",
                 "guided": "with the rollout's guides (reach guidance pulls the hand onto the target)"},
    "episodes": {"ours": "the rollout as shipped",
                 "no_guides": "every guide off (the model alone)",
                 "rule_ends": "stages end by distance / time rules instead of the learned scheduler"},
}


def row_settings(row: str, seed: int) -> tuple[RolloutSettings, bool]:
    """(settings, need_scene) of a row."""
    s = RolloutSettings(seed=seed)
    if row in ("no_guides", "model_alone"):
        return s.without_guides(), True
    if row == "straight_line":
        return replace(s.without_guides(), straight_line=True, scene_token=False), True
    if row == "scene_zeroed":
        return replace(s, scene_token=False), True
    if row == "rule_ends":
        return RolloutSettings(seed=seed, stage_end="rules"), True
    return s, True


@dataclass
class Context:
    """What a worker keeps between trials: the policy, and per scene the scene, its skin points, its planner."""

    policy_ref: str | None
    policy: object = None
    scenes: dict = field(default_factory=dict)

    def load(self):
        if self.policy is None:
            from hsi_sim.rollout.policy import load_policy

            self.policy = load_policy(self.policy_ref, guide_steps=2)
        return self.policy

    def scene(self, ref: str):
        if ref not in self.scenes:
            from hsi_sim.checks.surface import sample_surface
            from hsi_sim.planner.planner import Planner
            from hsi_sim.scene import load_scene

            scene = load_scene(ref)
            self.scenes = {ref: (scene, sample_surface(scene.humanoid), Planner(scene))}  # one scene at a time
        return self.scenes[ref]


def _played(scene, state) -> tuple[np.ndarray, np.ndarray]:
    from hsi_sim.rollout.finish import played_skeleton

    fit, played = played_skeleton(scene, np.stack(state.joints), state.stages)
    return fit.qpos, played


def _save_track(path: Path | None, qpos: np.ndarray) -> None:
    if path is not None:
        from hsi_sim.episode.record import atomic_write

        atomic_write(path, lambda tmp: np.savez_compressed(tmp, qpos=qpos.astype(np.float32)))


def _start(ctx: Context, trial: dict, row: str):
    """(scene entry (scene, skin points, planner), settings, need_scene, engine, state standing at the
    trial's start) of one run."""
    from hsi_sim.rollout.engine import RolloutEngine, start_pose

    policy = ctx.load()
    entry = ctx.scene(trial["scene"])
    settings, need_scene = row_settings(row, trial["seed"])
    engine = RolloutEngine(entry[0], policy, settings)
    x, y, h = trial["start"]
    state = engine.begin(start_pose(policy.start_pose, np.array([x, y]), math.radians(h)))
    return entry, settings, need_scene, engine, state


def locomotion(ctx: Context, trial: dict, row: str, track: Path | None = None) -> dict:
    from hsi_sim.checks import metrics
    from hsi_sim.planner.stages import Stage

    (scene, surface, _), _, need_scene, engine, state = _start(ctx, trial, row)
    goal = np.asarray(trial["goal"])
    engine.run(state, [Stage("locomotion", "walk", trial["text"], pelvis_goal=goal, need_scene=need_scene)])
    qpos, played = _played(scene, state)
    sdf, _ = metrics.skin_distances(surface, scene.humanoid, qpos, scene.grid(), scene.index.bounds)
    pen = metrics.penetration(sdf)
    per_frame = np.maximum(-sdf, 0).sum(axis=1)
    d = float(np.linalg.norm(played[-1, sk.PELVIS, :2] - goal))
    _save_track(track, qpos)
    r = state.stages[0]
    return {"arrived": d <= ARRIVE_M, "distance_m": d, "pene_scene": pen["pene_scene"], "pene_mean": pen["pene_mean_m"],
            "pene_max": pen["pene_max_m"], "foot_sliding_cm": metrics.foot_sliding(played)["foot_sliding_cm"],
            "seconds": (len(played) - 1) / OUT_FPS, "windows": r.windows, "engine_reason": r.reason,
            "key_frame": int(np.argmax(per_frame)), "badness": pen["pene_max_m"] + (0.0 if d <= ARRIVE_M else 100.0 + d)}


def reaching(ctx: Context, trial: dict, row: str, track: Path | None = None) -> dict:
    """Walk towards the target and reach it (the planner's plan of the trial's text with the target as
    its 3-D goal: a walk to a touch spot when it is not within arm's reach, then the reach). Error at
    the reach's end (the hand's farthest rest from where the reach began, in the body's frame:
    ``reach_end``), time used from the trial's start."""
    from hsi_sim.errors import UserError
    from hsi_sim.planner.stages import CharacterState

    (scene, _, planner), _, _, engine, state = _start(ctx, trial, row)
    target = np.asarray(trial["target"])
    x, y, h = trial["start"]
    try:
        plan = planner.plan(trial["text"], CharacterState(np.array([x, y]), math.radians(h)), goal=target,
                            object_poses=engine.objects.poses)
    except UserError as e:
        return {"error": f"planner: {e}", "success": False, "key_frame": 0, "badness": 1e6}
    for stage in plan.stages:  # one by one: the reach runs from wherever a walk that missed its spot ended
        engine.run(state, [stage])
    reach_stage = next(s for s in plan.stages if s.kind == "reach")
    ran = [r for r in state.stages if r.stage.kind == "reach"]
    # the hand that reached (the generator chooses it; the plan's is what the guides pull)
    hand = (ran[0].hand if ran else None) or reach_stage.hand or trial["hand"]
    qpos, played = _played(scene, state)
    finger = played[:, FINGER[hand]]
    d = np.linalg.norm(finger - target, axis=1)
    start = ran[0].start if ran else len(d) - 1
    k = start + (reach_end(finger[start:], played[start:], OUT_FPS) if ran else 0)
    within = np.flatnonzero(d <= REACHED_M)
    _save_track(track, qpos)
    walks = [r for r in state.stages if r.stage.kind != "reach"]
    return {"error_m": float(d[k]), "success": bool(ran) and bool(d[k] <= REACH_OK_M),
            "walked": all(r.success for r in walks),
            "time_s": float(within[0] / OUT_FPS) if len(within) else None, "last_frame_error_m": float(d[-1]),
            "closest_m": float(d.min()), "reached_stage": bool(ran), "hand": hand,
            "planned_hand": reach_stage.hand or trial["hand"],
            "walk_s": float(sum(r.end - r.start for r in walks) / OUT_FPS),
            "engine_success": ran[0].success if ran else False,
            "engine_reason": ran[0].reason if ran else (walks[-1].reason if walks else "nothing ran"),
            "key_frame": int(k), "badness": float(d[k])}


def episode(ctx: Context, trial: dict, row: str, folder: Path | None = None) -> dict:
    """The episode of ``trial["instructions"]`` (planned one after another from the state the last
    left, stopping at the first failed stage), finished, judged strictly and saved to ``folder``."""
    from hsi_sim.episode.record import save_episode
    from hsi_sim.errors import UserError
    from hsi_sim.planner.stages import CharacterState
    from hsi_sim.rollout.finish import finish
    from hsi_sim.rollout.session import Instruction, roll_out

    (scene, _, planner), settings, _, engine, state = _start(ctx, trial, row)
    x, y, h = trial["start"]
    char = CharacterState(np.array([x, y]), math.radians(h))
    meta = {"scene": scene.name, "instructions": trial["instructions"], "seed": trial["seed"], "row": row,
            "plans": [], "interrupted": False}
    try:
        roll_out(engine, planner, state, char, [Instruction(t) for t in trial["instructions"]], meta["plans"])
    except UserError as e:
        return {"success": False, "failed_stage": "plan", "reason": f"planner: {e}", "stages": [], "badness": 1e6}
    meta["stages"] = [r.as_json() for r in state.stages]
    held = seated_hold(engine, state) if trial.get("kind") == "sit" else None
    ep = finish(scene, state, meta, checks=False, arrive_m=settings.arrive_m)
    if folder is not None:
        save_episode(folder, ep)
    stages = ep.meta["stages"]
    planned = [s for p in meta["plans"] for s in p["stages"]]
    first = next((s for s in stages if not s["success"]), None)
    if first is None and len(stages) < len(planned):
        first = {**planned[len(stages)], "reason": "not started", "end_frame": ep.frames}
    if first is None and not ep.meta["success"]:
        first = {"motion_type": "plan", "reason": "the planner made no stage of it", "end_frame": ep.frames}
    return {"success": bool(ep.meta["success"]), "failed_stage": None if first is None else first["motion_type"],
            "reason": None if first is None else first["reason"],
            "stages": [{k: s.get(k) for k in ("kind", "motion_type", "success", "reason", "engine_success",
                                               "engine_reason", "strict", "start_frame", "end_frame")} for s in stages],
            "seconds": ep.frames / OUT_FPS, "rigidity": ep.meta.get("rigidity"),
            "key_frame": int(min(ep.frames, (first or {"end_frame": ep.frames})["end_frame"]) - 1),
            "badness": 0.0 if first is None else 1.0 + stages.index(first) if first in stages else 1.0,
            "seated_hold_s": held}


def seated_hold(engine, state, seconds: int = SEATED_HOLD_S) -> float | None:
    """The hold test of a rollout whose last stage is a successful sit-down: on a copy of ``state``
    the stage goes on for ``seconds`` s (``RolloutEngine.hold``: same text, goal and progress count,
    one sample per window, no best-of-N); returns the whole seconds for which the strict sit rule
    (``checks.success``, generated joints, judged each second over the second before) kept holding,
    0-``seconds``; None when the last stage is not a successful sit-down."""
    if not state.stages or state.stages[-1].stage.motion_type != "sit_down" or not state.stages[-1].success:
        return None
    st = copy.deepcopy(state)
    res = st.stages[-1]
    end0 = len(st.joints)
    per_window = (engine.cfg.frames - engine.cfg.history) / engine.cfg.fps
    engine.hold(st, res, int(math.ceil(seconds / per_window)), seated=True)
    judge = StageJudge(engine.scene, np.stack(st.joints), None, [], None, OUT_FPS)
    held = 0
    for k in range(1, seconds + 1):
        record = {**res.stage.as_json(), "start_frame": res.start, "end_frame": end0 + int(k * OUT_FPS)}
        if not judge.judge(record, engine.settings.arrive_m)[0]:
            break
        held = k
    return float(held)


RUNNERS = {"locomotion": locomotion, "reaching": reaching, "episodes": episode}
