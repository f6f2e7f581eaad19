"""The quality bars of the rollout on the eval scenes (issue 6), as one script.

    .venv/bin/python -m benchmarks.eval_episodes [--policy DIR] [--trials 100] [--json OUT.json]

- locomotion (the paper's protocol): start/goal pairs whose straight line crosses furniture
  (``WalkableMap.sample_blocked_pairs``, min 2 m), split over the eval scenes; success = the final
  pelvis within 0.5 m of the goal; Pene_mean / Pene_max (``checks.metrics``: sum over 10,475 skin
  points of |min(sdf, 0)| per frame, m; floor excluded) and foot sliding over the walk, against a
  scene-blind straight-line baseline on the same pairs (the same model, scene voxels off
  (need_scene False), the goal direction straight at the goal, no path);
- reaching: targets = grasp points of the scenes' objects and points on furniture tops at
  0.3–1.5 m, the character starting 0.45–0.75 m away facing the target; error = the index
  knuckle's closest distance to the target during the reach stage (its contact), time used =
  first frame within 0.20 m; with the rollout's reach guidance and with the model alone;
- "sit on the <furniture>" from 1.5–4 m away: pelvis within 0.15 m (x, y) of the sit target and
  seated (pelvis below 0.8 m) for ≥ 1 s; the sit target is the planner's pelvis goal, the anchor
  moved forward on deep seats as in the corpus (``corpus.seating``); also given against the anchor;
- "pick up X and put it on Y": X ends at rest with Y carrying it (the drop test's support).
Trials are seeded (``--seed``); every number comes from these rollouts."""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter

import numpy as np
from tqdm import tqdm

from hsi_sim import skeleton as sk
from hsi_sim.checks import metrics
from hsi_sim.checks.surface import sample_surface
from hsi_sim.corpus.text import TEMPLATES
from hsi_sim.errors import UserError
from hsi_sim.humanoid.retarget import Retargeter
from hsi_sim.planner.grounding import word
from hsi_sim.planner.planner import Planner
from hsi_sim.planner.stages import CharacterState, Stage
from hsi_sim.rollout.engine import RolloutEngine, RolloutSettings, start_pose
from hsi_sim.rollout.policy import load_policy
from hsi_sim.scene import load_scene
from hsi_sim.scene.loader import library_manifest

EVAL_SCENES = tuple(s["name"] for s in library_manifest() if s.get("split") == "eval")


def _nearest_category(scene, xy):
    best, cat = np.inf, "room"
    for o in scene.index.objects.values():
        if o.dynamic:
            continue
        c = 0.5 * (o.aabb[0, :2] + o.aabb[1, :2])
        d = float(np.linalg.norm(c - xy))
        if d < best:
            best, cat = d, o.category
    return word(cat)


def _penetration(scene, surface, joints):
    fit = Retargeter(scene.humanoid).solve(np.asarray(joints))
    sdf, _ = metrics.skin_distances(surface, scene.humanoid, fit.qpos, scene.grid(), scene.index.bounds)
    pen = metrics.penetration(sdf)
    return pen["pene_mean_m"], pen["pene_max_m"], metrics.foot_sliding(np.asarray(joints))["foot_sliding_cm"]


def locomotion(policy, trials: int, seed: int) -> dict:
    rows = {"ours": [], "baseline": []}
    per_scene = int(np.ceil(trials / len(EVAL_SCENES)))
    bar = tqdm(total=per_scene * len(EVAL_SCENES), desc="locomotion", unit="pair")
    for k, name in enumerate(EVAL_SCENES):
        scene = load_scene(name)
        surface = sample_surface(scene.humanoid)
        pairs = scene.walkable(0.25).sample_blocked_pairs(per_scene, np.random.default_rng([seed, k]))
        for i, (a, b) in enumerate(pairs):
            text = TEMPLATES["walk"][0].format(obj=_nearest_category(scene, b))
            heading = float(np.arctan2(*(b - a)[::-1]))
            for kind in ("ours", "baseline"):
                engine = RolloutEngine(scene, policy, RolloutSettings(seed=seed + i, straight_line=kind == "baseline"))
                state = engine.begin(start_pose(policy.start_pose, a, heading))
                stage = Stage("locomotion", "walk", text, pelvis_goal=b, need_scene=kind == "ours")
                engine.run(state, [stage])
                end = state.joints[-1][sk.PELVIS, :2]
                pm, px, slide = _penetration(scene, surface, state.joints)
                rows[kind].append({"scene": name, "arrived": bool(np.linalg.norm(end - b) <= 0.5),
                                   "distance_m": float(np.linalg.norm(end - b)), "pene_mean": pm, "pene_max": px,
                                   "foot_sliding": slide, "seconds": (len(state.joints) - 1) / 30})
            bar.update(1)
    bar.close()
    out = {}
    for kind, r in rows.items():
        out[kind] = {"pairs": len(r), "arrived_fraction": float(np.mean([x["arrived"] for x in r])),
                     "pene_mean": float(np.mean([x["pene_mean"] for x in r])),
                     "pene_max": float(np.mean([x["pene_max"] for x in r])),
                     "foot_sliding_cm": float(np.mean([x["foot_sliding"] for x in r])),
                     "median_distance_m": float(np.median([x["distance_m"] for x in r]))}
    return out


