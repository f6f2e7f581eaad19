"""Points on the humanoid's skin for the physical checks: 10,475 of them (SMPL-X's vertex count,
so sums over points are on the paper's scale), fixed in the body frames.

Sampling (deterministic by seed): uniform by area over the union of the humanoid's geoms in the
rest pose. Candidates are drawn geom by geom in proportion to the exact surface area

- capsule (radius r, half length h): 2 pi r (2 h) + 4 pi r^2 (cylinder side + two half spheres),
- box (half sizes a, b, c): 8 (ab + bc + ca),
- ellipsoid (semi-axes a >= b >= c): Legendre's closed form with incomplete elliptic integrals,
  S = 2 pi c^2 + 2 pi a b / sin(phi) (E(phi, m) sin^2 phi + F(phi, m) cos^2 phi),
  cos(phi) = c / a, m = a^2 (b^2 - c^2) / (b^2 (a^2 - c^2)),

and uniformly on each geom (ellipsoids: a uniform sphere direction u mapped to (a, b, c) * u,
kept with probability |u / (a, b, c)| * min(a, b, c), the area stretch of that map, so the result
is exactly uniform). Overlaps: every body has one geom, but neighbouring bodies' geoms overlap
(the torso's ellipsoids, the hips in the pelvis, the forearm in the hand). A candidate lying
inside any other geom in the rest pose is dropped, since it is not skin and would otherwise be
counted as penetrating whenever the limb is near furniture; sampling continues until ``count``
points remain. So points per geom follow each geom's exposed area. In other poses a few inner
points near the joints can come out or go deeper; that is accepted (the same holds for a skinned
mesh's vertices near a joint).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy import special

from hsi_sim import skeleton as sk
from hsi_sim.humanoid.kinematics import forward_kinematics
from hsi_sim.humanoid.model import Humanoid
from hsi_sim.rotations import quat_to_matrix

#: SMPL-X's vertex count
NUM_POINTS = 10475
_INSIDE_TOL = 1e-6  # m: a candidate must be this far inside another geom to be dropped


@dataclass(frozen=True)
class SurfacePoints:
    """Skin points fixed in the body frames, sorted by body.

    ``body`` (N,) skeleton index (0..21) of the carrying body, ``local`` (N, 3) position in that
    body's frame (m), ``geom`` (N,) geom id in the humanoid's own model, ``geom_area`` (G,) exact
    area (m^2) of each geom (before overlap removal)."""

    body: np.ndarray
    local: np.ndarray
    geom: np.ndarray
    geom_area: np.ndarray

    def __len__(self) -> int:
        return int(self.body.shape[0])


def ellipsoid_area(a: float, b: float, c: float) -> float:
    """Exact surface area (m^2) of an ellipsoid with semi-axes a, b, c (m), any order."""
    a, b, c = sorted((float(a), float(b), float(c)), reverse=True)
    if a - c < 1e-12 * a:
        return 4.0 * np.pi * a * a
    phi = np.arccos(c / a)
    m = a * a * (b * b - c * c) / (b * b * (a * a - c * c))
    s = np.sin(phi)
    return float(2 * np.pi * c * c + 2 * np.pi * a * b / s * (special.ellipeinc(phi, m) * s * s
                                                            + special.ellipkinc(phi, m) * (1 - s * s)))


def geom_area(gtype: int, size: np.ndarray) -> float:
    """Exact surface area (m^2) of a humanoid geom (capsule, box, ellipsoid) with MuJoCo ``size``."""
    if gtype == mujoco.mjtGeom.mjGEOM_CAPSULE:
        r, h = size[0], size[1]
        return float(4 * np.pi * r * h + 4 * np.pi * r * r)
    if gtype == mujoco.mjtGeom.mjGEOM_BOX:
        a, b, c = size
        return float(8 * (a * b + b * c + c * a))
    if gtype == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        return ellipsoid_area(*size)
    raise ValueError(f"surface sampling supports capsule, box and ellipsoid geoms, not type {gtype}")


def _directions(rng: np.random.Generator, n: int) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _sample_geom(rng: np.random.Generator, gtype: int, size: np.ndarray, n: int) -> np.ndarray:
    """``n`` points (n, 3) uniform by area on a geom's surface, in the geom's frame (m)."""
    if gtype == mujoco.mjtGeom.mjGEOM_CAPSULE:
        r, h = size[0], size[1]
        side = rng.random(n) < (4 * np.pi * r * h) / geom_area(gtype, size)
        theta = rng.uniform(0, 2 * np.pi, n)
        cyl = np.stack([r * np.cos(theta), r * np.sin(theta), rng.uniform(-h, h, n)], axis=1)
        d = _directions(rng, n)
        cap = r * d + np.outer(np.where(d[:, 2] >= 0, h, -h), [0.0, 0.0, 1.0])
        return np.where(side[:, None], cyl, cap)
    if gtype == mujoco.mjtGeom.mjGEOM_BOX:
        a, b, c = size
        face_area = np.array([b * c, a * c, a * b])
        axis = rng.choice(3, size=n, p=face_area / face_area.sum())
        p = rng.uniform(-1, 1, size=(n, 3)) * size
        p[np.arange(n), axis] = np.where(rng.random(n) < 0.5, -1.0, 1.0) * size[axis]
        return p
    if gtype == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        out = np.empty((0, 3))
        while len(out) < n:
            u = _directions(rng, 2 * (n - len(out)) + 8)
            keep = rng.random(len(u)) < np.linalg.norm(u / size, axis=1) * size.min()
            out = np.concatenate([out, u[keep] * size])
        return out[:n]
    raise ValueError(f"surface sampling supports capsule, box and ellipsoid geoms, not type {gtype}")


def _inside(gtype: int, size: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Points (n, 3) in a geom's frame strictly inside it by more than the tolerance (n,)."""
    if gtype == mujoco.mjtGeom.mjGEOM_CAPSULE:
        r, h = size[0], size[1]
        axial = np.clip(p[:, 2], -h, h)
        return np.linalg.norm(p - np.outer(axial, [0.0, 0.0, 1.0]), axis=1) < r - _INSIDE_TOL
    if gtype == mujoco.mjtGeom.mjGEOM_BOX:
        return np.all(np.abs(p) < size - _INSIDE_TOL, axis=1)
    if gtype == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        shrunk = size - _INSIDE_TOL
        return np.sum((p / shrunk) ** 2, axis=1) < 1.0
    raise ValueError(f"surface sampling supports capsule, box and ellipsoid geoms, not type {gtype}")


