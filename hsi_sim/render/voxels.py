"""Drawing local voxel grids into a MuJoCo scene render, as translucent cubes.

``add_grid`` appends one box per occupied cell of a local grid (cells, cells, cells) to an
``mjvScene`` after ``update_scene``, placed and turned like the grid (heading-aligned, see
:mod:`hsi_sim.conditions.voxels`); cells are drawn at 85 % of their size so neighbours stay
apart. The renderer needs room for the extra geoms (``max_geom``).
"""

from __future__ import annotations

import mujoco
import numpy as np

from hsi_sim.conditions.voxels import LocalGridSpec

CURRENT_RGBA = (0.15, 0.45, 0.95, 0.45)
PREDICTIVE_RGBA = (0.98, 0.55, 0.1, 0.45)


def add_grid(scene: mujoco.MjvScene, occ: np.ndarray, centre_xy: np.ndarray, heading: float,
             spec: LocalGridSpec = LocalGridSpec(), rgba=CURRENT_RGBA, fill: float = 0.85) -> int:
    """Append the occupied cells of ``occ`` as boxes; returns how many were drawn."""
    n = spec.cells
    cell_xy, cell_z = spec.size / n, (spec.z_range[1] - spec.z_range[0]) / n
    ii, jj, kk = np.nonzero(occ)
    c, s = np.cos(heading), np.sin(heading)
    gx = (ii + 0.5) * cell_xy - spec.size / 2
    gy = (jj + 0.5) * cell_xy - spec.size / 2
    pos = np.stack([centre_xy[0] + c * gx - s * gy, centre_xy[1] + s * gx + c * gy,
                    spec.z_range[0] + (kk + 0.5) * cell_z], axis=1)
    mat = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]).ravel()
    size = 0.5 * fill * np.array([cell_xy, cell_xy, cell_z])
    room = scene.maxgeom - scene.ngeom
    drawn = min(len(pos), room)
    for p in pos[:drawn]:
        g = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_BOX, size, p, mat, np.asarray(rgba, dtype=np.float32))
        scene.ngeom += 1
    return drawn


def add_outline(scene: mujoco.MjvScene, centre_xy: np.ndarray, heading: float, spec: LocalGridSpec = LocalGridSpec(),
                rgba=(0.1, 0.1, 0.1, 1.0), width: float = 0.006) -> None:
    """The grid's box as 12 thin capsules (edges), so an empty grid is visible too."""
    h = spec.size / 2
    z0, z1 = spec.z_range
    c, s = np.cos(heading), np.sin(heading)
    corners = np.array([[x, y, z] for z in (z0, z1) for x, y in ((-h, -h), (h, -h), (h, h), (-h, h))])
    world = np.stack([centre_xy[0] + c * corners[:, 0] - s * corners[:, 1],
                      centre_xy[1] + s * corners[:, 0] + c * corners[:, 1], corners[:, 2]], axis=1)
    edges = [(0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4), (0, 4), (1, 5), (2, 6), (3, 7)]
    for a, b in edges:
        if scene.ngeom >= scene.maxgeom:
            return
        g = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                            np.asarray(rgba, dtype=np.float32))
        mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_CAPSULE, width, world[a], world[b])
        scene.ngeom += 1