def _reach_targets(scene, rng, count):
    targets = []
    for o in scene.index.objects.values():
        for a in o.anchors:
            if a.kind in ("grasp", "place") and 0.3 <= a.pos[2] <= 1.5:
                p = a.pos.copy()
                if a.kind == "place":
                    p[2] += 0.01
                targets.append((o.name, o.category, p))
    idx = rng.permutation(len(targets))[:count]
    return [targets[i] for i in idx]


def reaching(policy, trials: int, seed: int) -> dict:
    """Each target twice: with the rollout's reach guidance (the default) and with the model alone."""
    rows = {"guided": [], "model_alone": []}
    per_scene = int(np.ceil(trials / len(EVAL_SCENES)))
    bar = tqdm(total=per_scene * len(EVAL_SCENES), desc="reaching", unit="target")
    for k, name in enumerate(EVAL_SCENES):
        scene = load_scene(name)
        nav = scene.walkable(0.25)
        rng = np.random.default_rng([seed, 100 + k])
        targets = _reach_targets(scene, rng, per_scene)
        xy = nav.to_xy(np.argwhere(nav.walkable))
        for i, (obj, cat, p) in enumerate(targets):
            d = np.linalg.norm(xy - p[:2], axis=1)
            ok = np.flatnonzero((d >= 0.45) & (d <= 0.75))
            if not len(ok):
                bar.update(1)
                continue
            a = xy[rng.choice(ok)]
            heading = float(np.arctan2(p[1] - a[1], p[0] - a[0]))
            side = np.array([-np.sin(heading), np.cos(heading)]) @ (p[:2] - a)
            for kind in rows:
                engine = RolloutEngine(scene, policy, RolloutSettings(seed=seed + i, reach_guidance=kind == "guided"))
                state = engine.begin(start_pose(policy.start_pose, a, heading))
                stage = Stage("reach", "reach", TEMPLATES["reach"][0].format(obj=word(cat)), hand_goal=p,
                              hand="left" if side > 0.1 else "right")
                engine.run(state, [stage])
                r = state.stages[0]
                rows[kind].append({"scene": name, "error_m": r.closest_m if r.closest_m is not None else np.nan,
                                   "time_s": (r.reached_frame - r.start) / 30 if r.reached_frame is not None else None,
                                   "success": r.success})
            bar.update(1)
    bar.close()
    out = {}
    for kind, r in rows.items():
        times = [x["time_s"] for x in r if x["time_s"] is not None]
        out[kind] = {"targets": len(r), "error_m": float(np.nanmean([x["error_m"] for x in r])),
                     "median_error_m": float(np.nanmedian([x["error_m"] for x in r])),
                     "time_s": float(np.mean(times)) if times else None,
                     "reached_fraction": len(times) / max(1, len(r)),
                     "stage_success_fraction": float(np.mean([x["success"] for x in r]))}
    return out


def _spot_away(scene, rng, target_xy, lo=1.5, hi=4.0):
    nav = scene.walkable(0.25)
    xy = nav.to_xy(np.argwhere(nav.walkable))
    d = np.linalg.norm(xy - target_xy, axis=1)
    ok = np.flatnonzero((d >= lo) & (d <= hi))
    return None if not len(ok) else xy[rng.choice(ok)]


def _episode(scene, policy, planner, instruction, a, seed):
    engine = RolloutEngine(scene, policy, RolloutSettings(seed=seed))
    state = engine.begin(start_pose(policy.start_pose, a, 0.0))
    plan = planner.plan(instruction, CharacterState(a.copy(), 0.0))
    engine.run(state, plan.stages)
    if state.stages and state.stages[-1].success and len(state.stages) == len(plan.stages):
        engine.hold(state, state.stages[-1], 1)
    return engine, state, plan


def _first_failure(state, plan) -> dict:
    """The first stage that did not succeed (its motion type, reason, closest distance), or none."""
    for r in state.stages:
        if not r.success:
            return {"failed_stage": r.stage.motion_type, "reason": r.reason,
                    "closest_m": None if r.closest_m is None else round(r.closest_m, 3)}
    if len(state.stages) < len(plan.stages):
        return {"failed_stage": plan.stages[len(state.stages)].motion_type, "reason": "not started"}
    return {"failed_stage": None}


