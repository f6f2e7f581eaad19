"""Procedural scenes: random furnished rooms in the scene format, deterministic by seed.

Scene ``index`` of ``seed`` draws everything from ``numpy.random.default_rng([seed, index,
attempt])``: a room type (uniform over ``format.ROOM_TYPES``), a size of 4–7 m per side, then the
room type's program (:data:`PROGRAMS`) of furniture groups: a bed with nightstands, a sofa with
its coffee table, a desk with its chair, a dining table with chairs, counters, shelves… Each
group is placed by rejection sampling — against a wall (back to it, facing in), in a corner or
in the middle — and kept only when its footprints are inside the room, overlap nothing, and
every anchor so far stays reachable on foot (``SceneBuilder.unreachable``: the walkable grid of
footprints dilated by 0.3 m, ``scipy.ndimage.label``). Objects of the room type's categories
then rest on random free spots of the support surfaces (at least 3). Finally a clutter piece
(plant, stool, side table, lamp) goes between two anchors until some straight path between
anchors crosses furniture. An attempt that cannot satisfy all this is redrawn with the next
``attempt``. Same seed → byte-identical XML.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Callable

import numpy as np
from tqdm import tqdm

from hsi_sim.scene import format as fmt
from hsi_sim.scene import furniture as F
from hsi_sim.scene.builder import SceneBuilder
from hsi_sim.scene.library import add, books, dining_set, manifest_entry, put, round_set, wall

PI = math.pi
SIDES = ("x-", "x+", "y-", "y+")
TRIES = 40  # placements tried per group
ATTEMPTS = 25  # whole-scene redraws before giving up

#: room type -> object categories that belong on its surfaces
OBJECTS: dict[str, tuple[str, ...]] = {
    "bedroom": ("book", "phone", "glass", "pillow", "towel", "mug", "toy", "remote"),
    "living_room": ("cup", "remote", "book", "vase", "gamepad", "mug", "bowl", "apple", "phone", "toy"),
    "office": ("laptop", "keyboard", "mouse", "mug", "pen", "phone", "book", "bottle", "cup"),
    "kitchen": ("bowl", "plate", "cup", "mug", "kettle", "bottle", "apple", "orange", "banana", "jar", "cereal_box",
                "glass", "can", "towel"),
    "dining_room": ("plate", "bowl", "glass", "bottle", "cup", "apple", "orange", "banana", "vase", "jar", "can"),
    "shop": ("can", "bottle", "cereal_box", "jar", "box", "toy", "apple", "orange", "banana", "towel", "mug", "gamepad"),
}
CLUTTER = (("plant", {}), ("stool", {}), ("side_table", {}), ("lamp", {}))

Group = Callable[[SceneBuilder, np.random.Generator], None]


# ---------------------------------------------------------------- placement primitives
def _pick(rng: np.random.Generator, options: tuple):
    return options[int(rng.integers(len(options)))]


def _wall_spot(b: SceneBuilder, rng: np.random.Generator, kind: str, **params) -> tuple[str, float, float]:
    """A random wall, an offset along it that keeps ``kind`` inside, and a small gap (m)."""
    side = _pick(rng, SIDES)
    x0, y0, x1, y1 = b.bounds
    length = (y1 - y0) if side[0] == "x" else (x1 - x0)
    ey = F.design(kind, **params).extent
    half = max(-ey[1], ey[3])
    room = max(0.0, length / 2 - half - 0.02)
    return side, float(rng.uniform(-room, room)), float(rng.uniform(0.02, 0.06))


def _middle(b: SceneBuilder, rng: np.random.Generator, margin: float = 0.7) -> tuple[float, float]:
    x0, y0, x1, y1 = b.bounds
    return float(rng.uniform(x0 + margin, x1 - margin)), float(rng.uniform(y0 + margin, y1 - margin))


def _corner(b: SceneBuilder, rng: np.random.Generator, inset: float) -> tuple[float, float]:
    x0, y0, x1, y1 = b.bounds
    sx, sy = rng.integers(2, size=2)
    d = inset + float(rng.uniform(0.02, 0.12))
    return (x1 - d if sx else x0 + d), (y1 - d if sy else y0 + d)


def _try(b: SceneBuilder, rng: np.random.Generator, group: Group) -> bool:
    """Place ``group`` up to :data:`TRIES` times; keep the first placement that fits and leaves every anchor reachable."""
    for _ in range(TRIES):
        before = set(b.furniture) | set(b.objects)
        try:
            group(b, rng)
            ok = not b.unreachable()
        except ValueError:
            ok = False
        if ok:
            return True
        for name in [n for n in list(b.objects) + list(b.furniture) if n not in before]:
            b.remove(name)
    return False


def _facing(x: float, y: float, target: tuple[float, float]) -> float:
    """Yaw (rad) of a piece at (x, y) whose front looks at ``target``."""
    return math.atan2(target[1] - y, target[0] - x)


def _centre_of(b: SceneBuilder, kind: str) -> tuple[float, float]:
    """Centre of the first furniture of ``kind``, else of the room."""
    for f in b.furniture.values():
        if f.kind == kind:
            return f.x, f.y
    return 0.0, 0.0


# ---------------------------------------------------------------- groups
def against_wall(kind: str, **params) -> Group:
    def group(b: SceneBuilder, rng: np.random.Generator) -> None:
        side, offset, gap = _wall_spot(b, rng, kind, **params)
        wall(b, kind, side, offset, gap, **params)
    return group


def in_corner(kind: str, **params) -> Group:
    def group(b: SceneBuilder, rng: np.random.Generator) -> None:
        ex = F.design(kind, **params).extent
        x, y = _corner(b, rng, max(ex[2], ex[3]))
        add(b, kind, x, y, float(rng.uniform(0, 2 * PI)), **params)
    return group


def in_middle(kind: str, face: str | None = None, **params) -> Group:
    """``kind`` at a random spot away from the walls, axis-aligned, or facing the first ``face`` piece."""
    def group(b: SceneBuilder, rng: np.random.Generator) -> None:
        x, y = _middle(b, rng)
        yaw = _facing(x, y, _centre_of(b, face)) if face else PI / 2 * int(rng.integers(4))
        add(b, kind, x, y, yaw, **params)
    return group


def bed_set(b: SceneBuilder, rng: np.random.Generator) -> None:
    width = float(_pick(rng, (0.9, 1.4, 1.6, 1.8)))
    params = dict(width=width, duvet=_pick(rng, F.FABRICS), wood=_pick(rng, F.WOODS))
    side, offset, gap = _wall_spot(b, rng, "bed", **params)
    bed = wall(b, "bed", side, offset, gap, **params)
    L = F.design("bed", **params).extent[2]
    for s in (1, -1):
        if rng.random() < 0.8:
            u, v = -L + 0.22 + gap, s * (width / 2 + 0.04 + 0.25)
            x, y = F.to_world(np.array([u, v]), bed.x, bed.y, bed.yaw)
            add(b, "nightstand", float(x), float(y), bed.yaw, lamp=bool(rng.random() < 0.6), wood=params["wood"])


def sofa_set(b: SceneBuilder, rng: np.random.Generator) -> None:
    seats = int(rng.integers(2, 4))
    params = dict(seats=seats, width=0.75 + 0.62 * seats, color=_pick(rng, F.FABRICS))
    side, offset, gap = _wall_spot(b, rng, "sofa", **params)
    sofa = wall(b, "sofa", side, offset, gap, **params)
    d = F.design("sofa", **params).extent[2]
    x, y = F.to_world(np.array([d + 0.7 + 0.3, 0.0]), sofa.x, sofa.y, sofa.yaw)
    add(b, "coffee_table", float(x), float(y), sofa.yaw + PI / 2, length=float(rng.uniform(0.9, 1.2)),
        wood=_pick(rng, F.WOODS))


def desk_set(b: SceneBuilder, rng: np.random.Generator) -> None:
    length = float(rng.uniform(1.1, 1.6))
    params = dict(length=length, monitor=bool(rng.random() < 0.5), wood=_pick(rng, F.WOODS))
    side, offset, gap = _wall_spot(b, rng, "desk", **params)
    desk = wall(b, "desk", side, offset, gap, **params)
    hx = F.design("desk", **params).extent[2]
    office = rng.random() < 0.6
    reach = hx + 0.06 + (0.34 if office else 0.25)
    x, y = F.to_world(np.array([reach, float(rng.uniform(-0.2, 0.2))]), desk.x, desk.y, desk.yaw)
    if office:
        add(b, "office_chair", float(x), float(y), desk.yaw + PI, color=_pick(rng, F.FABRICS))
    else:
        add(b, "chair", float(x), float(y), desk.yaw + PI, wood=params["wood"])


def table_set(b: SceneBuilder, rng: np.random.Generator) -> None:
    x, y = _middle(b, rng, 1.4)
    chair = dict(wood=_pick(rng, F.WOODS), color=_pick(rng, (F.LINEN,) + F.FABRICS))
    if rng.random() < 0.3:
        round_set(b, x, y, float(rng.uniform(0.9, 1.2)), int(rng.integers(2, 5)), float(rng.uniform(0, PI)), **chair)
    else:
        length = float(rng.uniform(1.2, 1.9))
        per_side = 1 if length < 1.5 else 2
        dining_set(b, x, y, PI / 2 * int(rng.integers(4)), length, float(rng.uniform(0.8, 0.95)), per_side,
                   ends=bool(rng.random() < 0.4), spacing=min(length - 0.3, 1.25) if per_side == 2 else None, **chair)


def island_set(b: SceneBuilder, rng: np.random.Generator) -> None:
    x, y = _middle(b, rng, 1.5)
    length = float(rng.uniform(1.4, 2.0))
    island = add(b, "kitchen_island", x, y, PI / 2 * int(rng.integers(4)), length=length, color=_pick(rng, F.FABRICS))
    hx = F.design("kitchen_island", length=length).extent[2]
    n = 2 if length < 1.8 else 3
    for k in range(n):
        v = (k - (n - 1) / 2) * 0.6
        sx, sy = F.to_world(np.array([hx + 0.2 + 0.17, v]), island.x, island.y, island.yaw)
        add(b, "stool", float(sx), float(sy), island.yaw + PI, seat_height=0.65)


def counter_run(b: SceneBuilder, rng: np.random.Generator) -> None:
    x0, y0, x1, y1 = b.bounds
    side = _pick(rng, SIDES)
    room = (y1 - y0) if side[0] == "x" else (x1 - x0)
    length = float(min(rng.uniform(1.8, 3.2), room - 0.8))
    fixtures = {}
    spots = rng.permutation([-length / 2 + 0.45, length / 2 - 0.45])
    if rng.random() < 0.7:
        fixtures["sink_at"] = float(spots[0])
    if rng.random() < 0.6 and length >= 2.2:
        fixtures["stove_at"] = float(spots[1])
    offset = float(rng.uniform(-(room - length) / 2 + 0.02, (room - length) / 2 - 0.02))
    wall(b, "kitchen_counter", side, offset, 0.02, length=length, color=_pick(rng, (F.WHITE,) + F.FABRICS), **fixtures)


def gondola(b: SceneBuilder, rng: np.random.Generator) -> None:
    x, y = _middle(b, rng, 1.2)
    add(b, "shop_shelf", x, y, PI / 2 * int(rng.integers(2)), width=float(rng.uniform(1.2, 2.0)), double_sided=True,
        levels=int(rng.integers(3, 5)))


#: room type -> [(group, probability)] placed in order
PROGRAMS: dict[str, list[tuple[Group, float]]] = {
    "bedroom": [(bed_set, 1.0), (against_wall("wardrobe"), 0.8), (desk_set, 0.6), (against_wall("bookshelf"), 0.5),
                (in_middle("armchair", face="bed"), 0.4), (in_corner("plant"), 0.8), (in_corner("lamp"), 0.4)],
    "living_room": [(sofa_set, 1.0), (against_wall("tv_stand"), 0.9), (in_middle("armchair", face="coffee_table"), 0.8),
                    (in_middle("armchair", face="coffee_table"), 0.4), (against_wall("bookshelf"), 0.7),
                    (against_wall("cabinet"), 0.4), (in_corner("plant"), 0.9), (in_corner("lamp"), 0.6),
                    (in_corner("side_table"), 0.5)],
    "office": [(desk_set, 1.0), (desk_set, 0.7), (desk_set, 0.4), (against_wall("bookshelf"), 0.8),
               (against_wall("bookshelf"), 0.4), (against_wall("cabinet"), 0.6), (table_set, 0.3),
               (in_corner("plant"), 0.8), (in_corner("plant"), 0.4)],
    "kitchen": [(counter_run, 1.0), (against_wall("fridge"), 1.0), (counter_run, 0.6), (island_set, 0.5),
                (table_set, 0.5), (against_wall("cabinet"), 0.3), (in_corner("plant"), 0.5)],
    "dining_room": [(table_set, 1.0), (against_wall("cabinet"), 0.9), (against_wall("bookshelf"), 0.5),
                    (in_corner("plant"), 0.9), (in_corner("plant"), 0.5), (in_corner("lamp"), 0.5),
                    (in_middle("armchair", face="dining_table"), 0.3)],
    "shop": [(against_wall("shop_shelf"), 1.0), (against_wall("shop_shelf"), 1.0), (against_wall("shop_shelf"), 0.7),
             (against_wall("shop_shelf", levels=5), 0.5), (gondola, 0.9), (gondola, 0.5),
             (against_wall("checkout_counter"), 0.9), (in_middle("display_rack"), 0.7), (against_wall("fridge"), 0.4),
             (in_corner("plant"), 0.5)],
}


# ---------------------------------------------------------------- objects and clutter
def _objects(b: SceneBuilder, rng: np.random.Generator) -> None:
    """Rest objects on random free spots of the surfaces (books in rows on bookshelves), at least 3."""
    cats = OBJECTS[b.room_type]
    furniture = list(b.furniture.values())
    rounds = 0
    while len(b.objects) < 3 or rounds == 0:
        rounds += 1
        if rounds > 5:
            raise ValueError("no room for 3 objects")
        for f in [furniture[i] for i in rng.permutation(len(furniture))]:
            for i, s in enumerate(f.design.surfaces):
                if rng.random() > 0.5:
                    continue
                if f.kind == "bookshelf":
                    try:  # a row that reaches the end of the shelf stops there
                        books(b, f, i, int(rng.integers(3, 9)), float(rng.uniform(-s.half[1] + 0.02, 0.0)),
                              seed=int(rng.integers(1 << 16)))
                    except ValueError:
                        pass
                    continue
                for _ in range(int(rng.integers(1, 3))):
                    cat = _pick(rng, cats)
                    uv = (float(rng.uniform(-1, 1) * s.half[0] * 0.7), float(rng.uniform(-1, 1) * s.half[1] * 0.8))
                    try:
                        put(b, cat, f, uv, yaw=float(rng.uniform(-PI, PI)), surface=i)
                    except ValueError:
                        pass
    for site in b.unreachable():
        if site.split(":")[0] in b.objects:
            b.remove(site.split(":")[0])
    if len(b.objects) < 3:
        raise ValueError("fewer than 3 reachable objects")


def _clutter(b: SceneBuilder, rng: np.random.Generator) -> None:
    """Put clutter between two anchors until a straight path between anchors crosses furniture."""
    for _ in range(30):
        if b.blocked_pairs(limit=1):
            return
        anchors = [a for a in b.anchors() if a.kind != "grasp"]
        i, j = rng.choice(len(anchors), size=2, replace=False)
        a, c = anchors[i], anchors[j]
        t = float(rng.uniform(0.35, 0.65))
        x, y = (1 - t) * a.pos[:2] + t * c.pos[:2]
        kind, params = CLUTTER[int(rng.integers(len(CLUTTER)))]
        try:
            add(b, kind, float(x), float(y), float(rng.uniform(0, 2 * PI)), **params)
        except ValueError:
            continue
        if b.unreachable():
            b.remove(list(b.furniture)[-1])
    if not b.blocked_pairs(limit=1):
        raise ValueError("no clutter between anchors")


# ---------------------------------------------------------------- scenes
def scene_name(seed: int, index: int, room_type: str) -> str:
    return f"gen_{room_type}_{seed}_{index:04d}"


def _attempt(seed: int, index: int, attempt: int) -> SceneBuilder:
    rng = np.random.default_rng([seed, index, attempt])
    room_type = fmt.ROOM_TYPES[int(rng.integers(len(fmt.ROOM_TYPES)))]
    size = (round(float(rng.uniform(4.0, 7.0)), 2), round(float(rng.uniform(4.0, 7.0)), 2))
    b = SceneBuilder(scene_name(seed, index, room_type), room_type, size)
    for k, (group, p) in enumerate(PROGRAMS[room_type]):
        if rng.random() < p and not _try(b, rng, group) and k == 0:
            raise ValueError(f"the main group of a {room_type} does not fit in {size}")
    _objects(b, rng)
    _clutter(b, rng)
    return b


def generate_scene(seed: int, index: int) -> SceneBuilder:
    """Scene ``index`` of ``seed`` (a ``SceneBuilder``), valid as described in the module docstring."""
    for attempt in range(ATTEMPTS):
        try:
            return _attempt(seed, index, attempt)
        except ValueError:
            continue
    raise RuntimeError(f"no valid scene for seed {seed}, index {index} after {ATTEMPTS} attempts")


def generate_scenes(count: int, seed: int, out_dir: str | Path, split: str = "train", progress: bool = False) -> list[dict]:
    """Write ``count`` procedural scenes and their ``manifest.json`` into ``out_dir``; returns the manifest."""
    if count <= 0:
        raise ValueError(f"count must be positive, got {count}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    manifest = []
    try:
        for index in tqdm(range(count), desc="scenes", unit="scene", disable=not progress):
            b = generate_scene(seed, index)
            path = f"{b.name}.xml"
            os.replace(b.save(out / f".{path}.partial"), out / path)  # never a half-written scene
            manifest.append(manifest_entry(b, split, path))
    finally:  # also on Ctrl-C: the manifest lists exactly the scenes written so far
        tmp = out / ".manifest.partial.json"
        tmp.write_text(json.dumps(manifest, indent=1) + "\n")
        os.replace(tmp, out / "manifest.json")
    return manifest
