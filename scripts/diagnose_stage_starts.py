"""Can the model alone sit / lie down when the stage starts as the corpus's do? (issue 12, "first find out why")

    .venv/bin/python scripts/diagnose_stage_starts.py [--policy default] [--corpus data/corpus/eval]
        [--kinds sit_down lie_down] [--limit 40] [--guides] [--raw-skeleton] [--eval-records out/eval_final]
        [--out out/diagnose_stage_starts.json]

For every corpus segment of ``--kinds`` (sit down, lie down) the rollout engine starts in the
segment's own scene from the data's own two 10 fps history frames (the frames 0.1 s before the
segment's start and at it: mid-approach, as the corpus's stages begin), and runs that one stage as
the planner would give it (the segment's text and pelvis goal, the seat / bed anchor nearest the
data's key frame) — the model alone unless ``--guides``. The strict stage rule of
``checks.success`` (on the generated joints) judges it; the figures are the success rate, the
median seat distance, height and facing error at the stage's end, and how often the rule held
over some 1 s of the stage at all (``held_once``: seated / lying well once, whether or not the
stage ended there), and of the successful sits, how many stay seated (the rule holding at each
second) for 3 s more as the stage goes on (``eval.runner.seated_hold``, one sample, no best-of-N).

The start of each stage is described the same way for the corpus and for the eval's rollouts
(``--eval-records``: ``hsi-sim eval``'s episode folders): the distance from the pelvis to the
stage's pelvis goal, the goal's direction off the heading, and the turn still to make (the final
facing off the start heading: the anchor's facing, or the data's key frame heading). A model that
sits well from the corpus's starts but not from the rollout's fails on a start it never saw.
"""

from __future__ import annotations

import argparse
import glob
import json
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from hsi_sim import skeleton as sk
from hsi_sim.checks.success import StageJudge
from hsi_sim.corpus.format import FPS
from hsi_sim.errors import UserError
from hsi_sim.eval.runner import SEATED_HOLD_S as HOLD_S
from hsi_sim.eval.runner import seated_hold
from hsi_sim.planner.stages import Stage
from hsi_sim.rollout.engine import OUT_FPS, RolloutEngine, RolloutSettings
from hsi_sim.rollout.policy import load_policy
from hsi_sim.scene.loader import load_scene
from hsi_sim.train.window_cache import open_corpus

ANCHOR_KIND = {"sit_down": "sit", "lie_down": "lie"}
STEP = int(round(FPS / 10))  # corpus frames per 10 fps frame


def _angle_deg(a: float) -> float:
    """Signed angle (deg) wrapped to [-180, 180)."""
    return float((np.degrees(a) + 180.0) % 360.0 - 180.0)


def describe_start(pose: np.ndarray, goal_xy: np.ndarray, final_yaw: float) -> dict:
    """Distance (m) from the pelvis of ``pose`` (28, 3) to ``goal_xy``, the goal's direction off the
    heading and the turn to ``final_yaw`` (deg)."""
    h = float(sk.heading(pose))
    d = np.asarray(goal_xy, np.float64) - pose[sk.PELVIS, :2]
    return {"distance_m": float(np.linalg.norm(d)), "direction_deg": _angle_deg(np.arctan2(d[1], d[0]) - h),
            "turn_deg": _angle_deg(final_yaw - h)}


def _nearest_anchor(scene, name: str | None, kind: str, xy: np.ndarray):
    anchors = [a for a in scene.index.anchors if a.kind == kind and (name is None or a.name.startswith(f"{name}:"))]
    return min(anchors, key=lambda a: float(np.linalg.norm(a.pos[:2] - xy))) if anchors else None


