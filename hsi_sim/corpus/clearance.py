"""Clearance: how deep a pose's skin lies inside the static scene, for choosing poses that avoid it.

The reach synthesis (:mod:`hsi_sim.corpus.interactions`) asks this module to score candidate
poses (a stance, the elbow's swivel, the hand's tilt, where a lifted object is carried) on the
penetration metric's own quantity: for joints J (28, 3) of one frame, the humanoid's 10,475
skin points x_n (:mod:`hsi_sim.checks.surface`) fitted to J and the scene's signed distance
s(x) (m, negative inside; walls included, floor not),

    P(J) = sum_n max(0, m - s(x_n))   (m; m = 0 is the metric's per-frame P_t)

optionally over the points of some bodies only. An :data:`SDF` is any function of points (n, 3)
to distances (n,); :func:`scene_sdf` makes one from a scene's occupancy grid and bounds.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from hsi_sim import skeleton as sk
from hsi_sim.scene.occupancy import OccupancyGrid

#: signed distance (n,) (m, negative inside the furniture) of world points (n, 3)
SDF = Callable[[np.ndarray], np.ndarray]


def scene_sdf(grid: OccupancyGrid, bounds: np.ndarray) -> SDF:
    """The scene's SDF s(x) = min(grid SDF, distance to the room's walls) (m), as in the metric
    (:func:`hsi_sim.checks.metrics.scene_sdf`)."""
    x0, y0, x1, y1 = (float(b) for b in bounds)

    def sdf(p: np.ndarray) -> np.ndarray:
        p = np.asarray(p, dtype=np.float64).reshape(-1, 3)
        walls = np.minimum(np.minimum(p[:, 0] - x0, x1 - p[:, 0]), np.minimum(p[:, 1] - y0, y1 - p[:, 1]))
        return np.minimum(grid.signed_distance(p), walls)

    return sdf


def skin_points(joints: np.ndarray, bodies: Sequence[int] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Skin points (F, n, 3) (m) of the humanoid fitted to joints (F, 28, 3), and their bodies (n,),
    of all bodies or of ``bodies`` (skeleton indices 0..21) only."""
    from hsi_sim.checks.surface import world_points
    from hsi_sim.corpus.settle import _skin

    retargeter, surface, _ = _skin()
    res = retargeter.solve(np.asarray(joints, dtype=np.float64))
    x = world_points(surface, res.humanoid, res.qpos)
    if bodies is None:
        return x, surface.body
    keep = np.isin(surface.body, list(bodies))
    return x[:, keep], surface.body[keep]


def skin_depth(joints: np.ndarray, sdf: SDF, bodies: Sequence[int] | None = None, margin: float = 0.0) -> np.ndarray:
    """P (F,) (m) of the module docstring for frames joints (F, 28, 3): the sum over the skin points
    (of ``bodies`` only if given) of max(0, margin - s(x)).

    Only the skin of bodies whose bone samples come within R_b + margin + 1 cm of the furniture
    is evaluated (R_b: the farthest a skin point of body b lies from them, so the others cannot
    be inside); frames with none are not fitted at all."""
    from hsi_sim.checks.surface import world_points
    from hsi_sim.corpus.settle import _bone_points, _sample_bodies, _skin

    retargeter, surface, reach = _skin()
    j = np.asarray(joints, dtype=np.float64).reshape(-1, sk.NUM_JOINTS, 3)
    bone = sdf(_bone_points(j).reshape(-1, 3)).reshape(len(j), -1)
    owner = _sample_bodies()
    near = np.stack([bone[:, owner == b].min(axis=1) for b in range(sk.NUM_BODY_JOINTS)], axis=1)
    near = near < reach + margin + 0.01  # (F, 22)
    if bodies is not None:
        near[:, ~np.isin(np.arange(sk.NUM_BODY_JOINTS), list(bodies))] = False
    out = np.zeros(len(j))
    frames = near.any(axis=1)
    if not frames.any():
        return out
    res = retargeter.solve(j[frames])
    x = world_points(surface, res.humanoid, res.qpos)
    look = near[frames][:, surface.body]
    s = np.full(look.shape, np.inf)
    s[look] = sdf(x[look])
    out[frames] = np.maximum(margin - s, 0.0).sum(axis=1)
    return out


def arm_bodies(side: str) -> tuple[int, int, int]:
    """Skeleton bodies (upper arm, forearm, hand) of the ``side`` arm: the shoulder, elbow and
    wrist joints' bodies."""
    return tuple(sk.INDEX[f"{side}_{n}"] for n in ("shoulder", "elbow", "wrist"))  # type: ignore[return-value]


def swivel(pole: np.ndarray, base: np.ndarray, end: np.ndarray, degrees: np.ndarray) -> np.ndarray:
    """Poles (K, 3) of a two-bone chain base -> end turned about the unit axis u = (end - base) /
    |end - base| by the angles ``degrees`` (K,) (Rodrigues: p cos a + (u x p) sin a + u (u.p)(1 - cos a));
    the middle joint swivels on its circle about the base-end line."""
    u = np.asarray(end, dtype=np.float64) - np.asarray(base, dtype=np.float64)
    u = u / max(float(np.linalg.norm(u)), 1e-9)
    p = np.asarray(pole, dtype=np.float64)
    a = np.radians(np.asarray(degrees, dtype=np.float64))[:, None]
    return p * np.cos(a) + np.cross(u, p)[None] * np.sin(a) + u * float(u @ p) * (1.0 - np.cos(a))
