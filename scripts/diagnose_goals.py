"""Does the trained generator use its goal condition? (issue 12, "first find out why")

    .venv/bin/python scripts/diagnose_goals.py [--policy default] [--corpus data/corpus/eval:12]
        [--corpus data/corpus/default:3] [--per-kind 300] [--eval-records out/eval_final]
        [--goal-guidance G] [--out out/diagnose_goals.json]

On corpus windows (the training window cache of each ``--corpus PATH:STRIDE``,
``train.window_cache``: the windows exactly as training saw them, canonical frame, goals, flags,
voxels, progress; unmirrored) the policy's generator (``rollout.policy.load_policy``, the rollout's
sampler and steps, no guide: the model alone) is given the data's own 2 history frames and
conditions and samples the window. Per kind of stage —

- ``reach`` (pick up / touch) and ``release`` (put down): the hand goal (3-D, the index knuckle's
  target) against the index knuckle of the segment's hand (the one whose contact frame the corpus
  records; else the hand nearer the goal in the data);
- ``sit_down`` / ``lie_down``: the pelvis goal (2-D) against the pelvis (x, y);
- ``locomotion`` (walk / carry; a direction of at most 0.8 m): the pelvis (x, y) —

it reports the error of the window's last frame against the goal and the closest approach over
the generated frames, for the samples and for the data itself, also over the "arriving" windows
(the data comes within ``--near`` of the goal inside the window: there the model should too), the
facing of the last frame against the data's (sit / lie), and the hand the model reaches with.

Goal sensitivity: the goal moved by ``--shift`` (0.2 m) along ±x, ±y (and ±z for hand goals) of
the canonical frame, everything else fixed (same text, voxels, progress, the same initial noise),
sensitivity = (Δ end · Δ goal) / |Δ goal|² (1: the end follows the goal fully, 0: ignores it);
locomotion goals are re-capped at 0.8 m as training does, and Δ goal is the applied change. For
reference the same windows are sampled with another seed (the noise floor of |Δ end|), with
the goal and its flag removed (``no_goal``), with a zero goal whose flag stays on (``zero_goal``),
and with the scene token nulled (``no_scene``, also with the goal moved along ±y): whether the
target is read from the voxels instead. By progress: the stage's first window (< 42 frames), the
second, later ones. ``--eval-records``: ``hsi-sim eval``'s reaching trials split by whether they
start within the corpus's longest reach start distance. The per-segment figures say where a
stage's goal lies when it begins, how long the stages last (the progress range trained).

The goal-frame check (``--check-goals``) recomputes, for the same windows, the goal the rollout
would feed (``RolloutEngine._goal_inputs`` on a ``Stage`` made from the segment, in the canonical
frame of the window's history as ``RolloutEngine._window`` makes it) and compares it with the
training goal of the cache. Writes the figures as JSON to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import torch
from tqdm import tqdm

from hsi_sim import skeleton as sk
from hsi_sim.conditions.voxels import LOCOMOTION_LOOKAHEAD
from hsi_sim.corpus.format import FPS, Corpus, Segment
from hsi_sim.corpus.windows import WindowSpec, canonical_window, window_index
from hsi_sim.model.config import TrainConfig
from hsi_sim.planner.stages import Stage
from hsi_sim.rollout.engine import RolloutEngine, RolloutSettings
from hsi_sim.rollout.policy import load_policy
from hsi_sim.train.window_cache import WindowBatches, window_cache
from hsi_sim.vocabulary.stages import LOCOMOTION, STAGES

HAND_KINDS = ("reach", "release")
PELVIS_KINDS = ("sit_down", "lie_down", "locomotion")
KINDS = HAND_KINDS + PELVIS_KINDS
FINGER = {"left": sk.INDEX["left_index1"], "right": sk.INDEX["right_index1"]}
WRIST = {"left": sk.INDEX["left_wrist"], "right": sk.INDEX["right_wrist"]}


def kind_of(seg: Segment) -> str | None:
    if seg.stage in HAND_KINDS and seg.hand_goal is not None:
        return seg.stage
    if seg.stage == "scene_interaction" and seg.motion_type in ("sit_down", "lie_down") and seg.pelvis_goal is not None:
        return seg.motion_type
    if seg.stage == LOCOMOTION and seg.pelvis_goal is not None:
        return LOCOMOTION
    return None


def segment_hand(seg: Segment, motion: np.ndarray, goal: np.ndarray) -> str:
    """The hand whose contact the corpus records, else the one whose knuckle comes nearer ``goal``."""
    if (seg.left_hand is None) != (seg.right_hand is None):
        return "left" if seg.left_hand is not None else "right"
    d = {h: np.linalg.norm(motion[:, FINGER[h]] - goal, axis=-1).min() for h in FINGER}
    return min(d, key=d.get)


def effector(window: np.ndarray, kind: str, hand: np.ndarray) -> np.ndarray:
    """(B, W, D) the quantity compared with the goal: knuckle (3-D) or pelvis (x, y); ``hand`` (B,) 0 left 1 right."""
    if kind in HAND_KINDS:
        idx = np.where(hand == 0, FINGER["left"], FINGER["right"])
        return window[np.arange(len(window)), :, idx]
    return window[:, :, sk.PELVIS, :2]


def wrap_deg(a: np.ndarray) -> np.ndarray:
    return np.degrees(np.abs((a + np.pi) % (2 * np.pi) - np.pi))


def stats(x: np.ndarray) -> dict:
    x = np.asarray(x, np.float64)
    x = x[np.isfinite(x)]
    if len(x) == 0:
        return {"n": 0}
    return {"n": int(len(x)), "mean": round(float(x.mean()), 4), "median": round(float(np.median(x)), 4),
            "p10": round(float(np.percentile(x, 10)), 4), "p90": round(float(np.percentile(x, 90)), 4)}


def shifts(kind: str, size: float) -> dict[str, np.ndarray]:
    axes = ("x", "y", "z") if kind in HAND_KINDS else ("x", "y")
    out = {}
    for a, name in enumerate(axes):
        for sign in (1.0, -1.0):
            d = np.zeros(3 if kind in HAND_KINDS else 2)
            d[a] = sign * size
            out[f"{'+' if sign > 0 else '-'}{name}"] = d
    return out


def capped(goal: np.ndarray) -> np.ndarray:
    """Locomotion goals at most LOCOMOTION_LOOKAHEAD long, as training (``corpus.windows._goals``) makes them."""
    n = np.linalg.norm(goal, axis=-1, keepdims=True)
    return goal * np.minimum(1.0, LOCOMOTION_LOOKAHEAD / np.maximum(n, 1e-9))


# -- sampling ---------------------------------------------------------------------------------
def variants(kind: str, shift: float) -> dict:
    """name -> function(cond) editing the goal of a condition batch (a copy), or None (the base)."""
    key, has = ("hand_goal", "has_hand_goal") if kind in HAND_KINDS else ("pelvis_goal", "has_pelvis_goal")

    def moved(d):
        def f(c):
            g = c[key].numpy() + d
            if kind == LOCOMOTION:
                g = capped(g)
            return {**c, key: torch.from_numpy(g.astype(np.float32))}
        return f

    def no_goal(c):
        out = dict(c)
        for k in ("hand_goal", "pelvis_goal"):
            out[k] = torch.zeros_like(c[k])
        for k in ("has_hand_goal", "has_pelvis_goal"):
            out[k] = torch.zeros_like(c[k])
        return out

    def zero_goal(c):
        return {**c, key: torch.zeros_like(c[key]), has: torch.ones_like(c[has])}

    def no_scene(f=None):
        def g(c):
            c = c if f is None else f(c)
            return {**c, "need_scene": torch.zeros_like(c["need_scene"])}
        return g

    out = {"base": None, "reseed": None, "no_goal": no_goal, "zero_goal": zero_goal}
    moves = shifts(kind, shift)
    out.update({f"shift{n}": moved(d) for n, d in moves.items()})
    out["no_scene"] = no_scene()  # the learned null scene token: is the object's position read from the voxels?
    out.update({f"no_scene_shift{n}": no_scene(moved(moves[n])) for n in ("+y", "-y")})
    return out


def sample_kind(gen, batches: WindowBatches, rows: np.ndarray, kind: str, shift: float, batch: int, seed: int,
                bar: tqdm) -> dict[str, np.ndarray]:
    """Samples (N, W, 28, 3) canonical metres of every variant for cache ``rows``, and the goals fed."""
    h = gen.cfg.history
    out: dict[str, list] = {}
    for lo in range(0, len(rows), batch):
        chunk = rows[lo: lo + batch]
        cond = batches.batch(chunk, np.random.default_rng([seed, lo]))
        hist = batches.data["motion"][chunk, :h]
        for name, edit in variants(kind, shift).items():
            c = cond if edit is None else edit(cond)
            noise_seed = seed * 1_000_003 + lo + (1 if name == "reseed" else 0)
            x = gen.sample(hist, c, torch.Generator().manual_seed(noise_seed))
            out.setdefault(name, []).append(x)
            key = "hand_goal" if kind in HAND_KINDS else "pelvis_goal"
            out.setdefault(f"goal:{name}", []).append(c[key].numpy().astype(np.float64))
            bar.update(len(chunk))
    return {k: np.concatenate(v) for k, v in out.items()}


def measure(kind: str, data_motion: np.ndarray, samples: dict, hand: np.ndarray, near: float, shift: float,
            h: int, progress: np.ndarray) -> dict:
    """The figures of one kind (module docstring); ``h`` history frames, ``progress`` (N,) of the windows."""
    goal = samples["goal:base"]
    dim = goal.shape[1]
    data_e = effector(data_motion, kind, hand)[:, h:, :dim]
    pred_e = effector(samples["base"], kind, hand)[:, h:, :dim]

    def err(e, g):
        return np.linalg.norm(e - g[:, None], axis=-1)

    d_err, p_err = err(data_e, goal), err(pred_e, goal)
    arriving = d_err.min(axis=1) <= near
    res = {
        "windows": int(len(goal)),
        "goal_length_m": stats(np.linalg.norm(goal[:, :2], axis=1)),
        "data_final_error_m": stats(d_err[:, -1]), "pred_final_error_m": stats(p_err[:, -1]),
        "data_closest_m": stats(d_err.min(1)), "pred_closest_m": stats(p_err.min(1)),
        "pred_vs_data_final_m": stats(np.linalg.norm(pred_e[:, -1] - data_e[:, -1], axis=-1)),
        "arriving_windows": int(arriving.sum()),
        "arriving": {"data_final_error_m": stats(d_err[arriving, -1]), "pred_final_error_m": stats(p_err[arriving, -1]),
                     "data_closest_m": stats(d_err[arriving].min(1)), "pred_closest_m": stats(p_err[arriving].min(1))},
    }
    # how far the effector moves in the data's window (last history frame to last frame), for scale
    last_hist = effector(data_motion, kind, hand)[:, h - 1, :dim]
    res["data_effector_travel_m"] = stats(np.linalg.norm(data_e[:, -1] - last_hist, axis=-1))
    res["pred_effector_travel_m"] = stats(np.linalg.norm(pred_e[:, -1] - last_hist, axis=-1))
    base_end = pred_e[:, -1]

    def follow(name: str, base: str = "base") -> tuple[np.ndarray, np.ndarray]:
        """(sensitivity per window, NaN where the applied goal change is under a quarter of the shift
        (a capped locomotion goal), |Δ end| / |Δ goal|) of variant ``name`` against ``base``."""
        dg = samples[f"goal:{name}"] - goal
        de = effector(samples[name], kind, hand)[:, -1, :dim] - effector(samples[base], kind, hand)[:, -1, :dim]
        n2 = (dg * dg).sum(1)
        ok = n2 > (0.25 * shift) ** 2
        return (np.where(ok, (de * dg).sum(1) / np.maximum(n2, 1e-12), np.nan),
                np.where(ok, np.linalg.norm(de, axis=1) / np.sqrt(np.maximum(n2, 1e-12)), np.nan))

    names = [n for n in samples if n.startswith("shift")]
    sens = {n: follow(n) for n in names}
    all_s = np.stack([sens[n][0] for n in names], axis=1)  # (N, directions)
    res["sensitivity"] = stats(all_s.ravel())
    res["sensitivity_arriving"] = stats(all_s[arriving].ravel())
    res["end_displacement_over_shift"] = stats(np.stack([sens[n][1] for n in names]).ravel())
    res["sensitivity_y"] = stats(np.concatenate([sens[n][0] for n in ("shift+y", "shift-y")]))
    res["no_scene_sensitivity_y"] = stats(np.concatenate([follow(f"no_scene_{n}", "no_scene")[0]
                                                          for n in ("shift+y", "shift-y")]))
    ns = effector(samples["no_scene"], kind, hand)[:, h:, :dim]
    res["no_scene_pred_final_error_m"] = stats(err(ns, goal)[:, -1])
    res["no_scene_pred_closest_m"] = stats(err(ns, goal).min(1))
    res["no_scene_arriving_pred_closest_m"] = stats(err(ns[arriving], goal[arriving]).min(1))
    finite = np.isfinite(all_s)
    # per window, the mean over the directions
    window_s = np.where(finite.any(1), np.nansum(all_s, 1) / np.maximum(finite.sum(1), 1), np.nan)
    groups = {"first window (progress < 42)": progress < 42, "second (42-83)": (progress >= 42) & (progress < 84),
              "later (>= 84)": progress >= 84}
    res["by_progress"] = {g: {"windows": int(m.sum()), "sensitivity": stats(window_s[m]),
                              "data_closest_m": stats(d_err[m].min(1)) if m.any() else {"n": 0},
                              "pred_closest_m": stats(p_err[m].min(1)) if m.any() else {"n": 0}}
                          for g, m in groups.items()}
    sens_arr = {n: stats(v[0][arriving]) for n, v in sens.items()}
    sens = {n: stats(v[0]) for n, v in sens.items()}
    res["sensitivity_by_direction"] = sens
    res["sensitivity_by_direction_arriving"] = sens_arr
    reseed = effector(samples["reseed"], kind, hand)[:, -1, :dim]
    res["reseed_end_displacement_m"] = stats(np.linalg.norm(reseed - base_end, axis=1))
    res["reseed_pred_final_error_m"] = stats(err(reseed[:, None], goal)[:, 0])
    for name in ("no_goal", "zero_goal"):
        e = effector(samples[name], kind, hand)[:, -1, :dim]
        res[f"{name}_end_displacement_m"] = stats(np.linalg.norm(e - base_end, axis=1))
        res[f"{name}_pred_final_error_m"] = stats(err(e[:, None], goal)[:, 0])
        res[f"{name}_arriving_pred_final_error_m"] = stats(err(e[arriving][:, None], goal[arriving])[:, 0])
    if kind in HAND_KINDS:  # which hand the model reaches with, and the knuckle-vs-wrist question
        other = 1 - hand
        p_other = err(effector(samples["base"], kind, other)[:, h:], goal)
        d_other = err(effector(data_motion, kind, other)[:, h:], goal)
        res["pred_closest_either_hand_m"] = stats(np.minimum(p_err.min(1), p_other.min(1)))
        res["pred_other_hand_closer_fraction"] = round(float((p_other.min(1) < p_err.min(1)).mean()), 4)
        res["data_other_hand_closer_fraction"] = round(float((d_other.min(1) < d_err.min(1)).mean()), 4)
        wrist = np.where(hand == 0, WRIST["left"], WRIST["right"])
        d_wrist = np.linalg.norm(data_motion[np.arange(len(hand)), h:, wrist] - goal[:, None], axis=-1)
        res["data_wrist_closest_m"] = stats(d_wrist.min(1))
        res["data_wrist_closest_arriving_m"] = stats(d_wrist[arriving].min(1))
    if kind in ("sit_down", "lie_down"):
        off = wrap_deg(sk.heading(samples["base"][:, -1]) - sk.heading(data_motion[:, -1]))
        res["pred_final_heading_off_data_deg"] = stats(off)
        res["arriving_pred_final_heading_off_data_deg"] = stats(off[arriving])
        for name in ("no_goal", "no_scene"):  # where the facing comes from: the goal holds none
            o = wrap_deg(sk.heading(samples[name][:, -1]) - sk.heading(data_motion[:, -1]))
            res[f"{name}_pred_final_heading_off_data_deg"] = stats(o)
        res["data_final_heading_off_last_history_deg"] = stats(
            wrap_deg(sk.heading(data_motion[:, -1]) - sk.heading(data_motion[:, h - 1])))
        res["data_final_pelvis_height_m"] = stats(data_motion[:, -1, sk.PELVIS, 2])
        res["pred_final_pelvis_height_m"] = stats(samples["base"][:, -1, sk.PELVIS, 2])
    if kind == LOCOMOTION:  # direction of travel against the goal's direction
        start = data_motion[:, h - 1, sk.PELVIS, :2]
        ang = np.arctan2(goal[:, 1], goal[:, 0])
        for who, e in (("data", data_e), ("pred", pred_e)):
            d = e[:, -1] - start
            res[f"{who}_travel_m"] = stats(np.linalg.norm(d, axis=1))
            res[f"{who}_travel_direction_off_goal_deg"] = stats(wrap_deg(np.arctan2(d[:, 1], d[:, 0]) - ang))
    return res


# -- training goal against the rollout's goal --------------------------------------------------
def check_goals(corpus: Corpus, data: dict, index: np.ndarray, rows: np.ndarray, settings: RolloutSettings,
                navs: dict) -> dict:
    """The largest difference (m) between the training goal of the cache and the goal
    ``RolloutEngine._goal_inputs`` computes for the same window and stage, in the canonical frame
    of the window's history (``RolloutEngine._window``: ``sk.canonical_transform`` of the last 2
    10 fps frames); for locomotion the rollout's sub-goal (``navigation.steering_point`` on a path
    planned from the last history frame, the rollout's look-ahead and speed), also from the first."""
    from hsi_sim.errors import UserError
    from hsi_sim.scene.loader import load_scene
    from hsi_sim.scene.navigation import steering_point

    engine = SimpleNamespace(settings=settings)  # _goal_inputs reads only the settings
    spec = WindowSpec()
    diffs, flag_mismatch, diffs_first = [], 0, []
    for r in rows:
        s, start, k = (int(v) for v in index[r])
        seq, seg = corpus.sequences[s], corpus.segments[k]
        motion, _, _ = canonical_window(seq.joints, start, spec)
        world = seq.joints[start: start + spec.span: spec.step]
        hist = world[: spec.history]
        o, y = sk.canonical_transform(hist[None])
        o, y = o[0], float(y[0])
        stage = Stage(seg.stage, seg.motion_type, seg.texts[0], pelvis_goal=seg.pelvis_goal, hand_goal=seg.hand_goal,
                      hand="left" if seg.left_hand is not None else "right", need_scene=seg.need_scene)
        subgoals = [None]
        if seg.stage == LOCOMOTION and seg.pelvis_goal is not None:
            if seq.scene not in navs:
                try:
                    navs[seq.scene] = load_scene(seq.scene).walkable(0.25)
                except Exception:  # noqa: BLE001  (a scene that is not in the library: skip the path check)
                    navs[seq.scene] = None
            nav = navs[seq.scene]
            if nav is None:
                continue
            subgoals = []
            for here in (hist[-1, sk.PELVIS, :2], hist[0, sk.PELVIS, :2]):  # the rollout's, then training's point
                try:
                    path = nav.shortest_path(here, np.asarray(seg.pelvis_goal), snap=0.6)
                    subgoals.append(steering_point(nav, here, path, settings.lookahead_m, settings.speed_m))
                except UserError:
                    subgoals.append(np.asarray(seg.pelvis_goal, np.float64))
        for j, sub in enumerate(subgoals):
            hand, has_hand, pelvis, has_pelvis = RolloutEngine._goal_inputs(engine, stage, o, y, sub)
            d = max(float(np.abs(hand - data["hand_goal"][r]).max()) if has_hand else 0.0,
                    float(np.abs(pelvis - data["pelvis_goal"][r]).max()) if has_pelvis else 0.0)
            (diffs if j == 0 else diffs_first).append(d)
            if j == 0:
                flag_mismatch += int(has_hand != bool(data["has_hand_goal"][r])
                                     or has_pelvis != bool(data["has_pelvis_goal"][r]))
        assert np.allclose(motion, data["motion"][r], atol=1e-4), "the cache's window is not canonical_window's"
    out = {"windows": len(diffs), "max_abs_difference_m": stats(diffs), "flag_mismatches": flag_mismatch}
    if diffs_first:
        out["locomotion_subgoal_from_first_history_frame_m"] = stats(diffs_first)
    return out


