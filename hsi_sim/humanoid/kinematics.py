"""Forward kinematics of the humanoid's 28 joints in numpy, vectorized over frames.

Pose = root position (N, 3) + local rotations (N, 22, 3, 3) of the 22 bodies (body 0 = pelvis,
whose local rotation is its world rotation). With rest offsets o_j (world-aligned T-pose):

    R_j = R_parent(j) @ L_j,        p_j = p_parent(j) + R_parent(j) @ o_j

Eye and finger joints (22..27) are fixed points of their parent body. This matches MuJoCo's
``mj_kinematics`` site positions for the MJCF of :mod:`hsi_sim.humanoid.mjcf` (tested).
"""

from __future__ import annotations

import numpy as np

from hsi_sim import skeleton as sk
from hsi_sim.rotations import skew

_PARENTS = np.array(sk.PARENTS)


def _ancestor_mask() -> np.ndarray:
    """(28, 22) mask: body b is a strict ancestor of joint k, so rotating b moves joint k."""
    mask = np.zeros((sk.NUM_JOINTS, sk.NUM_BODY_JOINTS), dtype=bool)
    for k in range(sk.NUM_JOINTS):
        p = sk.PARENTS[k]
        while p >= 0:
            mask[k, p] = True
            p = sk.PARENTS[p]
    return mask


ANCESTORS = _ancestor_mask()


def forward_kinematics(offsets: np.ndarray, root: np.ndarray, local: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World rotations (N, 22, 3, 3) and joint positions (N, 28, 3) of a pose sequence."""
    n = root.shape[0]
    world = np.empty((n, sk.NUM_BODY_JOINTS, 3, 3))
    joints = np.empty((n, sk.NUM_JOINTS, 3))
    world[:, 0] = local[:, 0]
    joints[:, 0] = root
    for j in range(1, sk.NUM_JOINTS):
        p = _PARENTS[j]
        joints[:, j] = joints[:, p] + world[:, p] @ offsets[j]
        if j < sk.NUM_BODY_JOINTS:
            world[:, j] = world[:, p] @ local[:, j]
    return world, joints


def normal_equations(joints: np.ndarray, residual: np.ndarray,
                     weights: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Newton terms J^T W J (N, 69, 69) and J^T W e (N, 69) of the 28 joint positions, W the
    per-joint weights (N, 28) (all 1 when None; every sum below is then weighted by w_k).

    Unknowns: root translation (3), then a small world-frame rotation vector w_b (3) per body b,
    which turns body b's subtree about its origin and moves joint k by w_b x r_kb with
    r_kb = p_k - p_b (k below b). So J_k,b = -[r_kb]x, and with G_ab = sum_k r_ka r_kb^T:
    (J^T J)_ab = tr(G_ab) I - G_ab^T, (J^T J)_t,b = -[sum_k r_kb]x, (J^T J)_tt = 28 I,
    (J^T e)_b = sum_k r_kb x e_k, (J^T e)_t = sum_k e_k. Built from these sums, never from J."""
    n, nb = joints.shape[0], sk.NUM_BODY_JOINTS
    w = np.ones((n, sk.NUM_JOINTS)) if weights is None else np.broadcast_to(np.asarray(weights, np.float64),
                                                                             (n, sk.NUM_JOINTS))
    r = (joints[:, :, None, :] - joints[:, None, :nb, :]) * ANCESTORS[None, :, :, None]  # (N, 28, 22, 3)
    flat = r.reshape(n, sk.NUM_JOINTS, 3 * nb) * np.sqrt(w)[..., None]
    gram = (np.swapaxes(flat, 1, 2) @ flat).reshape(n, nb, 3, nb, 3).transpose(0, 1, 3, 2, 4)  # G_ab
    trace = np.trace(gram, axis1=-2, axis2=-1)
    rot = trace[..., None, None] * np.eye(3) - np.swapaxes(gram, -1, -2)  # (N, 22, 22, 3, 3)
    h = np.empty((n, 3 + 3 * nb, 3 + 3 * nb))
    h[:, 3:, 3:] = rot.transpose(0, 1, 3, 2, 4).reshape(n, 3 * nb, 3 * nb)
    h[:, :3, :3] = w.sum(axis=1)[:, None, None] * np.eye(3)
    cross = -skew((r * w[..., None, None]).sum(axis=1)).transpose(0, 2, 1, 3).reshape(n, 3, 3 * nb)  # (J^T W J)_t,b
    h[:, :3, 3:] = cross
    h[:, 3:, :3] = np.swapaxes(cross, 1, 2)
    e = residual * w[..., None]
    g = np.empty((n, 3 + 3 * nb))
    g[:, :3] = e.sum(axis=1)
    g[:, 3:] = np.cross(r, e[:, :, None, :]).sum(axis=1).reshape(n, 3 * nb)
    return h, g


def position_jacobian(joints: np.ndarray) -> np.ndarray:
    """Jacobian (N, 84, 69) of the 28 joint positions w.r.t. (root translation, 22 world rotations).

    Same unknowns as :func:`normal_equations`; used to check it and for small problems."""
    n = joints.shape[0]
    r = joints[:, :, None, :] - joints[:, None, : sk.NUM_BODY_JOINTS, :]  # (N, 28, 22, 3)
    rot = -skew(r) * ANCESTORS[None, :, :, None, None]  # d p_k / d w_b = -[r]x
    jac = np.empty((n, sk.NUM_JOINTS, 3, 3 + 3 * sk.NUM_BODY_JOINTS))
    jac[..., :3] = np.eye(3)
    jac[..., 3:] = rot.transpose(0, 1, 3, 2, 4).reshape(n, sk.NUM_JOINTS, 3, 3 * sk.NUM_BODY_JOINTS)
    return jac.reshape(n, 3 * sk.NUM_JOINTS, -1)
