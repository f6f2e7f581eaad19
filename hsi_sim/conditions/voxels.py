"""Local, heading-aligned voxel grids around the character: the model's view of the scene.

A local grid has ``cells`` (32) voxels per axis over a square of ``size`` (1.2 m) in x/y
centred on a point, and ``z_range`` (0.1 .. 1.2 m above the floor; the bottom 0.1 m is left
out as in the LINGO release) in height; its x axis points along the character's heading.
Cell (i, j, k) has its centre at c + R(heading) @ (x_i, y_j, 0) + (0, 0, z_k) with
x_i = (i + 1/2) * size / cells - size / 2 and z_k = z_lo + (k + 1/2) * (z_hi - z_lo) / cells.
A cell is occupied when its centre lies in an occupied static voxel, outside the room grid
(out of bounds counts as occupied), or inside a dynamic object at its current pose (stamped
analytically from the object's geoms: boxes, spheres, capsules, cylinders, ellipsoids, and
meshes through their convex hull's half spaces).

The dual grid stacks the current grid (at the window's first-frame pelvis) and the predictive
grid (at the stage's pelvis goal; for locomotion 0.8 m from the pelvis towards the goal; for
hand-held interactions a copy of the current grid), both with the current heading. The model
sees each as a 32x32 image with height as channels: ``dual[g, i, j, k]`` -> channel g*32 + k.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial import ConvexHull

from hsi_sim.scene import format as fmt
from hsi_sim.scene.occupancy import OccupancyGrid
from hsi_sim.vocabulary.stages import HAND_HELD, LOCOMOTION

#: how far ahead (m) a walk's predictive grid goes
LOCOMOTION_LOOKAHEAD = 0.8


@dataclass(frozen=True)
class LocalGridSpec:
    cells: int = 32
    size: float = 1.2
    z_range: tuple[float, float] = (0.1, 1.2)

    def offsets(self) -> tuple[np.ndarray, np.ndarray]:
        """Horizontal cell-centre offsets (cells*cells, 2) in the heading frame, heights (cells,)."""
        c = (np.arange(self.cells) + 0.5) * self.size / self.cells - self.size / 2
        xy = np.stack(np.meshgrid(c, c, indexing="ij"), axis=-1).reshape(-1, 2)
        lo, hi = self.z_range
        z = lo + (np.arange(self.cells) + 0.5) * (hi - lo) / self.cells
        return xy, z


class DynamicStamp:
    """Inside tests for the geoms of a scene's dynamic objects (group 1) at their current pose."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.geoms = [g for g in range(model.ngeom) if model.geom_group[g] == fmt.DYNAMIC_GROUP]
        self._hulls: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        for g in self.geoms:
            if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
                m = model.geom_dataid[g]
                v = model.mesh_vert[model.mesh_vertadr[m]: model.mesh_vertadr[m] + model.mesh_vertnum[m]]
                eq = ConvexHull(v).equations  # (F, 4): n . x + d <= 0 inside, in the geom frame
                self._hulls[g] = (eq[:, :3], eq[:, 3])

    def inside(self, data: mujoco.MjData, points: np.ndarray) -> np.ndarray:
        """Mask (N,) of world points inside any dynamic geom."""
        out = np.zeros(len(points), dtype=bool)
        for g in self.geoms:
            pos = data.geom_xpos[g]
            near = np.einsum("ij,ij->i", points - pos, points - pos) <= self.model.geom_rbound[g] ** 2
            if near.any():
                local = (points[near] - pos) @ data.geom_xmat[g].reshape(3, 3)
                out[np.flatnonzero(near)[_inside_local(self.model, g, local, self._hulls.get(g))]] = True
        return out

    def stamp(self, data: mujoco.MjData, occ: np.ndarray, spec: "LocalGridSpec", centre_xy: np.ndarray,
              heading: float) -> None:
        """Mark the cells of a local grid ``occ`` (n, n, n) whose centres are inside a dynamic geom.

        Only the block of cells within each geom's bounding sphere is tested."""
        if not self.geoms:
            return
        n = spec.cells
        cell_xy = spec.size / n
        z_lo, z_hi = spec.z_range
        cell_z = (z_hi - z_lo) / n
        c, s = np.cos(heading), np.sin(heading)
        ids = np.asarray(self.geoms)
        pos_all, r_all = data.geom_xpos[ids], self.model.geom_rbound[ids]
        d_all = pos_all[:, :2] - centre_xy
        q_all = np.stack([c * d_all[:, 0] + s * d_all[:, 1], -s * d_all[:, 0] + c * d_all[:, 1]], axis=1)
        half = spec.size / 2
        near = (np.all(np.abs(q_all) <= half + r_all[:, None], axis=1)
                & (pos_all[:, 2] + r_all >= z_lo) & (pos_all[:, 2] - r_all <= z_hi))
        for k in np.flatnonzero(near):  # only geoms whose bounding sphere meets the grid's box
            g, pos, r, q = int(ids[k]), pos_all[k], r_all[k], q_all[k]
            lo = np.floor((q - r + spec.size / 2) / cell_xy).astype(int)
            hi = np.floor((q + r + spec.size / 2) / cell_xy).astype(int)
            klo, khi = int(np.floor((pos[2] - r - z_lo) / cell_z)), int(np.floor((pos[2] + r - z_lo) / cell_z))
            lo, hi = np.maximum(lo, 0), np.minimum(hi, n - 1)
            klo, khi = max(klo, 0), min(khi, n - 1)
            if np.any(lo > hi) or klo > khi:
                continue
            ii, jj, kk = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1), np.arange(klo, khi + 1),
                                     indexing="ij")
            gx = (ii + 0.5) * cell_xy - spec.size / 2
            gy = (jj + 0.5) * cell_xy - spec.size / 2
            world = np.stack([centre_xy[0] + c * gx - s * gy, centre_xy[1] + s * gx + c * gy,
                              z_lo + (kk + 0.5) * cell_z], axis=-1).reshape(-1, 3)
            local = (world - pos) @ data.geom_xmat[g].reshape(3, 3)
            hit = _inside_local(self.model, g, local, self._hulls.get(g))
            occ[ii.ravel()[hit], jj.ravel()[hit], kk.ravel()[hit]] = True