def progress_check(corpus: Corpus, data: dict, index: np.ndarray, spec: WindowSpec, step: int, new: int) -> dict:
    """Training progress = first generated frame - segment start (30 fps), checked on every cached window;
    the rollout's = 42 k in its k-th window: the increment, and the share of training values on that grid."""
    seg_start = np.array([corpus.segments[int(k)].start for k in index[:, 2]])
    expect = index[:, 1] + spec.first_generated - seg_start
    return {"matches_first_generated_minus_segment_start": bool(np.array_equal(expect, data["progress"])),
            "rollout_increment_frames": new * step,
            "on_rollout_grid_fraction": round(float((data["progress"] % (new * step) == 0).mean()), 4)}


def segment_figures(corpus: Corpus, kind: str) -> dict:
    """Where the goal lies when a stage of ``kind`` begins (its first frame, in that frame's canonical
    frame: horizontal distance, bearing off the heading, height), how long the stages last, and the
    turn they make (last frame's heading - first's): what a rollout's stage start should resemble."""
    dist, bearing, height, secs, turn = [], [], [], [], []
    for seg in corpus.segments:
        if kind_of(seg) != kind:
            continue
        j = corpus.sequences[seg.sequence].joints
        first, last = j[seg.start].astype(np.float64), j[seg.end - 1].astype(np.float64)
        goal = np.asarray(seg.hand_goal if kind in HAND_KINDS else [*seg.pelvis_goal, 0.0], np.float64)
        o, y = sk.canonical_transform(first[None, None])
        g = sk.to_frame(goal[None, None], o[0], float(y[0]))[0, 0]
        dist.append(float(np.linalg.norm(g[:2])))
        bearing.append(float(np.degrees(np.arctan2(g[1], g[0]))))
        height.append(float(goal[2]))
        secs.append((seg.end - seg.start) / FPS)
        turn.append(float(wrap_deg(sk.heading(last) - sk.heading(first))))
    out = {"segments": len(dist), "start_distance_m": stats(dist), "start_abs_bearing_deg": stats(np.abs(bearing)),
           "duration_s": stats(secs), "abs_turn_deg": stats(turn)}
    if dist:
        out["progress_max_frames"] = int(round(max(secs) * FPS)) - 1
        out["start_distance_max_m"] = round(float(np.max(dist)), 3)
        out["start_abs_bearing_max_deg"] = round(float(np.max(np.abs(bearing))), 1)
        out["duration_max_s"] = round(float(np.max(secs)), 2)
    if kind in HAND_KINDS:
        out["goal_height_m"] = stats(height)
    return out


