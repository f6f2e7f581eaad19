"""Static occupancy grid of a scene from vertical ray columns, cached on disk, with a signed
distance field.

Grid: voxels of ``voxel`` metres (2 cm by default) over the room bounds in x/y and
z in [0, height]; voxel (i, j, k) has its centre at origin + (i, j, k + 1/2) * voxel ... with
origin the (xmin, ymin, 0) corner, i.e. centre = origin + ((i, j, k) + 0.5) * voxel.
A voxel is occupied when its centre is inside a static geom (geom group 0).

Build: for every static geom and every column (x, y of voxel centres) under the geom's world
bounding box, rays are cast along the column at that geom alone (``mju_rayGeom`` for
primitives, ``mj_rayMesh`` for meshes, which hits the real triangles). A convex geom's entry
is the first hit from above and its exit the first hit from below; for a non-convex mesh every
crossing of the downward ray is found (restarting just past each hit) and the crossings pair
up by parity into (entry, exit) intervals. The voxel centres inside an interval are occupied. Planes
(the floor) are the half space below them, which the grid (z >= 0) does not contain.

Cache: ``<cache>/occupancy/<key>.npz`` where the key hashes the static geoms as compiled
(types, sizes, world poses, mesh vertices and faces), the bounds, voxel size and height, and a
format version, so any change to the scene gives a new key. The signed distance field is cached
too, ``<cache>/sdf/<key>.npz`` with the key a hash of the occupied voxels themselves (their bits,
shape, voxel size), the truncation and :data:`SDF_VERSION`: it is a pure function of those, so
any grid, cached or built, finds its field. Both are written atomically under a unique temporary
name (two processes may write the same entry at once) and an unreadable entry is rebuilt.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from scipy import ndimage

from hsi_sim.cache import READ_ERRORS
from hsi_sim.paths import cache_dir
from hsi_sim.scene import format as fmt

FORMAT_VERSION = 1
#: bump when :meth:`OccupancyGrid.sdf` computes another field from the same grid
SDF_VERSION = 1
_DOWN = np.array([0.0, 0.0, -1.0])
_EPS = 1e-7


@dataclass
class OccupancyGrid:
    """Boolean voxels ``occupied[i, j, k]`` (x, y, z) with ``origin`` (3,) corner and ``voxel`` size (m)."""

    occupied: np.ndarray
    origin: np.ndarray
    voxel: float

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(self.occupied.shape)

    @property
    def extent(self) -> np.ndarray:
        """Upper corner (3,) of the grid, m."""
        return self.origin + np.array(self.occupied.shape) * self.voxel

    def centres(self, axis: int) -> np.ndarray:
        """Voxel-centre coordinates along ``axis`` (0 x, 1 y, 2 z)."""
        return self.origin[axis] + (np.arange(self.occupied.shape[axis]) + 0.5) * self.voxel

    def indices(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Voxel indices (N, 3) of points (N, 3) and a mask of those inside the grid."""
        idx = np.floor((np.asarray(points) - self.origin) / self.voxel).astype(np.int64)
        inside = np.all((idx >= 0) & (idx < np.array(self.occupied.shape)), axis=-1)
        return idx, inside

    def lookup(self, points: np.ndarray, outside: bool = True) -> np.ndarray:
        """Occupancy (N,) of the voxels holding ``points``; ``outside`` for points off the grid."""
        idx, inside = self.indices(points)
        out = np.full(idx.shape[:-1], outside, dtype=bool)
        i = idx[inside]
        out[inside] = self.occupied[i[:, 0], i[:, 1], i[:, 2]]
        return out

    # -- signed distance ------------------------------------------------------------------------
    def sdf(self, truncation: float = 0.3, cache: bool = True) -> np.ndarray:
        """Signed distance (m, float32) at voxel centres, truncated to +``truncation`` away from
        geometry: + outside (distance to the nearest occupied centre minus half a voxel), -
        inside (minus the distance to the nearest free centre, plus half a voxel). Euclidean
        distance transforms on the bounding box of each connected occupied region, padded by the
        truncation, so the cost follows the furniture rather than the room. Computed once, and
        kept on disk (``cache`` False: neither read nor written there)."""
        cached = getattr(self, "_sdf", None)
        if cached is not None and self._sdf_truncation == truncation:
            return cached
        from hsi_sim import cache as disk

        path = self._sdf_entry(truncation) if cache else None
        field = disk.load_array(path, self.occupied.shape, np.float32) if path is not None else None
        if field is None:
            field = self._compute_sdf(truncation)
            if path is not None:
                disk.save_array(path, field)  # compressed: mostly the truncation value, ~1/40 of the raw size
        self._sdf, self._sdf_truncation = field, truncation
        return field

    def _sdf_entry(self, truncation: float) -> Path:
        from hsi_sim.cache import digest, entry

        key = digest(f"sdf v{SDF_VERSION} {self.occupied.shape} {self.voxel!r} {float(truncation)!r}",
                     np.packbits(self.occupied.ravel()), length=24)
        return entry("sdf", key, ".npz")

    def _compute_sdf(self, truncation: float) -> np.ndarray:
        occ = self.occupied
        field = np.full(occ.shape, truncation, dtype=np.float32)
        labels, _ = ndimage.label(occ)
        pad = int(np.ceil(truncation / self.voxel)) + 1
        half = 0.5 * self.voxel
        for k, box in enumerate(ndimage.find_objects(labels), start=1):
            crop = tuple(slice(max(b.start - pad, 0), min(b.stop + pad, n)) for b, n in zip(box, occ.shape))
            sub = occ[crop]
            own = labels[crop] == k
            outside = ndimage.distance_transform_edt(~sub) * self.voxel - half
            inside = ndimage.distance_transform_edt(sub) * self.voxel - half
            region = field[crop]
            free = ~sub
            region[free] = np.minimum(region[free], outside[free])
            region[own] = -inside[own]
        return field

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (...) in metres of world points (..., 3) to the static geometry
        (negative = penetration), trilinear between voxel centres; the floor plane is not part
        of it (use z for the floor). Points off the grid get the value of the nearest grid cell."""
        p = np.asarray(points, dtype=np.float64)
        coords = ((p.reshape(-1, 3) - self.origin) / self.voxel - 0.5).T
        out = ndimage.map_coordinates(self.sdf(), coords, order=1, mode="nearest", prefilter=False)
        return out.reshape(p.shape[:-1])

    # -- storage --------------------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> Path:
        """Atomic (a unique temporary file, then ``os.replace``), compressed (bit-packed) ``.npz``."""
        from hsi_sim.episode.record import atomic_write

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(path, lambda tmp: np.savez_compressed(
            tmp, bits=np.packbits(self.occupied.ravel()), shape=np.array(self.occupied.shape), origin=self.origin,
            voxel=np.float64(self.voxel), version=np.int64(FORMAT_VERSION)))
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> "OccupancyGrid":
        with np.load(path, allow_pickle=False) as f:
            if int(f["version"]) != FORMAT_VERSION:
                raise ValueError(f"occupancy cache {path} has format {int(f['version'])}, expected {FORMAT_VERSION}")
            shape = tuple(int(s) for s in f["shape"])
            occ = np.unpackbits(f["bits"], count=int(np.prod(shape))).astype(bool).reshape(shape)
            return cls(occ, f["origin"].astype(np.float64), float(f["voxel"]))


# -- building --------------------------------------------------------------------------------------
def static_geoms(model: mujoco.MjModel, groups: tuple[int, ...] = (fmt.STATIC_GROUP,)) -> np.ndarray:
    """Ids of the geoms that make the static occupancy (given groups, bodies without joints)."""
    ids = []
    for g in range(model.ngeom):
        if model.geom_group[g] not in groups:
            continue
        b = model.geom_bodyid[g]
        moving = False
        while b != 0:
            moving |= model.body_jntnum[b] > 0
            b = model.body_parentid[b]
        if not moving:
            ids.append(g)
    return np.array(ids, dtype=np.int64)


def geom_world_aabb(model: mujoco.MjModel, data: mujoco.MjData, g: int) -> tuple[np.ndarray, np.ndarray]:
    """World axis-aligned box (min, max corners) of geom ``g`` from MuJoCo's local box."""
    c, h = model.geom_aabb[g][:3], model.geom_aabb[g][3:]
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h + c
    world = corners @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g]
    return world.min(0), world.max(0)