def corpus_starts(folder: Path, kinds: list[str], limit: int, policy, guides: bool, rigid: bool = True) -> list[dict]:
    corpus, _ = open_corpus(folder)
    scenes: dict[str, object] = {}
    segs = [s for s in corpus.segments if s.motion_type in kinds and s.key_frame is not None
            and s.pelvis_goal is not None and s.start >= STEP]
    by_kind = {k: [s for s in segs if s.motion_type == k][:limit] for k in kinds}
    rows = []
    todo = [s for k in kinds for s in by_kind[k]]
    for i, seg in enumerate(tqdm(todo, desc=f"stages from {folder.name}'s starts", unit="stage")):
        seq = corpus.sequences[seg.sequence]
        joints = np.asarray(seq.joints, np.float64)
        scene = scenes.get(seq.scene) or scenes.setdefault(seq.scene, load_scene(seq.scene))
        key = joints[seg.key_frame]
        anchor = _nearest_anchor(scene, seg.object, ANCHOR_KIND[seg.motion_type], key[sk.PELVIS, :2])
        if anchor is None:
            continue
        settings = RolloutSettings(seed=i, rigid_skeleton=rigid)
        engine = RolloutEngine(scene, policy, settings if guides else settings.without_guides())
        try:
            state = engine.begin(joints[seg.start])
        except UserError:
            continue
        state.joints10[:] = [joints[seg.start - STEP].copy(), joints[seg.start].copy()]
        stage = Stage("scene_interaction", seg.motion_type, seg.texts[0], target=seg.object,
                      pelvis_goal=np.asarray(seg.pelvis_goal), anchor=ANCHOR_KIND[seg.motion_type],
                      anchor_site=anchor.name)
        res = engine.run_stage(state, stage)
        state.stages.append(res)
        judge = StageJudge(scene, np.stack(state.joints), None, [], None, OUT_FPS)
        ok, reason = judge.judge({**stage.as_json(), "start_frame": res.start, "end_frame": len(state.joints),
                                  "engine_reason": res.reason}, settings.arrive_m)
        details = {k: float(v) for k, v in judge.details.items() if isinstance(v, (int, float))}
        ever = None  # the first time (s into the stage) the rule held over the 1 s before it
        for end in [*range(res.start + int(OUT_FPS), len(state.joints), 10), len(state.joints)]:
            if judge.judge({**stage.as_json(), "start_frame": res.start, "end_frame": end}, settings.arrive_m)[0]:
                ever = (end - res.start) / OUT_FPS
                break
        held_s = seated_hold(engine, state) if ok and seg.motion_type == "sit_down" else 0.0
        final = float(anchor.facing) if seg.motion_type == "sit_down" else float(sk.heading(key))
        rows.append({"corpus": str(folder), "scene": seq.scene, "segment": int(corpus.segments.index(seg)),
                     "motion_type": seg.motion_type, "anchor": anchor.name, "success": bool(ok), "reason": reason,
                     "held_once_s": ever, "held_after_s": held_s,
                     "details": details,
                     "start": describe_start(joints[seg.start], np.asarray(seg.pelvis_goal), final),
                     "seconds": (len(state.joints) - 1) / OUT_FPS})
    return rows


def rollout_starts(folder: Path, kinds: list[str]) -> list[dict]:
    """The starts of the ``kinds`` stages in ``hsi-sim eval``'s saved episodes under ``folder``."""
    scenes: dict[str, object] = {}
    rows = []
    for ep in sorted(glob.glob(str(folder / "episodes" / "*"))):
        meta, npz = Path(ep) / "episode.json", Path(ep) / "episode.npz"
        if not meta.is_file() or not npz.is_file():
            continue
        d = json.loads(meta.read_text())
        joints = np.load(npz)["joints"]
        for s in d["stages"]:
            if s["motion_type"] not in kinds or not s.get("anchor_site") or s.get("pelvis_goal") is None:
                continue
            scene = scenes.get(d["scene"]) or scenes.setdefault(d["scene"], load_scene(d["scene"]))
            anchor = {a.name: a for a in scene.index.anchors}.get(s["anchor_site"])
            if anchor is None:
                continue
            rows.append({"episode": Path(ep).name, "row": d.get("row"), "motion_type": s["motion_type"],
                         "success": bool(s.get("success")),
                         "start": describe_start(joints[int(s["start_frame"])], np.asarray(s["pelvis_goal"]),
                                                 float(anchor.facing))})
    return rows


