"""Which scenes and which trials each suite runs; seeded, so a rerun draws the same trials.

A trial is a JSON-able dict: ``suite``, ``id`` (unique, also its record's file name), ``scene``
(a library name or a path), ``seed`` and what the suite needs. Trials that cannot be set up (no
walkable start near a target, a scene without seats) are returned with ``skipped`` = the reason,
so the tables count them instead of dropping them silently.

- locomotion (the paper's protocol): start / goal pairs on the walkable map at least 2 m apart
  whose straight line crosses furniture (``WalkableMap.sample_blocked_pairs``); the start faces
  the goal; the text is "walk to the <nearest furniture>";
- reaching: targets = the scenes' grasp points and place points (+1 cm) 0.3–1.5 m high; the start
  0.45–1.5 m from the target (x, y), its heading the direction to the target turned by a uniform
  ±90° (not necessarily facing it); the hand on the target's side;
- episodes: instruction types walk, sit, lie, get_up (sit or lie, then get up), pick_up,
  pick_and_place (onto a surface of another category with free room for the object,
  ``planner.placing.has_room``), multi_step (pick up, then sit); the instruction drawn from all of the corpus's
  phrasings of that type, held-out ones included; the start 1.5–4 m from the target, any heading.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from hsi_sim.errors import UserError
from hsi_sim.vocabulary.texts import TEMPLATES, phrasings

SUITES = ("locomotion", "reaching", "interaction", "episodes")
EPISODE_KINDS = ("walk", "sit", "lie", "get_up", "pick_up", "pick_and_place", "multi_step")
NEW_SCENES_SEED = 31337  # `--scenes new`: procedural rooms of this seed (the corpus uses 0 and 7919)
NEW_SCENES_COUNT = 6
REACH_START_M = (0.45, 1.5)
#: how a reaching trial gets there (in its fingerprint): as in the paper's object reaching ("the character
#: is instructed to walk toward and reach for an object"), the planner's walk to a touch spot, then the reach
REACH_APPROACH = "walk then reach"
EPISODE_START_M = (1.5, 4.0)


def resolve_scenes(which: list[str]) -> list[str]:
    """Scene references for ``--scenes``: "eval" (the library's eval split), "new" (procedural
    rooms never used for training, written once under the cache), or library names / paths."""
    from hsi_sim.paths import cache_dir
    from hsi_sim.scene.loader import library_manifest, resolve_scene

    out: list[str] = []
    for w in which:
        if w == "eval":
            out += [s["name"] for s in library_manifest() if s.get("split") == "eval"]
        elif w == "new":
            from hsi_sim.scene.generate import generate_scenes

            folder = cache_dir() / "generated_scenes" / f"new_{NEW_SCENES_SEED}_{NEW_SCENES_COUNT}"
            if not (folder / "manifest.json").is_file():
                generate_scenes(NEW_SCENES_COUNT, NEW_SCENES_SEED, folder, split="new")
            out += sorted(str(p) for p in folder.glob("*.xml"))
        else:
            resolve_scene(w)  # a one-line error for a name that is not there
            out.append(w)
    if not out:
        raise UserError("no scenes to evaluate; give --scenes eval, new, or scene names")
    return list(dict.fromkeys(out))


def scene_key(ref: str) -> str:
    """A short name of a scene reference for trial ids."""
    return Path(ref).stem


def _split(total: int, parts: int) -> list[int]:
    base, extra = divmod(total, parts)
    return [base + (1 if k < extra else 0) for k in range(parts)]


def _nearest_furniture_word(scene, xy: np.ndarray) -> str:
    from hsi_sim.planner.grounding import word

    best, cat = np.inf, "room"
    for o in scene.index.objects.values():
        if not o.dynamic:
            d = float(np.linalg.norm(0.5 * (o.aabb[0, :2] + o.aabb[1, :2]) - xy))
            if d < best:
                best, cat = d, o.category
    return word(cat)


def _spot(scene, rng: np.random.Generator, target_xy: np.ndarray, lo: float, hi: float) -> np.ndarray | None:
    nav = scene.walkable(0.25)
    xy = nav.to_xy(np.argwhere(nav.walkable))
    d = np.linalg.norm(xy - target_xy, axis=1)
    ok = np.flatnonzero((d >= lo) & (d <= hi))
    return None if not len(ok) else xy[rng.choice(ok)]


def locomotion_trials(scenes: list[str], total: int, seed: int) -> list[dict]:
    from hsi_sim.scene import load_scene

    out = []
    for k, (ref, n) in enumerate(zip(scenes, _split(total, len(scenes)))):
        if n == 0:
            continue
        scene = load_scene(ref)
        pairs = scene.walkable(0.25).sample_blocked_pairs(n, np.random.default_rng([seed, k]))
        for i in range(n):
            tid = f"locomotion-{scene_key(ref)}-{i}"
            if i >= len(pairs):
                out.append({"suite": "locomotion", "id": tid, "scene": ref, "seed": seed + i,
                            "skipped": "no blocked start/goal pair left in this scene"})
                continue
            a, b = pairs[i]
            text = TEMPLATES["walk"][0].format(obj=_nearest_furniture_word(scene, b))
            out.append({"suite": "locomotion", "id": tid, "scene": ref, "seed": seed + i, "text": text,
                        "start": [float(a[0]), float(a[1]), math.degrees(math.atan2(b[1] - a[1], b[0] - a[0]))],
                        "goal": [float(b[0]), float(b[1])]})
    return out


def _reach_targets(scene) -> list[tuple[str, str, np.ndarray]]:
    targets = []
    for o in scene.index.objects.values():
        for a in o.anchors:
            if a.kind in ("grasp", "place") and 0.3 <= a.pos[2] <= 1.5:
                p = a.pos.copy()
                if a.kind == "place":
                    p[2] += 0.01
                targets.append((o.name, o.category, p))
    return targets


def reaching_trials(scenes: list[str], total: int, seed: int) -> list[dict]:
    from hsi_sim.planner.grounding import word
    from hsi_sim.scene import load_scene

    out = []
    for k, (ref, n) in enumerate(zip(scenes, _split(total, len(scenes)))):
        if n == 0:
            continue
        scene = load_scene(ref)
        rng = np.random.default_rng([seed, 100 + k])
        targets = _reach_targets(scene)
        order = rng.permutation(len(targets))
        for i in range(n):
            tid = f"reaching-{scene_key(ref)}-{i}"
            if not len(targets):
                out.append({"suite": "reaching", "id": tid, "scene": ref, "seed": seed + i,
                            "skipped": "no grasp or place point 0.3-1.5 m high in this scene"})
                continue
            name, cat, p = targets[order[i % len(targets)]]
            a = _spot(scene, rng, p[:2], *REACH_START_M)
            if a is None:
                out.append({"suite": "reaching", "id": tid, "scene": ref, "seed": seed + i, "object": name,
                            "target": [float(v) for v in p],
                            "skipped": f"no walkable floor {REACH_START_M[0]}-{REACH_START_M[1]} m from the target"})
                continue
            to = math.atan2(p[1] - a[1], p[0] - a[0])
            heading = to + float(rng.uniform(-np.pi / 2, np.pi / 2))
            side = np.array([-math.sin(heading), math.cos(heading)]) @ (p[:2] - a)  # + : on the start's left
            out.append({"suite": "reaching", "id": tid, "scene": ref, "seed": seed + i, "object": name,
                        "text": TEMPLATES["reach"][0].format(obj=word(cat)), "target": [float(v) for v in p],
                        "hand": "left" if side > 0.1 else "right", "approach": REACH_APPROACH,
                        "start": [float(a[0]), float(a[1]), math.degrees(heading)],
                        "distance_m": float(np.linalg.norm(p[:2] - a))})
    return out


def _candidates(scene, kind: str) -> list[tuple[list[str], np.ndarray]]:
    """(instruction parts as (motion type, category[, dest category]) tuples flattened to texts later,
    target xy) options for one episode kind in ``scene``."""
    objs = list(scene.index.objects.values())
    seats = [o for o in objs if any(a.kind == "sit" for a in o.anchors)]
    beds = [o for o in objs if any(a.kind == "lie" for a in o.anchors)]
    grasp = [o for o in scene.index.dynamic_objects if any(a.kind == "grasp" for a in o.anchors)]
    supports = [o for o in objs if not o.dynamic and any(a.kind == "place" for a in o.anchors)]
    centre = lambda o: 0.5 * (o.aabb[0, :2] + o.aabb[1, :2])  # noqa: E731
    if kind == "walk":
        return [([("walk", o.category)], centre(o)) for o in objs if not o.dynamic]
    if kind == "sit":
        return [([("sit_down", o.category)], centre(o)) for o in seats]
    if kind == "lie":
        return [([("lie_down", o.category)], centre(o)) for o in beds]
    if kind == "get_up":
        return ([([("sit_down", o.category), ("stand_up", o.category)], centre(o)) for o in seats]
                + [([("lie_down", o.category), ("get_up", o.category)], centre(o)) for o in beds])
    if kind == "pick_up":
        return [([("pick_up", o.category)], centre(o)) for o in grasp]
    if kind == "pick_and_place":  # onto another surface that has room for it (planner.placing.has_room)
        from hsi_sim.planner.placing import has_room, scene_object_poses

        data = scene.make_data()
        poses = scene_object_poses(scene, data)
        out = []
        for x in grasp:
            for y in supports:
                under = np.all(x.aabb[0, :2] >= y.aabb[0, :2] - 0.02) and np.all(x.aabb[1, :2] <= y.aabb[1, :2] + 0.02)
                if not under and y.category != x.category and has_room(scene, x.name, y.name, poses, data):
                    out.append(([("pick_up", x.category), ("put_on", y.category)], centre(x)))
        return out
    if kind == "multi_step":
        return [([("pick_up", x.category), ("sit_down", s.category)], centre(x)) for x in grasp for s in seats]
    raise ValueError(f"unknown episode kind {kind!r}")


def _text(parts: list[tuple[str, str]], rng: np.random.Generator) -> list[str]:
    """Instruction texts of ``parts``: each a random phrasing (held-out ones included); a put-down
    joins its pick-up ("pick up the cup and put it on the table"), the rest are separate
    instructions except a multi-step pick-up + sit (one sentence with "and")."""
    from hsi_sim.planner.grounding import word

    def phrase(motion: str, cat: str) -> str:
        options = [t for t in phrasings(motion, cat, split="all") if "{" not in t]
        return options[int(rng.integers(len(options)))]

    kinds = [m for m, _ in parts]
    if kinds == ["pick_up", "put_on"]:
        return [f"{phrase('pick_up', parts[0][1])} and put it on the {word(parts[1][1])}"]
    if kinds == ["pick_up", "sit_down"]:
        return [f"{phrase('pick_up', parts[0][1])} and {phrase('sit_down', parts[1][1])}"]
    return [phrase(m, c) for m, c in parts]


def episode_trials(scenes: list[str], total: int, seed: int, kinds: tuple[str, ...] = EPISODE_KINDS) -> list[dict]:
    """``total`` trials of each kind, spread over the scenes that have what the kind needs."""
    from hsi_sim.scene import load_scene

    loaded = {ref: load_scene(ref) for ref in scenes}
    out = []
    for kk, kind in enumerate(kinds):
        options_of = {ref: _candidates(loaded[ref], kind) for ref in scenes}
        able = [ref for ref in scenes if options_of[ref]]
        if not able:
            out += [{"suite": "episodes", "id": f"episodes-{kind}-{i}", "kind": kind, "scene": None, "seed": seed + i,
                     "skipped": f"no scene among {len(scenes)} has what '{kind}' needs"} for i in range(total)]
            continue
        rng = np.random.default_rng([seed, 300 + kk])
        for i in range(total):
            ref = able[i % len(able)]
            scene, options = loaded[ref], options_of[ref]
            parts, target = options[int(rng.integers(len(options)))]
            a = _spot(scene, rng, target, *EPISODE_START_M)
            tid = f"episodes-{kind}-{i}"
            if a is None:
                out.append({"suite": "episodes", "id": tid, "kind": kind, "scene": ref, "seed": seed + i,
                            "skipped": f"no walkable floor {EPISODE_START_M[0]}-{EPISODE_START_M[1]} m from the target"})
                continue
            out.append({"suite": "episodes", "id": tid, "kind": kind, "scene": ref, "seed": seed + i,
                        "instructions": _text(parts, rng),
                        "start": [float(a[0]), float(a[1]), float(rng.uniform(-180.0, 180.0))]})
    return out