def reaching_records(folder: Path, reach: float, row: str = "model_alone") -> dict:
    """``hsi-sim eval``'s reaching trials (``folder``/trials.json and records/reaching/*.``row``.json):
    the error and closest approach of the trials whose start lies within ``reach`` m of the target
    (as far as the corpus's reach stages start at most) and of those beyond."""
    trials = json.loads((folder / "trials.json").read_text())
    trials = {t["id"]: t for t in (trials if isinstance(trials, list) else trials.get("trials", []))}
    rows = []
    for f in sorted((folder / "records" / "reaching").glob(f"*.{row}.json")):
        r = json.loads(f.read_text())
        t = trials.get(r.get("id"), {})
        if "distance_m" in t and r.get("error_m") is not None:
            rows.append((t["distance_m"], r["error_m"], r.get("closest_m", np.nan)))
    if not rows:
        return {"trials": 0}
    d, e, c = (np.array(v, np.float64) for v in zip(*rows))
    inside = d <= reach
    return {"row": row, "trials": len(d), "start_distance_m": stats(d), "corpus_max_start_m": round(reach, 3),
            "within": {"trials": int(inside.sum()), "error_m": stats(e[inside]), "closest_m": stats(c[inside])},
            "beyond": {"trials": int((~inside).sum()), "error_m": stats(e[~inside]), "closest_m": stats(c[~inside])}}