def _summary(rows: list[dict]) -> dict:
    out = {}
    for kind in sorted({r["motion_type"] for r in rows}):
        rs = [r for r in rows if r["motion_type"] == kind]
        st = np.array([[r["start"]["distance_m"], abs(r["start"]["direction_deg"]), abs(r["start"]["turn_deg"])]
                       for r in rs])
        s = {"n": len(rs), "start_distance_m": np.percentile(st[:, 0], [0, 50, 100]).round(2).tolist(),
             "start_direction_abs_deg": np.percentile(st[:, 1], [0, 50, 100]).round(0).tolist(),
             "start_turn_abs_deg": np.percentile(st[:, 2], [0, 50, 100]).round(0).tolist(),
             "goal_behind_share": float((st[:, 1] > 120).mean())}
        if "success" in rs[0]:
            s["success"] = float(np.mean([r["success"] for r in rs]))
        if "held_once_s" in rs[0]:
            s["held_once"] = float(np.mean([r["held_once_s"] is not None for r in rs]))
            ok = [r for r in rs if r["success"]]
            if ok and kind == "sit_down":
                s[f"held_{HOLD_S}s_of_successes"] = float(np.mean([r["held_after_s"] >= HOLD_S for r in ok]))
        det = [r["details"] for r in rs if "details" in r]
        for k in ("seat_distance_m", "height_off_m", "facing_deg", "anchor_distance_m", "axis_deg"):
            v = [x[k] for x in det if k in x]
            if v:
                s[f"{k}_median"] = float(np.median(np.abs(v)))
        out[kind] = s
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--policy", default="default")
    ap.add_argument("--corpus", nargs="+", default=["data/corpus/eval"])
    ap.add_argument("--kinds", nargs="+", default=["sit_down", "lie_down"], choices=sorted(ANCHOR_KIND))
    ap.add_argument("--limit", type=int, default=40, help="segments per kind and corpus, at most")
    ap.add_argument("--guides", action="store_true", help="with the rollout's guides (default: the model alone)")
    ap.add_argument("--raw-skeleton", action="store_true",
                    help="the network's joints as sampled (RolloutSettings.rigid_skeleton off)")
    ap.add_argument("--eval-records", type=Path, default=None, help="an hsi-sim eval output folder")
    ap.add_argument("--out", type=Path, default=Path("out/diagnose_stage_starts.json"))
    a = ap.parse_args()
    t0 = time.perf_counter()
    policy = load_policy(a.policy)
    result: dict = {"policy": a.policy, "guides": a.guides, "rigid_skeleton": not a.raw_skeleton, "corpora": {}}
    for c in a.corpus:
        rows = corpus_starts(Path(c), a.kinds, a.limit, policy, a.guides, not a.raw_skeleton)
        result["corpora"][c] = {"summary": _summary(rows), "stages": rows}
        print(c, json.dumps(result["corpora"][c]["summary"], indent=1))
    if a.eval_records is not None:
        rows = rollout_starts(a.eval_records, a.kinds)
        by_row = {}
        for r in rows:
            by_row.setdefault(r["row"], []).append(r)
        result["eval_starts"] = {row: _summary(rs) for row, rs in by_row.items()}
        print(a.eval_records, json.dumps(result["eval_starts"], indent=1))
    result["wall_s"] = round(time.perf_counter() - t0, 1)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = a.out.with_suffix(".partial.json")
    tmp.write_text(json.dumps(result, indent=1))
    tmp.replace(a.out)
    print(f"wrote {a.out} ({result['wall_s']:.0f} s)")


if __name__ == "__main__":
    main()