def _inside_local(m: mujoco.MjModel, g: int, p: np.ndarray, hull) -> np.ndarray:
    t, s = m.geom_type[g], m.geom_size[g]
    if t == mujoco.mjtGeom.mjGEOM_BOX:
        return np.all(np.abs(p) <= s, axis=1)
    if t == mujoco.mjtGeom.mjGEOM_SPHERE:
        return np.einsum("ij,ij->i", p, p) <= s[0] ** 2
    if t == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        return np.sum((p / s) ** 2, axis=1) <= 1.0
    if t == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return (p[:, 0] ** 2 + p[:, 1] ** 2 <= s[0] ** 2) & (np.abs(p[:, 2]) <= s[1])
    if t == mujoco.mjtGeom.mjGEOM_CAPSULE:
        z = np.clip(p[:, 2], -s[1], s[1])
        return p[:, 0] ** 2 + p[:, 1] ** 2 + (p[:, 2] - z) ** 2 <= s[0] ** 2
    if t == mujoco.mjtGeom.mjGEOM_MESH and hull is not None:
        normals, offsets = hull
        return np.all(p @ normals.T + offsets <= 1e-9, axis=1)
    return np.zeros(len(p), dtype=bool)


class LocalVoxelizer:
    """Samples local grids from a static grid (and optional dynamic objects)."""

    def __init__(self, grid: OccupancyGrid, spec: LocalGridSpec = LocalGridSpec(), dynamic: DynamicStamp | None = None) -> None:
        self.grid, self.spec, self.dynamic = grid, spec, dynamic
        self._xy, self._z = spec.offsets()
        kz = np.floor((self._z - grid.origin[2]) / grid.voxel).astype(np.int64)
        self._kz_ok = (kz >= 0) & (kz < grid.shape[2])
        self._kz = np.clip(kz, 0, grid.shape[2] - 1)
        self._flat = grid.occupied.ravel()  # gathers by flat index: (i * ny + j) * nz + k

    def local(self, centre_xy: np.ndarray, heading: float, data: mujoco.MjData | None = None,
              outside_occupied: bool = True) -> np.ndarray:
        """Occupancy (cells, cells, cells) [x, y, z] of the grid centred at ``centre_xy``
        (``outside_occupied=False`` leaves cells beyond the room free, for pictures)."""
        c, s = np.cos(heading), np.sin(heading)
        world_xy = self._xy @ np.array([[c, s], [-s, c]]) + np.asarray(centre_xy, dtype=np.float64)[:2]
        ij = np.floor((world_xy - self.grid.origin[:2]) / self.grid.voxel).astype(np.int64)
        ok = np.all((ij >= 0) & (ij < np.array(self.grid.shape[:2])), axis=1)
        ij = np.clip(ij, 0, np.array(self.grid.shape[:2]) - 1)
        _, ny, nz = self.grid.shape
        occ = self._flat[((ij[:, 0] * ny + ij[:, 1]) * nz)[:, None] + self._kz[None, :]]
        if outside_occupied:
            occ |= ~(ok[:, None] & self._kz_ok[None, :])
        else:
            occ &= ok[:, None] & self._kz_ok[None, :]
        n = self.spec.cells
        occ = occ.reshape(n, n, n)
        if self.dynamic is not None and data is not None:
            self.dynamic.stamp(data, occ, self.spec, np.asarray(centre_xy, dtype=np.float64)[:2], heading)
        return occ

    def dual(self, pelvis_xy: np.ndarray, heading: float, stage: str, goal_xy: np.ndarray | None = None,
             data: mujoco.MjData | None = None, outside_occupied: bool = True) -> np.ndarray:
        """(2, cells, cells, cells): current grid and predictive grid by the stage rule."""
        current = self.local(pelvis_xy, heading, data, outside_occupied)
        target = predictive_centre(np.asarray(pelvis_xy)[:2], stage, goal_xy)
        predictive = current.copy() if target is None else self.local(target, heading, data, outside_occupied)
        return np.stack([current, predictive])


def predictive_centre(pelvis_xy: np.ndarray, stage: str, goal_xy: np.ndarray | None) -> np.ndarray | None:
    """Centre of the predictive grid: None means 'copy the current grid'."""
    if stage == HAND_HELD or goal_xy is None:
        return None
    goal = np.asarray(goal_xy, dtype=np.float64)[:2]
    if stage == LOCOMOTION:
        d = goal - pelvis_xy
        dist = float(np.linalg.norm(d))
        return goal if dist <= LOCOMOTION_LOOKAHEAD else pelvis_xy + d * (LOCOMOTION_LOOKAHEAD / dist)
    return goal


def as_channels(dual: np.ndarray) -> np.ndarray:
    """(2, n, n, n) [grid, x, y, z] -> (2n, n, n) [channel = grid*n + z, x, y] for the ViT."""
    g, n = dual.shape[0], dual.shape[1]
    return np.ascontiguousarray(dual.transpose(0, 3, 1, 2).reshape(g * n, n, n))