def parse_corpus(text: str) -> tuple[Path, int]:
    path, _, stride = text.partition(":")
    return Path(path), int(stride) if stride else TrainConfig().window_stride


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--policy", default="default")
    tc = TrainConfig()
    ap.add_argument("--corpus", action="append", type=parse_corpus,
                    help="PATH[:STRIDE] of a corpus whose training window cache to use (repeatable; default "
                         f"data/corpus/eval:{tc.eval_stride} and data/corpus/default:{tc.window_stride})")
    ap.add_argument("--kinds", nargs="+", default=list(KINDS), choices=KINDS)
    ap.add_argument("--per-kind", type=int, default=300, help="windows per kind and corpus at most (random subset)")
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--shift", type=float, default=0.2, help="goal displacement, metres")
    ap.add_argument("--near", type=float, default=0.10, help="'arriving' windows: the data within this of the goal")
    ap.add_argument("--steps", type=int, default=None, help="denoising steps (default: the policy's)")
    ap.add_argument("--check-goals", type=int, default=60, help="windows per kind for the goal-frame check (0: off)")
    ap.add_argument("--eval-records", type=Path, default=None,
                    help="an `hsi-sim eval --out` folder: its reaching trials split by the corpus's reach "
                         "start distance")
    ap.add_argument("--goal-guidance", type=float, default=None,
                    help="guidance scale on the goal (a policy trained with goal dropout; default: its config's)")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("out/diagnose_goals.json"))
    args = ap.parse_args(argv)
    corpora = args.corpus or [parse_corpus(f"data/corpus/eval:{tc.eval_stride}"),
                              parse_corpus(f"data/corpus/default:{tc.window_stride}")]
    if args.threads:
        torch.set_num_threads(args.threads)
    policy = load_policy(args.policy, steps=args.steps, goal_guidance=args.goal_guidance)
    gen = policy.generator
    cfg = gen.cfg
    spec = WindowSpec(stride=1, locomotion_goal=cfg.locomotion_goal)
    result = {"policy": str(policy.folder), "sampler": type(gen.sampler).__name__,
              "steps": len(gen.sampler.timesteps()), "shift_m": args.shift, "near_m": args.near,
              "seed": args.seed, "corpora": {}}
    settings = RolloutSettings()
    navs: dict = {}
    for folder, stride in corpora:
        t0 = time.time()
        data = window_cache(folder, stride, encoder=cfg.text_encoder, locomotion_goal=cfg.locomotion_goal)
        corpus = Corpus.load(folder)
        index = window_index(corpus, WindowSpec(stride=stride, locomotion_goal=cfg.locomotion_goal))
        if len(index) != len(data["motion"]) or not np.array_equal(index[:, 2], data["segment"]):
            raise SystemExit(f"the window cache of {folder} does not match its window index")
        batches = WindowBatches(data, {"mean": gen.mean.numpy(), "std": gen.std.numpy()}, mirror=False)
        kinds = np.array([kind_of(corpus.segments[int(k)]) or "" for k in data["segment"]])
        rng = np.random.default_rng(args.seed)
        picked = {}
        for kind in args.kinds:
            rows = np.flatnonzero(kinds == kind)
            if len(rows) > args.per_kind:
                rows = np.sort(rng.choice(rows, args.per_kind, replace=False))
            picked[kind] = rows
        entry = {"stride": stride, "windows_in_cache": int(len(data["motion"])),
                 "windows_per_kind_in_cache": {k: int((kinds == k).sum()) for k in args.kinds},
                 "stage_share_of_windows": {s: round(float((data["stage"] == i).mean()), 4)
                                            for i, s in enumerate(STAGES)},
                 "progress": progress_check(corpus, data, index, spec, int(round(spec.source_fps / cfg.fps)),
                                            cfg.frames - cfg.history),
                 "segments": {k: segment_figures(corpus, k) for k in args.kinds},
                 "kinds": {}}
        n_var = {k: len(variants(k, args.shift)) for k in args.kinds}
        total = sum(len(picked[k]) * n_var[k] for k in args.kinds)
        bar = tqdm(total=total, desc=f"windows of {folder.name}", unit="win")
        for kind in args.kinds:
            rows = picked[kind]
            if len(rows) == 0:
                continue
            t1 = time.time()
            motion = data["motion"][rows].astype(np.float64)
            goal = data["hand_goal" if kind in HAND_KINDS else "pelvis_goal"][rows].astype(np.float64)
            hand = np.zeros(len(rows), int)  # 0 left, 1 right
            if kind in HAND_KINDS:
                hand = np.array([segment_hand(corpus.segments[int(data["segment"][r])], m, g) == "right"
                                 for r, m, g in zip(rows, motion, goal)], int)
            samples = sample_kind(gen, batches, rows, kind, args.shift, args.batch, args.seed, bar)
            samples = {k: v.astype(np.float64) for k, v in samples.items()}
            prog = data["progress"][rows]
            fig = measure(kind, motion, samples, hand, args.near, args.shift, cfg.history, prog)
            fig["progress_frames"] = stats(prog)
            late = prog >= 42
            fig["late_windows"] = int(late.sum())
            has = data["has_hand_goal" if kind in HAND_KINDS else "has_pelvis_goal"][rows]
            fig["late_windows_have_goal_fraction"] = round(float(has[late].mean()), 4) if late.any() else None
            if args.check_goals:
                fig["rollout_goal_check"] = check_goals(corpus, data, index, rows[: args.check_goals], settings,
                                                        navs)
            fig["seconds"] = round(time.time() - t1, 1)
            entry["kinds"][kind] = fig
            bar.write(f"{folder.name} {kind}: n {fig['windows']}, final error pred "
                      f"{fig['pred_final_error_m']['median']} / data {fig['data_final_error_m']['median']} m (median), "
                      f"sensitivity {fig['sensitivity']['median']} "
                      f"(arriving {fig['sensitivity_arriving'].get('median')})")
        bar.close()
        entry["seconds"] = round(time.time() - t0, 1)
        result["corpora"][str(folder)] = entry
    if args.eval_records is not None and "reach" in args.kinds:
        reach = max(e["segments"]["reach"].get("start_distance_max_m", 0.0) for e in result["corpora"].values())
        result["eval_reaching"] = {row: reaching_records(args.eval_records, reach, row)
                                   for row in ("model_alone", "guided")}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
