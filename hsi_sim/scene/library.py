"""The hand-designed scene library: 15 furnished rooms, 2–3 per room type, and its manifest.

``python -m hsi_sim.scene.library [OUT]`` (default ``scenes_mjcf/``) writes ``<name>.xml`` for
every scene of :data:`SCENES` and ``manifest.json``: a list of ``{"name", "room_type",
"split", "path", "objects"}`` (``path`` relative to the manifest's folder, ``objects`` the
dynamic object bodies).

Split (fixed, by scene, 4:1): the three scenes of :data:`EVAL_SCENES` — the second bedroom,
office and dining room — are ``eval``, the other twelve ``train``; eval then holds 1/5 of the
scenes, three room types, and no layout that also appears in train.

Rooms are 4.2–7 m per side; every anchor is reachable on foot with 0.3 m clearance and some
straight paths between anchors cross furniture (checked by the tests with the builder).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Callable

import numpy as np

from hsi_sim.scene import furniture as F
from hsi_sim.scene.builder import SceneBuilder
from hsi_sim.scene.furniture import Furniture

EVAL_SCENES = ("bedroom_02", "office_02", "dining_room_02")
PI = math.pi
BOOK_COLORS = ((0.2, 0.35, 0.6, 1.0), (0.65, 0.2, 0.18, 1.0), (0.2, 0.5, 0.35, 1.0), (0.85, 0.7, 0.3, 1.0),
               (0.35, 0.3, 0.45, 1.0), (0.9, 0.9, 0.85, 1.0), (0.15, 0.15, 0.18, 1.0))


# ---------------------------------------------------------------- composing helpers
def _name(b: SceneBuilder, stem: str) -> str:
    """``stem_<k>`` with the smallest k not used in ``b``."""
    k = 0
    while f"{stem}_{k}" in b.furniture or f"{stem}_{k}" in b.objects:
        k += 1
    return f"{stem}_{k}"


def add(b: SceneBuilder, kind: str, x: float, y: float, yaw: float = 0.0, **params) -> Furniture:
    """Add furniture with an automatic name (``kind_<k>``)."""
    return b.add_furniture(kind, _name(b, kind), x, y, yaw, **params)


def wall(b: SceneBuilder, kind: str, side: str, offset: float = 0.0, gap: float = 0.02, **params) -> Furniture:
    """Add furniture with its back to wall ``side`` (see ``SceneBuilder.wall_pose``)."""
    x, y, yaw = b.wall_pose(kind, side, offset, gap, **params)
    return b.add_furniture(kind, _name(b, kind), x, y, yaw, **params)


def put(b: SceneBuilder, category: str, on: Furniture | str, slot=0, yaw: float = 0.0, surface: int = 0, **params) -> str:
    """Rest an object with an automatic name on furniture ``on`` (or ``"floor"``)."""
    name = _name(b, category)
    b.add_object(category, name, on=on if isinstance(on, str) else on.name, slot=slot, yaw=yaw, surface=surface, **params)
    return name


def books(b: SceneBuilder, shelf: Furniture, surface: int, count: int, start: float = 0.0, seed: int = 0) -> None:
    """A row of ``count`` upright books on a shelf surface from ``start`` m (along the shelf's y)."""
    rng = np.random.default_rng(seed)
    v = start
    for k in range(count):
        t = float(rng.uniform(0.022, 0.045))
        L = float(rng.uniform(0.2, 0.27))
        put(b, "book", shelf, slot=(0.0, v + t / 2), surface=surface, upright=True, thickness=t, length=L,
            width=float(rng.uniform(0.14, 0.18)), color=BOOK_COLORS[(seed + k) % len(BOOK_COLORS)])
        v += t + 0.004


def dining_set(b: SceneBuilder, x: float, y: float, yaw: float, length: float, width: float, per_side: int,
               ends: bool = False, gap: float = 0.12, spacing: float | None = None, **chair) -> Furniture:
    """A rectangular dining table (length along its local y) with ``per_side`` chairs on both
    long sides ``spacing`` m apart (default length / per_side) and (``ends``) one at each end;
    each chair's front ``gap`` m from the table edge, facing it."""
    table = add(b, "dining_table", x, y, yaw, length=length, width=width)
    depth = F.design("chair", **chair).extent[2]
    spots = []
    for k in range(per_side):
        v = (k - (per_side - 1) / 2) * (spacing or length / per_side)
        spots += [((width / 2 + gap + depth, v), PI), ((-width / 2 - gap - depth, v), 0.0)]
    if ends:
        spots += [((0.0, length / 2 + gap + depth), -PI / 2), ((0.0, -length / 2 - gap - depth), PI / 2)]
    for (u, v), a in spots:
        cx, cy = F.to_world(np.array([u, v]), x, y, yaw)
        add(b, "chair", float(cx), float(cy), yaw + a, **chair)
    return table


def round_set(b: SceneBuilder, x: float, y: float, diameter: float, chairs: int, phase: float = PI / 4,
              gap: float = 0.12, **chair) -> Furniture:
    """A round table with ``chairs`` chairs evenly around it, facing the centre."""
    table = add(b, "dining_table", x, y, 0.0, length=diameter, round_top=True)
    r = diameter / 2 + gap + F.design("chair", **chair).extent[2]
    for k in range(chairs):
        a = phase + 2 * PI * k / chairs
        add(b, "chair", x + r * math.cos(a), y + r * math.sin(a), a + PI, **chair)
    return table


# ---------------------------------------------------------------- living rooms
def living_room_01() -> SceneBuilder:
    b = SceneBuilder("living_room_01", "living_room", (6.0, 5.0))
    wall(b, "sofa", "y-", 0.0, 0.04)
    table = add(b, "coffee_table", 0.0, -0.6, PI / 2)
    tv = wall(b, "tv_stand", "y+", 0.0)
    add(b, "armchair", -2.2, -0.55, 0.0)
    shelf = wall(b, "bookshelf", "x+", 0.8)
    add(b, "plant", 2.55, -2.05)
    add(b, "plant", -2.55, 2.05, variant=1, pot_radius=0.16)
    add(b, "lamp", -2.6, -1.65)
    side = add(b, "side_table", 1.45, -2.05)
    put(b, "cup", table, (0.12, 0.25))
    put(b, "remote", table, (-0.1, -0.2), yaw=0.4)
    put(b, "book", table, 1, yaw=0.2)
    put(b, "vase", tv, (0.0, 0.62))
    put(b, "gamepad", tv, (0.0, -0.6), yaw=0.3)
    put(b, "mug", side, 0, yaw=1.0)
    books(b, shelf, 2, 9, -0.4, seed=1)
    books(b, shelf, 3, 6, 0.05, seed=2)
    put(b, "box", shelf, (0.0, 0.2), surface=0, width=0.3, depth=0.25, height=0.2)
    return b


def living_room_02() -> SceneBuilder:
    b = SceneBuilder("living_room_02", "living_room", (5.0, 6.5))
    wall(b, "sofa", "x-", 0.3, 0.04, color=F.SAGE)
    table = add(b, "coffee_table", -0.6, 0.3, 0.0)
    tv = wall(b, "tv_stand", "x+", 0.3)
    add(b, "armchair", 0.2, 2.2, -PI / 2, color=F.RUST)
    shelf = wall(b, "bookshelf", "y+", -1.4)
    wall(b, "bookshelf", "y+", 1.2, shelves=4, height=1.5)
    add(b, "armchair", 1.72, -2.52, 3 * PI / 4, color=F.NAVY)
    add(b, "lamp", 2.25, -1.35)
    side = add(b, "side_table", 0.7, -2.95)
    cab = wall(b, "cabinet", "y-", -1.2)
    add(b, "plant", -2.18, -2.0)
    add(b, "plant", 2.15, 2.9, variant=2)
    put(b, "cup", table, (0.1, 0.3))
    put(b, "remote", table, (-0.12, -0.25), yaw=-0.3)
    put(b, "book", table, (0.0, -0.1), surface=1)
    put(b, "phone", side, 0, yaw=0.5)
    put(b, "vase", cab, (0.0, -0.4))
    put(b, "bowl", cab, (0.0, 0.15))
    put(b, "apple", cab, (0.0, 0.45))
    put(b, "gamepad", tv, (0.0, 0.55))
    books(b, shelf, 1, 8, -0.38, seed=3)
    put(b, "toy", "floor", (0.7, -0.8), yaw=0.7)
    return b


def living_room_03() -> SceneBuilder:
    b = SceneBuilder("living_room_03", "living_room", (7.0, 5.0))
    wall(b, "sofa", "y+", -0.6, 0.04, color=F.NAVY)
    table = add(b, "coffee_table", -0.6, 0.55, PI / 2, length=1.2)
    tv = wall(b, "tv_stand", "y-", -0.6, width=1.8, tv_width=1.3)
    add(b, "armchair", -2.45, 0.3, 0.0, color=F.MUSTARD)
    add(b, "armchair", 1.25, 0.3, PI, color=F.MUSTARD)
    s0 = wall(b, "bookshelf", "x+", -1.2)
    s1 = wall(b, "bookshelf", "x+", -0.28)
    desk = wall(b, "desk", "x+", 1.5, length=1.2)
    add(b, "chair", 2.5, 1.5, 0.0)
    side = add(b, "side_table", -2.65, 1.65, diameter=0.45)
    add(b, "lamp", 2.9, -2.15)
    add(b, "plant", -3.15, -2.15, variant=3)
    add(b, "plant", 0.9, 2.15, variant=4, pot_radius=0.15, height=0.9)
    put(b, "cup", table, (0.1, 0.3))
    put(b, "remote", table, (-0.1, -0.3), yaw=0.2)
    put(b, "orange", table, (0.1, -0.05))
    put(b, "glass", side, 0)
    put(b, "vase", tv, (0.0, 0.75))
    put(b, "laptop", desk, (0.05, -0.15), yaw=0.1)
    put(b, "pen", desk, (0.1, 0.35), yaw=0.4)
    books(b, s0, 1, 7, -0.35, seed=4)
    books(b, s1, 2, 8, -0.3, seed=5)
    put(b, "pillow", "floor", (-1.3, -0.9), yaw=0.4)
    return b


# ---------------------------------------------------------------- bedrooms
def bedroom_01() -> SceneBuilder:
    b = SceneBuilder("bedroom_01", "bedroom", (4.5, 5.0))
    bed = wall(b, "bed", "y+", 0.0)
    n0 = wall(b, "nightstand", "y+", -1.15)
    n1 = wall(b, "nightstand", "y+", 1.15, lamp=False)
    wall(b, "wardrobe", "x-", -1.4)
    desk = wall(b, "desk", "x+", -1.3, length=1.2)
    add(b, "chair", 1.1, -1.3, 0.0)
    add(b, "plant", -1.9, 2.15, variant=5, pot_radius=0.14, height=0.9)
    put(b, "phone", n0, 0, yaw=0.3)
    put(b, "glass", n1, (0.0, 0.1))
    put(b, "book", n1, (0.0, -0.08), yaw=0.2)
    put(b, "laptop", desk, (0.0, 0.15), yaw=-0.1)
    put(b, "mug", desk, (0.1, -0.4), yaw=2.0)
    put(b, "pillow", bed, 0, yaw=0.05)
    return b


def bedroom_02() -> SceneBuilder:
    b = SceneBuilder("bedroom_02", "bedroom", (5.5, 4.2))
    bed = wall(b, "bed", "x-", 1.63, width=0.9, sit_sides=(-1,), duvet=F.RUST)
    n0 = wall(b, "nightstand", "x-", 0.9)
    desk = wall(b, "desk", "x+", 0.5, monitor=True)
    add(b, "office_chair", 1.55, 0.5, 0.0)
    shelf = wall(b, "bookshelf", "y-", 1.5)
    add(b, "armchair", -1.85, -1.4, PI / 4, color=F.SAGE)
    add(b, "lamp", -2.45, -0.4)
    add(b, "plant", 0.25, -1.75, variant=6)
    put(b, "book", n0, 0, yaw=PI / 2)
    put(b, "keyboard", desk, (0.05, 0.0))
    put(b, "mouse", desk, (0.05, 0.35))
    put(b, "mug", desk, (0.0, -0.45))
    put(b, "towel", bed, 0, yaw=0.2)
    books(b, shelf, 1, 7, -0.35, seed=6)
    books(b, shelf, 2, 5, -0.1, seed=7)
    put(b, "toy", "floor", (-0.3, 0.2), yaw=2.2)
    return b


def bedroom_03() -> SceneBuilder:
    b = SceneBuilder("bedroom_03", "bedroom", (6.0, 5.0))
    bed = wall(b, "bed", "x-", 0.2, width=1.8, duvet=F.SAGE, wood=F.WALNUT)
    n0 = wall(b, "nightstand", "x-", -0.95, wood=F.WALNUT)
    n1 = wall(b, "nightstand", "x-", 1.35, wood=F.WALNUT)
    wall(b, "wardrobe", "y+", 0.9, wood=F.WALNUT)
    wall(b, "wardrobe", "y+", 2.12, wood=F.WALNUT)
    dresser = wall(b, "cabinet", "y-", 0.4, height=0.8, width=1.2, wood=F.WALNUT)
    add(b, "stool", 0.65, 0.2, 0.0, seat_height=0.45)
    add(b, "armchair", 2.2, -1.6, 3 * PI / 4, color=F.SLATE)
    add(b, "lamp", 2.7, -0.55)
    tv = wall(b, "tv_stand", "x+", 0.6, width=1.2, tv_width=1.0)
    add(b, "plant", -2.65, -2.15, variant=7)
    put(b, "phone", n0, 0)
    put(b, "glass", n1, 0)
    put(b, "vase", dresser, (0.0, -0.3))
    put(b, "towel", dresser, (0.0, 0.3), yaw=0.1)
    put(b, "book", bed, 0, yaw=-0.4)
    put(b, "remote", tv, (0.0, 0.4), yaw=0.2)
    return b


# ---------------------------------------------------------------- offices
def office_01() -> SceneBuilder:
    b = SceneBuilder("office_01", "office", (6.0, 5.0))
    d0 = wall(b, "desk", "y+", -1.5, monitor=True)
    add(b, "office_chair", -1.5, 1.35, PI / 2)
    d1 = wall(b, "desk", "y+", 1.2)
    add(b, "office_chair", 1.2, 1.35, PI / 2, color=F.NAVY)
    s0 = wall(b, "bookshelf", "x-", 0.5, wood=F.OAK)
    s1 = wall(b, "bookshelf", "x-", -0.45, wood=F.OAK)
    cab = wall(b, "cabinet", "x+", -0.6, width=1.2)
    meet = round_set(b, 0.3, -1.05, 1.0, 3, phase=PI / 2)
    add(b, "plant", 2.65, -2.15, variant=8)
    add(b, "plant", -2.6, -2.15, variant=9, pot_radius=0.15)
    put(b, "keyboard", d0, (0.0, 0.0))
    put(b, "mouse", d0, (0.0, 0.35))
    put(b, "laptop", d1, (0.0, -0.2))
    put(b, "phone", d1, (0.1, 0.45), yaw=0.4)
    put(b, "mug", meet, (0.15, 0.1))
    put(b, "pen", meet, (-0.15, -0.1), yaw=1.0)
    put(b, "book", meet, (-0.1, 0.2), yaw=0.3)
    put(b, "bottle", cab, (0.0, -0.35))
    put(b, "glass", cab, (0.0, -0.15))
    books(b, s0, 1, 8, -0.36, seed=8)
    books(b, s1, 3, 6, -0.2, seed=9)
    return b


def office_02() -> SceneBuilder:
    b = SceneBuilder("office_02", "office", (7.0, 5.5))
    desks = [add(b, "desk", x, y, a, length=1.2, monitor=True) for x, y, a in
             ((-1.5, 0.55, PI / 2), (-1.5, -0.15, -PI / 2), (-0.3, 0.55, PI / 2), (-0.3, -0.15, -PI / 2))]
    for x, y, a in ((-1.5, 1.3, -PI / 2), (-1.5, -0.9, PI / 2), (-0.3, 1.3, -PI / 2), (-0.3, -0.9, PI / 2)):
        add(b, "office_chair", x, y, a)
    wall(b, "sofa", "x+", 0.5, 0.04, width=1.6, seats=2, color=F.RUST)
    table = add(b, "coffee_table", 1.6, 0.5, 0.0, length=1.0)
    shelves = [wall(b, "bookshelf", "y+", x, wood=F.BIRCH) for x in (-2.6, -1.68)]
    cab = wall(b, "cabinet", "y-", 1.0, width=1.6)
    counter = wall(b, "kitchen_counter", "x-", -1.6, length=1.2, upper=False, sink_at=0.25)
    add(b, "plant", 3.1, -2.3, variant=10)
    add(b, "plant", 3.1, 2.3, variant=11)
    add(b, "plant", 0.2, 2.35, variant=12, pot_radius=0.15, height=0.9)
    put(b, "laptop", desks[0], (0.0, 0.1))
    put(b, "keyboard", desks[1], (0.0, 0.0))
    put(b, "mouse", desks[1], (0.0, -0.35))
    put(b, "mug", desks[2], (0.05, -0.4), yaw=0.8)
    put(b, "book", desks[3], (0.0, 0.4), yaw=0.3)
    put(b, "phone", table, (0.1, 0.2), yaw=0.6)
    put(b, "cup", table, (-0.1, -0.2))
    put(b, "kettle", counter, 0, yaw=-0.5)
    put(b, "can", cab, (0.0, 0.45))
    put(b, "jar", cab, (0.0, 0.25))
    books(b, shelves[0], 1, 8, -0.37, seed=10)
    books(b, shelves[1], 2, 9, -0.35, seed=11)
    put(b, "box", "floor", (2.9, -1.35), yaw=0.3)
    return b


# ---------------------------------------------------------------- kitchens
def kitchen_01() -> SceneBuilder:
    b = SceneBuilder("kitchen_01", "kitchen", (5.0, 4.5))
    c0 = wall(b, "kitchen_counter", "y+", -0.98, length=3.0, sink_at=0.3, stove_at=-0.8)
    wall(b, "fridge", "y+", 1.02)
    c1 = wall(b, "kitchen_counter", "x-", -1.23, length=2.0)
    island = add(b, "kitchen_island", 0.3, -0.3, -PI / 2, length=1.6)
    add(b, "stool", 0.0, -1.15, PI / 2, seat_height=0.65)
    add(b, "stool", 0.6, -1.15, PI / 2, seat_height=0.65)
    add(b, "plant", 2.1, -1.9, variant=13)
    put(b, "kettle", c0, 1, yaw=0.4)
    put(b, "mug", c0, (0.0, 0.2), surface=2, yaw=1.2)
    put(b, "bowl", island, (0.0, -0.3))
    put(b, "apple", island, (0.2, 0.55))
    put(b, "orange", island, (-0.05, 0.2))
    put(b, "banana", island, (0.15, -0.55), yaw=0.6)
    put(b, "cup", island, (-0.2, -0.2))
    put(b, "bottle", c1, (0.0, -0.6))
    put(b, "plate", c1, (0.0, 0.0))
    put(b, "jar", c1, (0.05, 0.5))
    return b


def kitchen_02() -> SceneBuilder:
    b = SceneBuilder("kitchen_02", "kitchen", (4.2, 5.5))
    c0 = wall(b, "kitchen_counter", "x-", 0.9, length=3.0, sink_at=0.3, color=F.SAGE)
    wall(b, "fridge", "x-", -1.25)
    c1 = wall(b, "kitchen_counter", "x+", 1.2, length=2.4, stove_at=0.0, color=F.SAGE)
    table = dining_set(b, 0.6, -1.6, 0.0, 1.0, 0.7, 1)
    add(b, "stool", 0.0, 0.9, 0.0, seat_height=0.5)
    add(b, "plant", 1.75, -2.4, variant=14, pot_radius=0.15, height=1.0)
    put(b, "kettle", c1, 0, yaw=0.3)
    put(b, "mug", c1, (0.0, 0.1), surface=1)
    put(b, "bottle", c0, (0.0, -0.5), surface=0)
    put(b, "glass", c0, (0.1, -0.3), surface=0)
    put(b, "cereal_box", c0, (0.0, 0.25), surface=1)
    put(b, "towel", c0, (0.0, -0.15), surface=1, yaw=0.2)
    put(b, "plate", table, (0.0, -0.2))
    put(b, "bowl", table, (0.0, 0.25))
    put(b, "apple", table, (-0.22, 0.05))
    return b


def kitchen_03() -> SceneBuilder:
    b = SceneBuilder("kitchen_03", "kitchen", (6.0, 5.0))
    c0 = wall(b, "kitchen_counter", "y+", -0.9, length=3.6, sink_at=0.6, stove_at=-0.9, color=F.NAVY)
    wall(b, "fridge", "y+", 1.32)
    c1 = wall(b, "kitchen_counter", "x+", 0.4, length=1.8, upper=False, color=F.NAVY)
    table = dining_set(b, -0.6, -1.0, PI / 2, 1.6, 0.9, 2, spacing=1.15)
    add(b, "bar_stool", 2.0, -1.3, PI)
    add(b, "plant", -2.65, -2.15, variant=15)
    wall(b, "cabinet", "x-", 0.2, width=1.0, height=0.9)
    put(b, "kettle", c0, 1)
    put(b, "bowl", c0, 2)
    put(b, "banana", c1, (0.0, -0.4), yaw=0.3)
    put(b, "orange", c1, (0.05, -0.05))
    put(b, "jar", c1, (0.0, 0.35))
    for k, v in enumerate((-0.55, 0.0, 0.55)):
        put(b, "plate", table, (0.2 * (-1) ** k, v))
    put(b, "glass", table, (-0.25, 0.25))
    put(b, "bottle", table, (0.0, -0.7))
    return b


# ---------------------------------------------------------------- dining rooms
def dining_room_01() -> SceneBuilder:
    b = SceneBuilder("dining_room_01", "dining_room", (5.0, 4.5))
    table = dining_set(b, 0.0, -0.1, PI / 2, 1.8, 0.95, 2, ends=True, spacing=1.2, wood=F.WALNUT, color=F.LINEN)
    cab = wall(b, "cabinet", "y+", 0.0, wood=F.WALNUT, color=F.CREAM)
    shelf = wall(b, "bookshelf", "x-", -1.3, wood=F.WALNUT)
    add(b, "plant", -2.15, 1.9, variant=16)
    add(b, "plant", 2.15, 1.9, variant=17)
    add(b, "lamp", 2.2, -1.9)
    for v in (-0.6, 0.6):
        put(b, "plate", table, (0.28, v))
        put(b, "plate", table, (-0.28, v))
    put(b, "bowl", table, (0.0, 0.0))
    put(b, "glass", table, (0.1, -0.75))
    put(b, "bottle", table, (-0.05, 0.75))
    put(b, "vase", cab, (0.0, 0.3))
    put(b, "jar", cab, (0.0, -0.3))
    books(b, shelf, 2, 6, -0.2, seed=12)
    return b


def dining_room_02() -> SceneBuilder:
    b = SceneBuilder("dining_room_02", "dining_room", (4.5, 5.5))
    table = round_set(b, 0.0, 0.3, 1.2, 4, wood=F.OAK, color=F.SLATE)
    cab = wall(b, "cabinet", "y+", -0.6, width=1.6)
    shelf = wall(b, "bookshelf", "x+", -1.2, shelves=4, height=1.5)
    add(b, "armchair", -1.45, -2.0, PI / 4, color=F.RUST)
    side = add(b, "side_table", -0.5, -2.45, diameter=0.45)
    add(b, "lamp", -1.95, -0.8)
    add(b, "plant", 1.85, 2.35, variant=18)
    put(b, "plate", table, (0.2, 0.0))
    put(b, "plate", table, (-0.2, 0.0))
    put(b, "bowl", table, (0.0, 0.28))
    put(b, "orange", table, (0.0, -0.25))
    put(b, "can", table, (0.3, -0.3))
    put(b, "vase", cab, (0.0, 0.3))
    put(b, "glass", cab, (0.0, -0.2))
    put(b, "book", side, 0, yaw=0.6)
    books(b, shelf, 1, 7, -0.3, seed=13)
    return b


# ---------------------------------------------------------------- shops
def _stock(b: SceneBuilder, shelf: Furniture, surface: int, category: str, count: int, step: float, **params) -> None:
    """A row of ``count`` products centred on a shelf surface, ``step`` m apart."""
    for k in range(count):
        put(b, category, shelf, (0.0, (k - (count - 1) / 2) * step), surface=surface, **params)


def shop_01() -> SceneBuilder:
    b = SceneBuilder("shop_01", "shop", (7.0, 6.0))
    top = [wall(b, "shop_shelf", "y+", x) for x in (-2.4, -1.2, 0.0)]
    left = [wall(b, "shop_shelf", "x-", y, color=F.CREAM) for y in (0.6, -0.6)]
    g0 = add(b, "shop_shelf", -0.6, 0.3, 0.0, width=1.8, double_sided=True)
    g1 = add(b, "shop_shelf", 1.3, 0.3, 0.0, width=1.8, double_sided=True)
    add(b, "checkout_counter", 2.4, -1.9, PI)
    rack = add(b, "display_rack", -1.5, -1.8, PI / 2)
    wall(b, "fridge", "x+", 2.0, width=0.8)
    add(b, "plant", 3.15, -2.65, variant=19)
    _stock(b, top[0], 1, "can", 5, 0.15)
    _stock(b, top[0], 2, "bottle", 4, 0.2)
    _stock(b, top[1], 1, "cereal_box", 4, 0.25)
    _stock(b, top[2], 2, "jar", 5, 0.15)
    _stock(b, left[0], 0, "box", 2, 0.45)
    _stock(b, g0, 1, "can", 4, 0.2, color=(0.15, 0.35, 0.75, 1.0))
    _stock(b, g1, 6, "toy", 3, 0.3)
    put(b, "apple", rack, (0.0, -0.3), surface=0)
    put(b, "apple", rack, (0.0, -0.15), surface=0)
    put(b, "orange", rack, (0.0, 0.2), surface=0)
    put(b, "banana", rack, (0.0, -0.2), surface=1, yaw=0.4)
    put(b, "bowl", rack, (0.0, 0.25), surface=1)
    put(b, "vase", rack, (0.0, 0.0), surface=2)
    return b


def shop_02() -> SceneBuilder:
    b = SceneBuilder("shop_02", "shop", (5.5, 4.5))
    s = [wall(b, "shop_shelf", "x-", y, levels=5, color=F.WHITE) for y in (-0.9, 0.3)]
    s += [wall(b, "shop_shelf", "y+", x, levels=3, height=1.4) for x in (-0.9, 0.3)]
    g = add(b, "shop_shelf", 0.0, -0.8, PI / 2, width=1.6, double_sided=True, levels=3, height=1.4)
    rack = add(b, "display_rack", 2.0, 0.9, 0.0, length=1.0, depth=0.9)
    counter = add(b, "checkout_counter", 1.7, -1.5, PI / 2, length=1.4)
    add(b, "plant", 2.45, 1.95, variant=20, pot_radius=0.16)
    _stock(b, s[0], 1, "towel", 3, 0.35)
    _stock(b, s[1], 2, "mug", 4, 0.22)
    _stock(b, s[2], 1, "gamepad", 3, 0.3)
    _stock(b, s[3], 1, "book", 4, 0.25)
    _stock(b, g, 1, "phone", 4, 0.3)
    put(b, "laptop", rack, 1)
    put(b, "keyboard", rack, (0.0, 0.0), surface=0, yaw=0.0)
    put(b, "mouse", rack, (0.0, 0.0), surface=2)
    put(b, "remote", counter, (0.0, -0.25), yaw=0.3)
    put(b, "pen", counter, (0.05, 0.1), yaw=1.2)
    put(b, "box", "floor", (0.9, 1.3), yaw=0.2)
    return b


#: scene name -> recipe
SCENES: dict[str, Callable[[], SceneBuilder]] = {f.__name__: f for f in (
    bedroom_01, bedroom_02, bedroom_03, living_room_01, living_room_02, living_room_03, office_01, office_02,
    kitchen_01, kitchen_02, kitchen_03, dining_room_01, dining_room_02, shop_01, shop_02)}


def split_of(name: str) -> str:
    """``eval`` for :data:`EVAL_SCENES`, else ``train``."""
    return "eval" if name in EVAL_SCENES else "train"


def manifest_entry(b: SceneBuilder, split: str, path: str) -> dict:
    return {"name": b.name, "room_type": b.room_type, "split": split, "path": path, "objects": b.object_names()}


def build_library(out_dir: str | Path) -> list[dict]:
    """Write every library scene and ``manifest.json`` into ``out_dir``; returns the manifest."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    manifest = []
    for name, recipe in SCENES.items():
        b = recipe()
        b.save(out / f"{name}.xml")
        manifest.append(manifest_entry(b, split_of(name), f"{name}.xml"))
    (out / "manifest.json").write_text(json.dumps(manifest, indent=1) + "\n")
    return manifest


if __name__ == "__main__":
    from hsi_sim.paths import scenes_dir

    build_library(sys.argv[1] if len(sys.argv) > 1 else scenes_dir())
