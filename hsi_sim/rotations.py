"""Batched rotation helpers on numpy arrays (rotation matrices act on column vectors).

Quaternions are MuJoCo's (w, x, y, z). Everything is vectorized over leading dimensions.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

_EPS = 1e-12


def normalize(v: np.ndarray, axis: int = -1) -> np.ndarray:
    """Unit vectors along ``axis`` (zero vectors stay zero)."""
    n = np.linalg.norm(v, axis=axis, keepdims=True)
    return v / np.maximum(n, _EPS)


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrices (..., 3, 3) with ``skew(a) @ b == cross(a, b)``."""
    out = np.zeros(v.shape[:-1] + (3, 3))
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    out[..., 0, 1], out[..., 0, 2] = -z, y
    out[..., 1, 0], out[..., 1, 2] = z, -x
    out[..., 2, 0], out[..., 2, 1] = -y, x
    return out


def axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rodrigues: rotations (..., 3, 3) by ``angle`` (radians) about unit ``axis`` (..., 3)."""
    k = skew(axis)
    a = np.asarray(angle)[..., None, None]
    return np.eye(3) + np.sin(a) * k + (1.0 - np.cos(a)) * (k @ k)


def exp_map(rotvec: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of rotation vectors (..., 3) (axis times angle)."""
    angle = np.linalg.norm(rotvec, axis=-1)
    return axis_angle(rotvec / np.maximum(angle, _EPS)[..., None], angle)


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest rotations (..., 3, 3) taking unit vectors ``a`` to unit vectors ``b``.

    For opposite vectors the axis is any one perpendicular to ``a``."""
    axis = np.cross(a, b)
    s = np.linalg.norm(axis, axis=-1)
    c = np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)
    fallback = np.cross(a, np.where(np.abs(a[..., :1]) < 0.9, [1.0, 0, 0], [0, 1.0, 0]))
    axis = np.where((s < 1e-9)[..., None], normalize(fallback), axis / np.maximum(s, _EPS)[..., None])
    return axis_angle(axis, np.arctan2(s, c))


def wahba(rest: np.ndarray, observed: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Rotations R (..., 3, 3) minimizing sum_k w_k |R rest_k - observed_k|^2 (SVD solution).

    ``rest`` (..., K, 3) or (K, 3), ``observed`` (..., K, 3), ``weights`` (K,)."""
    b = np.einsum("k,...ki,...kj->...ij", weights, observed, np.broadcast_to(rest, observed.shape))
    u, _, vt = np.linalg.svd(b)
    d = np.sign(np.linalg.det(u @ vt))
    u = u.copy()
    u[..., :, 2] *= d[..., None]
    return u @ vt


def rotation_angle(r: np.ndarray) -> np.ndarray:
    """Angle (radians, 0..pi) of rotation matrices (..., 3, 3)."""
    tr = np.trace(r, axis1=-2, axis2=-1)
    return np.arccos(np.clip((tr - 1.0) * 0.5, -1.0, 1.0))


def clamp_angle(r: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """Rotations (..., 3, 3) whose angle exceeds ``limit`` (broadcast) scaled back to it, same axis."""
    angle = rotation_angle(r)
    over = angle > limit
    if not np.any(over):
        return r
    out = r.copy()
    rv = Rotation.from_matrix(r[over]).as_rotvec()
    lim = np.broadcast_to(limit, angle.shape)[over]
    rv *= (lim / np.maximum(np.linalg.norm(rv, axis=-1), _EPS))[:, None]
    out[over] = Rotation.from_rotvec(rv).as_matrix()
    return out


def matrix_to_quat(r: np.ndarray) -> np.ndarray:
    """(w, x, y, z) quaternions (..., 4) of rotation matrices (..., 3, 3), w >= 0 not enforced."""
    flat = r.reshape(-1, 3, 3)
    q = Rotation.from_matrix(flat).as_quat(scalar_first=True)
    return q.reshape(r.shape[:-2] + (4,))


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of (w, x, y, z) quaternions (..., 4)."""
    flat = np.asarray(q, dtype=np.float64).reshape(-1, 4)
    return Rotation.from_quat(flat, scalar_first=True).as_matrix().reshape(q.shape[:-1] + (3, 3))


def continuous_quats(q: np.ndarray, axis: int = 0) -> np.ndarray:
    """Flip quaternion signs along ``axis`` (time) so consecutive ones have a positive dot product."""
    q = np.moveaxis(np.array(q, dtype=np.float64), axis, 0)
    dots = np.sum(q[1:] * q[:-1], axis=-1)
    flips = np.cumprod(np.where(dots < 0, -1.0, 1.0), axis=0)
    q[1:] *= flips[..., None]
    return np.moveaxis(q, 0, axis)