#: horizontal offset (m) of mesh rays from the column centre: rays exactly through mesh edges or
#: vertices (common on symmetric meshes) can slip between triangles; 1 um moves off them
_MESH_JITTER = np.array([1.1e-6, 0.7e-6, 0.0])


def _cast(model: mujoco.MjModel, data: mujoco.MjData, g: int, start: np.ndarray, vec: np.ndarray) -> float:
    if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
        return mujoco.mj_rayMesh(model, data, g, start + _MESH_JITTER, vec)
    return mujoco.mju_rayGeom(data.geom_xpos[g], data.geom_xmat[g], model.geom_size[g], start, vec,
                              int(model.geom_type[g]))


def _intervals(model: mujoco.MjModel, data: mujoco.MjData, g: int, x: float, y: float, top: float,
               bottom: float, convex: bool) -> list[tuple[float, float]]:
    """(low, high) heights where the vertical line at (x, y) is inside geom ``g``.

    Convex geoms: the first hit of a ray cast down from ``top`` is the entry, of a ray cast up
    from ``bottom`` the exit. Other meshes: all crossings of the downward ray (restarting just
    past each hit), paired by parity into (entry, exit)."""
    down, up = np.array([0.0, 0.0, -1.0]), np.array([0.0, 0.0, 1.0])
    start = np.array([x, y, top])
    d = _cast(model, data, g, start, down)
    if d < 0:
        return []
    if convex:
        u = _cast(model, data, g, np.array([x, y, bottom]), up)
        return [(bottom + u, top - d)] if u >= 0 and bottom + u <= top - d else []
    hits, travelled = [top - d], d + _EPS
    for _ in range(63):
        d = _cast(model, data, g, start - travelled * up, down)
        if d < 0:
            break
        travelled += d
        hits.append(top - travelled)
        travelled += _EPS
    return [(leave, enter) for enter, leave in zip(hits[0::2], hits[1::2])]


