"""From a rollout state to an episode: IK to humanoid qpos, object tracks, contacts, strict success, checks.

The generated joints (30 fps) are fitted by the retargeter with the scene's humanoid (the
corpus's proportions, so no shape fit); the played skeleton is the forward kinematics of that
qpos; the objects a stage grasped get their per-frame poses; every stage is judged again by the
strict rules of ``checks.success`` on the played body (the rollout's own verdict is kept as
``engine_success`` / ``engine_reason``), and the episode succeeds only when every planned stage
ran and passed; MuJoCo's contact report gives the per-frame contacts; ``hsi-sim check``'s report
comes with it."""

from __future__ import annotations

import time

import numpy as np

from hsi_sim import skeleton as sk

from hsi_sim.checks import metrics
from hsi_sim.checks.success import StageJudge, judge_stages
from hsi_sim.checks.trajectory import Trajectory, run_checks
from hsi_sim.episode.record import Episode
from hsi_sim.humanoid.retarget import Retargeter
from hsi_sim.rollout.engine import OUT_FPS, RolloutState
from hsi_sim.scene import Scene
from hsi_sim.threads import WORKERS


def finish(scene: Scene, state: RolloutState, meta: dict, checks: bool = True, arrive_m: float = 0.3) -> Episode:
    """``meta``: the episode's story so far (``stages`` = ``StageResult.as_json()`` records, ``plans``,
    ``instructions``, ``interrupted``); ``arrive_m``: the walks' strict arrival tolerance (m)."""
    t0 = time.perf_counter()
    n = min(len(state.joints), len(state.object_poses))
    joints = np.stack(state.joints[:n])
    fit, played = played_skeleton(scene, joints, state.stages)
    t1 = time.perf_counter()
    moved = sorted({r.stage.target for r in state.stages if r.grasp_frame is not None and r.stage.target})
    obj = np.stack([[state.object_poses[t][m] for m in moved] for t in range(n)]) if moved else None
    stage = np.full(n, -1, np.int32)
    for k, r in enumerate(state.stages):
        stage[r.start + 1: min(r.end, n)] = k
    judge = StageJudge(scene, played, fit.qpos, moved, obj, OUT_FPS)
    meta = dict(meta)
    meta["stages"] = judge_stages(judge, meta.get("stages", []), arrive_m)
    planned = sum(len(p["stages"]) for p in meta.get("plans", []))
    complete = (len(meta["stages"]) == planned and len(meta.get("plans", [])) == len(meta.get("instructions", []))
                and not meta.get("interrupted", False))
    meta["success"] = bool(meta["stages"]) and complete and all(r["success"] for r in meta["stages"])
    deviation = np.linalg.norm(played - joints, axis=-1)
    meta.setdefault("rigidity", {}).update({"played_vs_generated_mean_mm": round(float(deviation.mean()) * 1e3, 2),
                                            "played_vs_generated_p95_mm": round(float(np.percentile(deviation, 95)) * 1e3, 2)})
    report = metrics.contact_report(scene, fit.qpos, tuple(moved), obj)
    rows = [(t, c["body"], c["other"], c["depth_m"]) for t, frame in enumerate(report) for c in frame]
    contacts = {"contact_frame": np.array([r[0] for r in rows], np.int32),
                "contact_body": np.array([r[1] for r in rows], dtype=str),
                "contact_other": np.array([r[2] for r in rows], dtype=str),
                "contact_depth": np.array([r[3] for r in rows], np.float32)}
    t2 = time.perf_counter()
    ep = Episode(scene.path.as_posix() if scene.path is not None and not _is_library(scene) else scene.name,
                 joints, fit.qpos, scene.humanoid.shape.rest, stage, moved, obj, contacts, meta, OUT_FPS, played)
    if checks:
        traj = Trajectory(ep.scene, fit.qpos, scene.humanoid.shape.rest, tuple(moved), obj, OUT_FPS)
        ep.meta["checks"] = run_checks(traj, scene=scene, contacts=report, workers=WORKERS)  # not loaded or redone
    t3 = time.perf_counter()
    ep.meta.setdefault("timings", {}).update({"ik_s": round(t1 - t0, 3), "contacts_s": round(t2 - t1, 3),
                                              "checks_s": round(t3 - t2, 3),
                                              "ik_mean_error_mm": round(fit.mean_error_mm, 3)})
    return ep


CONTACT_WEIGHT, HOLD_WEIGHT, CONTACT_FRAMES = 30.0, 5.0, 6


def played_skeleton(scene: Scene, joints: np.ndarray, stages: list):
    """(retarget result, played joints (T, 28, 3)): generated joints (T, 28, 3) fitted by the
    scene's humanoid with the contact hands weighted (:func:`hand_weights`; one extra refinement
    round when there is a contact), and the forward kinematics of that qpos — the body MuJoCo plays."""
    weights = hand_weights(stages, len(joints))
    fit = Retargeter(scene.humanoid).solve(joints, weights, rounds=int(weights.max() > 1.0), workers=WORKERS)
    return fit, scene.humanoid.joints_from_qpos(fit.qpos)


def hand_weights(stages: list, frames: int) -> np.ndarray:
    """IK joint weights (frames, 28): the hand's index knuckle counts ``CONTACT_WEIGHT`` times (its
    wrist and ring knuckle a third as much) within ``CONTACT_FRAMES`` of a grasp, release or touch,
    and the three ``HOLD_WEIGHT`` times while the hand holds an object, so that the played hand is
    where the generated one grasps, carries and lets go (the strict grasp rule judges the played one)."""
    w = np.ones((frames, sk.NUM_JOINTS))
    grip = {}  # hand -> frame of its grasp
    for r in stages:
        hand = r.hand or r.stage.hand or "right"
        joints = [sk.INDEX[f"{hand}_index1"], sk.INDEX[f"{hand}_ring1"], sk.INDEX[f"{hand}_wrist"]]
        if r.grasp_frame is not None:
            grip[hand] = r.grasp_frame
        if r.release_frame is not None and hand in grip:
            w[grip.pop(hand): r.release_frame + 1, joints] = HOLD_WEIGHT
        for f in (r.grasp_frame, r.release_frame, r.contact_frame):
            if f is not None:
                a, b = max(0, f - CONTACT_FRAMES), min(frames, f + CONTACT_FRAMES + 1)
                w[a:b, joints[0]] = CONTACT_WEIGHT
                w[a:b, joints[1:]] = np.maximum(w[a:b, joints[1:]], CONTACT_WEIGHT / 3)
    for hand, g in grip.items():  # still held at the end
        joints = [sk.INDEX[f"{hand}_index1"], sk.INDEX[f"{hand}_ring1"], sk.INDEX[f"{hand}_wrist"]]
        w[g + CONTACT_FRAMES + 1:, joints] = HOLD_WEIGHT
    return w


def _is_library(scene: Scene) -> bool:
    from hsi_sim.paths import scenes_dir
    return scene.path is not None and scene.path.parent.resolve() == scenes_dir().resolve()