def sitting(policy, trials: int, seed: int) -> dict:
    rows = []
    per_scene = int(np.ceil(trials / len(EVAL_SCENES)))
    bar = tqdm(total=per_scene * len(EVAL_SCENES), desc="sitting", unit="trial")
    for k, name in enumerate(EVAL_SCENES):
        scene = load_scene(name)
        planner = Planner(scene)
        rng = np.random.default_rng([seed, 200 + k])
        seats = [(o, a) for o in scene.index.objects.values() for a in o.anchors if a.kind == "sit"]
        for i in range(per_scene):
            obj, anchor = seats[rng.integers(len(seats))]
            a = _spot_away(scene, rng, anchor.pos[:2])
            if a is None:
                continue
            try:
                engine, state, plan = _episode(scene, policy, planner, f"sit on the {word(obj.category)}", a, seed + i)
            except UserError as e:
                rows.append({"scene": name, "success": False, "error": str(e)})
                bar.update(1)
                continue
            sit = next((s for s in plan.stages if s.motion_type == "sit_down"), None)
            j = np.stack(state.joints)
            used = next((a for o in scene.index.objects.values() for a in o.anchors
                         if sit is not None and a.name == sit.anchor_site), anchor)
            row = {"scene": name, **_first_failure(state, plan)}
            for key, goal in (("target", sit.pelvis_goal if sit is not None else used.pos[:2]),
                              ("anchor", used.pos[:2])):
                seated = (np.linalg.norm(j[:, sk.PELVIS, :2] - goal, axis=1) <= 0.15) & (j[:, sk.PELVIS, 2] < 0.8)
                row[f"success_{key}"] = bool(seated.sum() >= 30)
                row[f"final_distance_{key}_m"] = float(np.linalg.norm(j[-1, sk.PELVIS, :2] - goal))
            row["success"] = row["success_target"]
            rows.append(row)
            bar.update(1)
    bar.close()
    return {"trials": len(rows), "success_fraction": float(np.mean([r["success"] for r in rows])),
            "success_fraction_anchor": float(np.mean([r.get("success_anchor", False) for r in rows])),
            "median_final_distance_m": float(np.median([r.get("final_distance_target_m", np.inf) for r in rows])),
            "median_final_distance_anchor_m": float(np.median([r.get("final_distance_anchor_m", np.inf) for r in rows])),
            "failed_stage_counts": dict(Counter(str(r.get("failed_stage")) for r in rows if not r["success"])), "rows": rows}


def pick_and_place(policy, trials: int, seed: int) -> dict:
    rows = []
    per_scene = int(np.ceil(trials / len(EVAL_SCENES)))
    bar = tqdm(total=per_scene * len(EVAL_SCENES), desc="pick and place", unit="trial")
    for k, name in enumerate(EVAL_SCENES):
        scene = load_scene(name)
        rng = np.random.default_rng([seed, 300 + k])
        objects = [o for o in scene.index.dynamic_objects if any(a.kind == "grasp" for a in o.anchors)]
        supports = [o for o in scene.index.objects.values() if not o.dynamic and any(a.kind == "place" for a in o.anchors)]
        for i in range(per_scene):
            planner = Planner(scene)
            x = objects[rng.integers(len(objects))]
            ys = [o for o in supports if not (np.all(x.aabb[0, :2] >= o.aabb[0, :2] - 0.02)
                                              and np.all(x.aabb[1, :2] <= o.aabb[1, :2] + 0.02))]
            y = ys[rng.integers(len(ys))]
            a = _spot_away(scene, rng, 0.5 * (x.aabb[0, :2] + x.aabb[1, :2]))
            if a is None:
                continue
            text = f"pick up the {word(x.category)} and put it on the {word(y.category)}"
            try:
                engine, state, plan = _episode(scene, policy, planner, text, a, seed + i)
            except UserError as e:
                rows.append({"scene": name, "success": False, "error": str(e)})
                bar.update(1)
                continue
            target = next((s.target for s in plan.stages if s.kind == "reach"), None)
            support = next((s.support for s in plan.stages if s.kind == "release"), None)
            rel = next((r for r in engine.objects.releases if r.name == target), None)
            ok = bool(rel is not None and rel.drop.came_to_rest and support is not None
                      and rel.drop.support is not None and rel.drop.support.startswith(support))
            rows.append({"scene": name, "text": text, "start": [float(v) for v in a], "seed": seed + i, "success": ok,
                         "came_to_rest": None if rel is None else bool(rel.drop.came_to_rest), "stages_ok": all(r.success for r in state.stages)
                         and len(state.stages) == len(plan.stages), "support": None if rel is None else rel.drop.support,
                         "wanted": support, **_first_failure(state, plan)})
            bar.update(1)
    bar.close()
    return {"trials": len(rows), "success_fraction": float(np.mean([r["success"] for r in rows])),
            "all_stages_fraction": float(np.mean([r.get("stages_ok", False) for r in rows])),
            "failed_stage_counts": dict(Counter(str(r.get("failed_stage")) for r in rows if not r["success"])), "rows": rows}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--policy", default=None)
    p.add_argument("--trials", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--only", nargs="*", default=["locomotion", "reaching", "sitting", "pick_and_place"])
    p.add_argument("--json", default=None, help="write the results here")
    args = p.parse_args(argv)
    policy = load_policy(args.policy, guide_steps=2)
    results, t0 = {"policy": str(policy.folder), "trials": args.trials, "seed": args.seed,
                   "eval_scenes": list(EVAL_SCENES)}, time.time()
    for name in args.only:
        results[name] = globals()[name](policy, args.trials, args.seed)
        print(json.dumps({name: {k: v for k, v in results[name].items() if k != "rows"}}), flush=True)
    results["seconds"] = round(time.time() - t0, 1)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
