"""Scene perception benchmarks on a furnished 8 x 8 m room (walls 2.6 m, grid 2.4 m high).

- ``scene_grid_build_s``: seconds to build its static 2 cm occupancy grid from mj_ray columns
  (no cache), median of 3 runs.
- ``dual_voxel_ms``: milliseconds for one dual 32^3 grid (current + predictive, locomotion
  rule, dynamic objects stamped) from the built grid, median over 200 calls at varied poses.
- ``scene_occupied_fraction``: share of occupied voxels (what the room holds), for context.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from benchmarks import Result, median_seconds
from hsi_sim.conditions.voxels import DynamicStamp, LocalVoxelizer
from hsi_sim.scene import load_scene
from hsi_sim.scene.builder import SceneBuilder
from hsi_sim.scene.occupancy import build_grid
from hsi_sim.vocabulary.stages import LOCOMOTION

METRICS = ("scene_grid_build_s", "dual_voxel_ms", "scene_occupied_fraction")


def furnished_room() -> SceneBuilder:
    """An 8 x 8 m living/dining room: sofa, armchair, tables, chairs, shelves, plants, objects.

    Furniture faces +x in its own frame (its back is -x); wall pieces use ``wall_pose``."""
    b = SceneBuilder("bench_room_8x8", "living_room", size=(8.0, 8.0))

    def at_wall(kind: str, name: str, wall: str, offset: float) -> None:
        b.add_furniture(kind, name, *b.wall_pose(kind, wall, offset))

    at_wall("sofa", "sofa_1", "y-", -2.0)
    at_wall("tv_stand", "tv_stand_1", "y+", -2.0)
    at_wall("bookshelf", "bookshelf_1", "x+", -2.0)
    at_wall("cabinet", "cabinet_1", "y+", 1.5)
    at_wall("armchair", "armchair_1", "x-", -1.5)
    b.add_furniture("coffee_table", "coffee_table_1", -2.0, -2.1, np.pi / 2)
    b.add_furniture("dining_table", "dining_table_1", 1.8, 0.5, 0.0)
    for k, (x, y, yaw) in enumerate([(1.3, -0.6, np.pi / 2), (2.3, -0.6, np.pi / 2),
                                     (1.3, 1.6, -np.pi / 2), (2.3, 1.6, -np.pi / 2)]):
        b.add_furniture("chair", f"chair_{k + 1}", x, y, yaw)
    b.add_furniture("plant", "plant_1", 3.5, 3.5)
    b.add_furniture("plant", "plant_2", -3.5, 3.5)
    b.add_furniture("side_table", "side_table_1", 0.0, -1.0)
    b.add_furniture("lamp", "lamp_1", -3.6, -3.6)
    b.add_object("cup", "cup_1", on="coffee_table_1")
    b.add_object("book", "book_1", on="dining_table_1")
    b.add_object("bowl", "bowl_1", on="dining_table_1", slot=(0.1, 0.4))
    return b


def run() -> list[Result]:
    scene = load_scene(furnished_room().spec(), name="bench_room_8x8")
    data = scene.make_data()
    bounds = scene.index.bounds
    grid = build_grid(scene.model, data, bounds, 0.02, 2.4)
    seconds = median_seconds(lambda: build_grid(scene.model, data, bounds, 0.02, 2.4), repeats=3, warmup=0)
    vox = LocalVoxelizer(grid, dynamic=DynamicStamp(scene.model))
    rng = np.random.default_rng(0)
    poses = [(rng.uniform(bounds[:2] + 0.5, bounds[2:] - 0.5), rng.uniform(-np.pi, np.pi)) for _ in range(200)]
    goal = np.array([0.0, 0.0])
    for p, h in poses[:10]:
        vox.dual(p, h, LOCOMOTION, goal, data)
    times = []
    for p, h in poses:
        t0 = time.perf_counter()
        vox.dual(p, h, LOCOMOTION, goal, data)
        times.append(time.perf_counter() - t0)
    return [
        Result("scene_grid_build_s", seconds, "s", "lower", 5.0),
        Result("dual_voxel_ms", statistics.median(times) * 1000.0, "ms", "lower", 1.0),
        Result("scene_occupied_fraction", float(grid.occupied.mean()), "fraction", "higher"),
    ]