def sample_surface(humanoid: Humanoid, count: int = NUM_POINTS, seed: int = 0, drop_inner: bool = True) -> SurfacePoints:
    """``count`` skin points of ``humanoid``, uniform by area (see the module docstring).

    ``drop_inner=False`` keeps points inside other geoms (plain area weighting per geom)."""
    m = humanoid.model
    rng = np.random.default_rng(seed)
    body_of_model = {int(b): j for j, b in enumerate(humanoid.body_ids)}
    geoms = np.arange(m.ngeom)
    body = np.array([body_of_model[int(m.geom_bodyid[g])] for g in geoms])
    rot = quat_to_matrix(m.geom_quat.copy())  # geom frame -> body frame, (G, 3, 3)
    # rest pose: body frames are world-aligned at the rest joints
    centre = m.geom_pos + humanoid.shape.rest[body]
    areas = np.array([geom_area(int(m.geom_type[g]), m.geom_size[g]) for g in geoms])
    kept_geom, kept_local = [], []
    total = 0
    while total < count:
        n_per = rng.multinomial(max(count - total, 64) * (2 if drop_inner else 1), areas / areas.sum())
        for g in geoms:
            if n_per[g] == 0:
                continue
            gtype = int(m.geom_type[g])
            local = _sample_geom(rng, gtype, m.geom_size[g], int(n_per[g])) @ rot[g].T + m.geom_pos[g]
            keep = np.ones(len(local), dtype=bool)
            if drop_inner:
                world = local + humanoid.shape.rest[body[g]]
                for k in geoms:
                    if k != g:
                        keep &= ~_inside(int(m.geom_type[k]), m.geom_size[k], (world - centre[k]) @ rot[k])
            kept_geom.append(np.full(int(keep.sum()), g))
            kept_local.append(local[keep])
            total += int(keep.sum())
    geom_ids = np.concatenate(kept_geom)
    local = np.concatenate(kept_local)
    pick = rng.permutation(len(geom_ids))[:count]  # unbiased subset across geoms and batches
    geom_ids, local = geom_ids[pick], local[pick]
    order = np.argsort(body[geom_ids], kind="stable")
    return SurfacePoints(body[geom_ids][order], local[order], geom_ids[order], areas)


def world_points(surface: SurfacePoints, humanoid: Humanoid, qpos: np.ndarray) -> np.ndarray:
    """World positions (T, N, 3) in metres of the skin points for humanoid qpos (T, 91).

    Numpy forward kinematics: x = p_b + R_b @ local with p_b, R_b the world position (the joint)
    and rotation of the carrying body b."""
    root, local_rot = humanoid.qpos_to_pose(np.asarray(qpos, dtype=np.float64))
    rot, joints = forward_kinematics(humanoid.shape.offsets, root, local_rot)
    out = np.empty((root.shape[0], len(surface), 3))
    bounds = np.searchsorted(surface.body, np.arange(sk.NUM_BODY_JOINTS + 1))
    for b in range(sk.NUM_BODY_JOINTS):
        lo, hi = bounds[b], bounds[b + 1]
        if hi > lo:
            out[:, lo:hi] = joints[:, b, None, :] + surface.local[lo:hi] @ np.swapaxes(rot[:, b], 1, 2)
    return out