def _is_convex(model: mujoco.MjModel, g: int) -> bool:
    """Primitives are convex; a mesh is when its volume equals its convex hull's (0.1 %)."""
    if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH:
        return True
    from scipy.spatial import ConvexHull

    m = model.geom_dataid[g]
    v = model.mesh_vert[model.mesh_vertadr[m]: model.mesh_vertadr[m] + model.mesh_vertnum[m]].astype(np.float64)
    f = model.mesh_face[model.mesh_faceadr[m]: model.mesh_faceadr[m] + model.mesh_facenum[m]]
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    volume = abs(np.einsum("ij,ij->i", a, np.cross(b, c)).sum()) / 6.0
    return volume >= 0.999 * ConvexHull(v).volume


def build_grid(model: mujoco.MjModel, data: mujoco.MjData, bounds: np.ndarray, voxel: float = 0.02,
               height: float = 2.4, groups: tuple[int, ...] = (fmt.STATIC_GROUP,), progress: bool = False) -> OccupancyGrid:
    """Occupancy of the static geoms over ``bounds`` (xmin, ymin, xmax, ymax) and z in [0, height]."""
    x0, y0, x1, y1 = (float(b) for b in bounds)
    shape = (int(np.ceil((x1 - x0) / voxel - 1e-9)), int(np.ceil((y1 - y0) / voxel - 1e-9)), int(np.ceil(height / voxel - 1e-9)))
    origin = np.array([x0, y0, 0.0])
    occ = np.zeros(shape, dtype=bool)
    grid = OccupancyGrid(occ, origin, voxel)
    xs, ys, zs = grid.centres(0), grid.centres(1), grid.centres(2)
    top_z = height + 1.0
    geoms = [g for g in static_geoms(model, groups) if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE]
    iterator = geoms
    if progress:
        from tqdm import tqdm

        iterator = tqdm(geoms, desc="occupancy", unit="geom")
    for g in iterator:
        lo, hi = geom_world_aabb(model, data, g)
        if hi[2] < 0 or lo[2] > height:
            continue
        ia, ib = np.searchsorted(xs, lo[0] - 1e-9), np.searchsorted(xs, hi[0] + 1e-9)
        ja, jb = np.searchsorted(ys, lo[1] - 1e-9), np.searchsorted(ys, hi[1] + 1e-9)
        bottom = min(lo[2], 0.0) - 1.0
        convex = _is_convex(model, g)
        for i in range(ia, ib):
            for j in range(ja, jb):
                for low, high in _intervals(model, data, g, xs[i], ys[j], top_z, bottom, convex):
                    ka, kb = np.searchsorted(zs, low), np.searchsorted(zs, high, side="right")
                    occ[i, j, ka:kb] = True
    return grid


def cache_key(model: mujoco.MjModel, data: mujoco.MjData, bounds: np.ndarray, voxel: float, height: float,
              groups: tuple[int, ...] = (fmt.STATIC_GROUP,)) -> str:
    """Hash of everything the static grid depends on."""
    h = hashlib.sha256()
    h.update(f"v{FORMAT_VERSION}|{voxel:.6f}|{height:.6f}|{groups}|".encode())
    h.update(np.round(np.asarray(bounds, dtype=np.float64), 9).tobytes())
    for g in static_geoms(model, groups):
        h.update(np.array([model.geom_type[g], model.geom_dataid[g]], dtype=np.int64).tobytes())
        h.update(np.round(np.concatenate([model.geom_size[g], data.geom_xpos[g], data.geom_xmat[g]]), 9).tobytes())
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
            m = model.geom_dataid[g]
            va, vn = model.mesh_vertadr[m], model.mesh_vertnum[m]
            fa, fn = model.mesh_faceadr[m], model.mesh_facenum[m]
            h.update(np.round(model.mesh_vert[va: va + vn], 9).tobytes())
            h.update(model.mesh_face[fa: fa + fn].tobytes())
    return h.hexdigest()[:24]


def scene_grid(model: mujoco.MjModel, data: mujoco.MjData, bounds: np.ndarray, voxel: float = 0.02,
               height: float = 2.4, cache: bool = True, progress: bool = False) -> OccupancyGrid:
    """The static grid, from the disk cache when its key matches, else built (and cached)."""
    if not cache:
        return build_grid(model, data, bounds, voxel, height, progress=progress)
    path = cache_dir() / "occupancy" / f"{cache_key(model, data, bounds, voxel, height)}.npz"
    if path.is_file():
        try:
            return OccupancyGrid.load(path)
        except READ_ERRORS:
            path.unlink(missing_ok=True)  # unreadable cache entry: rebuild it
    grid = build_grid(model, data, bounds, voxel, height, progress=progress)
    grid.save(path)
    return grid
