"""A simple furnished room composed with ``mujoco.MjSpec`` (floor, four walls, a table, a chair).

Used by the foundation demo and tests until the scene library (``scenes_mjcf/``) is loaded by
``hsi_sim.scene``. Geoms of the room are in geom group 0; dimensions in metres.
"""

from __future__ import annotations

import mujoco
import numpy as np

from hsi_sim.humanoid.mjcf import attach_humanoid
from hsi_sim.humanoid.shape import BodyShape

HUMANOID_PREFIX = "humanoid/"
WOOD = (0.55, 0.38, 0.22, 1.0)
WALL = (0.82, 0.8, 0.76, 1.0)


def _box(body: mujoco.MjsBody, name: str, center, half, rgba) -> None:
    body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=center, size=half, rgba=rgba, group=0)


def _visual(spec: mujoco.MjSpec) -> None:
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.45, 0.45, 0.45]
    spec.visual.quality.shadowsize = 4096
    spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                     rgb1=[0.72, 0.7, 0.66], rgb2=[0.62, 0.6, 0.56], width=512, height=512)
    spec.add_material(name="floor", textures=["", "grid"], texrepeat=[8, 8], reflectance=0.05)


def build_room(size: tuple[float, float] = (6.0, 5.0), height: float = 2.6, furnished: bool = True) -> mujoco.MjSpec:
    """MjSpec of a room ``size`` = (x, y) metres centred on the origin, walls ``height`` high."""
    sx, sy = size
    spec = mujoco.MjSpec()
    spec.modelname = "simple_room"
    spec.compiler.degree = False
    _visual(spec)
    wb = spec.worldbody
    wb.add_light(name="sun", pos=[0.5, -0.5, height + 1.0], dir=[-0.2, 0.2, -1.0], castshadow=True,
                 diffuse=[0.6, 0.6, 0.6], ambient=[0.1, 0.1, 0.1])
    wb.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[sx / 2, sy / 2, 0.05], material="floor", group=0)
    t = 0.05
    for name, c, h in (("wall_x+", (sx / 2 + t, 0, height / 2), (t, sy / 2 + 2 * t, height / 2)),
                       ("wall_x-", (-sx / 2 - t, 0, height / 2), (t, sy / 2 + 2 * t, height / 2)),
                       ("wall_y+", (0, sy / 2 + t, height / 2), (sx / 2, t, height / 2)),
                       ("wall_y-", (0, -sy / 2 - t, height / 2), (sx / 2, t, height / 2))):
        _box(wb, name, c, h, WALL)
    if furnished:
        table = wb.add_body(name="table", pos=[1.6, 1.2, 0.0])
        _box(table, "table_top", (0, 0, 0.73), (0.6, 0.4, 0.02), WOOD)
        for i, (x, y) in enumerate(np.array([(1, 1), (1, -1), (-1, 1), (-1, -1)]) * (0.55, 0.35)):
            _box(table, f"table_leg{i}", (x, y, 0.355), (0.025, 0.025, 0.355), WOOD)
        chair = wb.add_body(name="chair", pos=[1.6, 0.45, 0.0])
        _box(chair, "chair_seat", (0, 0, 0.45), (0.22, 0.22, 0.02), WOOD)
        _box(chair, "chair_back", (0, -0.21, 0.7), (0.22, 0.02, 0.25), WOOD)
        for i, (x, y) in enumerate(np.array([(1, 1), (1, -1), (-1, 1), (-1, -1)]) * 0.19):
            _box(chair, f"chair_leg{i}", (x, y, 0.215), (0.02, 0.02, 0.215), WOOD)
    return spec


def room_with_humanoid(shape: BodyShape | None = None, **room_kwargs) -> tuple[mujoco.MjModel, mujoco.MjSpec]:
    """Compiled room with a humanoid attached under :data:`HUMANOID_PREFIX`, and its spec."""
    spec = build_room(**room_kwargs)
    attach_humanoid(spec, shape, prefix=HUMANOID_PREFIX)
    return spec.compile(), spec
