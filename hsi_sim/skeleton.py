"""The 28-joint skeleton shared by data, model, humanoid and checks.

Layout (DESIGN.md): the 22 SMPL-X body joints followed by the two eyes and the index1 / ring1
base joints of each hand. World convention: z up, metres, a character at zero heading faces +x
(its left is +y).

Heading (one definition, everywhere): the yaw of the horizontal part of (left hip - right hip)
rotated by -90 degrees about z, i.e. ``heading = atan2(-d_x, d_y)`` for ``d = lhip - rhip``.

Canonical frame of a window: origin at the first frame's pelvis projected to the floor
(x, y, 0), rotated by -heading about z; heights stay absolute (floor at z = 0).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from hsi_sim.rotations import wahba

NAMES: tuple[str, ...] = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2",
    "left_ankle", "right_ankle", "spine3", "left_foot", "right_foot", "neck", "left_collar",
    "right_collar", "head", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
    "left_wrist", "right_wrist", "left_eye", "right_eye", "left_index1", "left_ring1",
    "right_index1", "right_ring1",
)
NUM_JOINTS = len(NAMES)  # 28
NUM_BODY_JOINTS = 22  # joints 0..21 carry a rigid body in the humanoid; 22..27 are fixed sites

#: parent joint index of each joint, -1 for the root (pelvis)
PARENTS: tuple[int, ...] = (
    -1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19,
    15, 15, 20, 20, 21, 21,
)
#: index of each joint in the SMPL-X joint array (55 joints + extras)
SMPLX_INDEX: tuple[int, ...] = tuple(range(22)) + (23, 24, 25, 34, 40, 49)

INDEX: dict[str, int] = {n: i for i, n in enumerate(NAMES)}
PELVIS = INDEX["pelvis"]
LEFT_HIP, RIGHT_HIP = INDEX["left_hip"], INDEX["right_hip"]
FEET: tuple[int, ...] = tuple(INDEX[n] for n in ("left_ankle", "right_ankle", "left_foot", "right_foot"))
ANKLES: tuple[int, ...] = (INDEX["left_ankle"], INDEX["right_ankle"])
TOES: tuple[int, ...] = (INDEX["left_foot"], INDEX["right_foot"])
HANDS: tuple[int, ...] = (INDEX["left_wrist"], INDEX["right_wrist"])
INDEX_FINGERS: tuple[int, ...] = (INDEX["left_index1"], INDEX["right_index1"])
RING_FINGERS: tuple[int, ...] = (INDEX["left_ring1"], INDEX["right_ring1"])
EYES: tuple[int, ...] = (INDEX["left_eye"], INDEX["right_eye"])

#: joint index of the mirror image of each joint (left <-> right)
MIRROR: tuple[int, ...] = tuple(
    INDEX[n.replace("left_", "@").replace("right_", "left_").replace("@", "right_")] for n in NAMES
)


def children(j: int) -> tuple[int, ...]:
    """Joints whose parent is ``j``."""
    return tuple(i for i, p in enumerate(PARENTS) if p == j)


def check_joints(joints: np.ndarray, name: str = "joints") -> np.ndarray:
    """Return ``joints`` as float64 with shape (..., 28, 3), or raise ValueError naming the fault."""
    arr = np.asarray(joints, dtype=np.float64)
    if arr.ndim < 2 or arr.shape[-2:] != (NUM_JOINTS, 3):
        raise ValueError(f"{name} must have shape (..., {NUM_JOINTS}, 3), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.count_nonzero(~np.isfinite(arr).all(axis=-1)))
        raise ValueError(f"{name} contain {bad} NaN or infinite joint positions; clean or drop those frames")
    return arr


def heading(joints: np.ndarray) -> np.ndarray:
    """Heading angle (radians, in (-pi, pi]) of poses (..., 28, 3): yaw of (lhip - rhip) rotated -90 deg."""
    j = np.asarray(joints, dtype=np.float64)
    d = j[..., LEFT_HIP, :] - j[..., RIGHT_HIP, :]
    return np.arctan2(-d[..., 0], d[..., 1])


def yaw_matrix(angle: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) about +z by ``angle`` radians."""
    a = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    out[..., 0, 0], out[..., 0, 1] = c, -s
    out[..., 1, 0], out[..., 1, 1] = s, c
    out[..., 2, 2] = 1.0
    return out


def canonical_transform(window: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Origin (..., 3) and heading (...) of windows (..., T, 28, 3) from their first frame.

    The origin is the first frame's pelvis with z set to 0 (the floor)."""
    w = check_joints(window, "window")
    if w.ndim < 3:
        raise ValueError(f"window must have shape (..., T, 28, 3), got {w.shape}")
    first = w[..., 0, :, :]
    origin = first[..., PELVIS, :].copy()
    origin[..., 2] = 0.0
    return origin, heading(first)


def to_frame(points: np.ndarray, origin: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Express world points (..., T, K, 3) in the frame at ``origin`` (..., 3) rotated by ``yaw`` (...)."""
    rot_inv = yaw_matrix(-np.asarray(yaw))  # (..., 3, 3)
    local = np.asarray(points) - origin[..., None, None, :]
    return np.einsum("...ij,...tkj->...tki", rot_inv, local)


def from_frame(points: np.ndarray, origin: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Inverse of :func:`to_frame`: frame points (..., T, K, 3) back to world coordinates."""
    rot = yaw_matrix(np.asarray(yaw))
    return np.einsum("...ij,...tkj->...tki", rot, np.asarray(points)) + origin[..., None, None, :]


def canonicalize(window: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Canonicalize windows (..., T, 28, 3).

    Returns ``(canonical, origin, heading)``: in ``canonical`` the first frame's pelvis is at
    (0, 0, h) with its original height h and its heading is 0."""
    origin, yaw = canonical_transform(window)
    return to_frame(np.asarray(window, dtype=np.float64), origin, yaw), origin, yaw


def uncanonicalize(canonical: np.ndarray, origin: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Map canonical windows (..., T, 28, 3) back to the world given the ``origin`` and ``heading``."""
    return from_frame(canonical, origin, yaw)


#: the bones: (child, parent) joint pairs, children in PARENTS order (a parent before its children)
BONES: tuple[tuple[int, int], ...] = tuple((j, p) for j, p in enumerate(PARENTS) if p >= 0)
#: the rigid groups: a joint with several child joints, and those children — one rigid body in the
#: humanoid (pelvis: hips and spine1; spine3: neck and collars; head: eyes; wrists: index and ring knuckles)
RIGID_GROUPS: tuple[tuple[int, tuple[int, ...]], ...] = tuple(
    (b, children(b)) for b in range(NUM_JOINTS) if len(children(b)) >= 2)
#: the skeleton's distance constraints: the bones, then each rigid group's sibling pairs (which, with the
#: bones to their parent, fix the group's shape)
EDGES: tuple[tuple[int, int], ...] = BONES + tuple(
    (a, c) for _, kids in RIGID_GROUPS for i, a in enumerate(kids) for c in kids[i + 1:])
#: how freely :func:`fit_skeleton` moves each joint (inverse mass): the pelvis, the feet and the
#: hands (wrist and knuckles) move least, so contacts stay where they were; elbows, knees, spine move most
FIT_MOBILITY: tuple[float, ...] = tuple(
    0.1 if n in ("pelvis", "left_ankle", "right_ankle", "left_foot", "right_foot", "left_wrist", "right_wrist",
                 "left_index1", "left_ring1", "right_index1", "right_ring1") else 1.0 for n in NAMES)
_BONE_KIDS, _BONE_PARENTS = (np.array(x) for x in zip(*BONES))
_EDGE_A, _EDGE_B = (np.array(x) for x in zip(*EDGES))


def _share_matrix() -> np.ndarray:
    """(28, len(EDGES)): joint j's shift from edge e's length error (Jacobi rounds of :func:`fit_skeleton`):
    the two joints move along the edge against the error in proportion to FIT_MOBILITY, averaged over the
    joint's edges."""
    w = np.asarray(FIT_MOBILITY)
    m = np.zeros((NUM_JOINTS, len(EDGES)))
    for e, (a, b) in enumerate(EDGES):
        m[a, e] -= w[a] / (w[a] + w[b])
        m[b, e] += w[b] / (w[a] + w[b])
    return m / np.maximum((m != 0).sum(axis=1, keepdims=True), 1)


_SHARE = _share_matrix()


def bone_lengths(joints: np.ndarray) -> np.ndarray:
    """Length (m) of each bone of BONES in poses (..., 28, 3): (..., 27)."""
    j = np.asarray(joints, dtype=np.float64)
    return np.linalg.norm(j[..., _BONE_KIDS, :] - j[..., _BONE_PARENTS, :], axis=-1)


def edge_lengths(joints: np.ndarray) -> np.ndarray:
    """Length (m) of each edge of EDGES (the bones, then the rigid groups' sibling pairs) in poses
    (..., 28, 3): (..., len(EDGES))."""
    j = np.asarray(joints, dtype=np.float64)
    return np.linalg.norm(j[..., _EDGE_A, :] - j[..., _EDGE_B, :], axis=-1)


def fit_skeleton(joints: np.ndarray, rest: np.ndarray, iterations: int = 12,
                 keep_feet_height: bool = True) -> np.ndarray:
    """Poses (..., 28, 3) moved onto the skeleton of the pose ``rest`` (28, 3), moving each joint little:
    every bone at its length in ``rest`` and every rigid group (RIGID_GROUPS) in its shape there.

    ``iterations`` rounds of position-based constraint projection over EDGES (every edge at once, Jacobi:
    an edge of length n that should be L moves its two joints along it by (n - L), shared in proportion
    to FIT_MOBILITY, each joint's shifts averaged over its edges), then one exact pass from the pelvis
    outwards (little is left to move after the rounds): a single child along its bone's direction at the
    bone's length; a rigid group's children at the rest offsets turned by the rotation that best maps
    them onto the group's current offsets (``rotations.wahba``). With ``keep_feet_height`` each pose is then shifted
    vertically so that its lowest foot joint (ankles, toes) is as high as before: legs that come out
    short would otherwise be lengthened into the floor. A pose already of this skeleton is returned
    unchanged."""
    out = np.array(joints, dtype=np.float64)
    rest = np.asarray(rest, dtype=np.float64)
    target = edge_lengths(rest)
    for _ in range(iterations):
        d = out[..., _EDGE_A, :] - out[..., _EDGE_B, :]
        n = np.linalg.norm(d, axis=-1, keepdims=True)
        corr = (n - target[:, None]) / np.maximum(n, 1e-9) * d
        out += np.matmul(_SHARE, corr)  # each joint: its edges' shifts, averaged
    offsets = out[..., _BONE_KIDS, :] - out[..., _BONE_PARENTS, :]  # the directions the exact pass keeps
    turns = {b: wahba(rest[list(kids)] - rest[b], out[..., list(kids), :] - out[..., b, None, :], np.ones(len(kids)))
             for b, kids in RIGID_GROUPS}  # each group's rotation from rest, before the pass moves its parent
    lengths = bone_lengths(rest)
    for k, (j, p) in enumerate(BONES):  # outwards from the pelvis
        if p in turns:
            out[..., j, :] = out[..., p, :] + np.einsum("...ij,j->...i", turns[p], rest[j] - rest[p])
        else:
            d = offsets[..., k, :]
            out[..., j, :] = out[..., p, :] + lengths[k] * d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True),
                                                                             1e-9)
    if keep_feet_height:
        feet = list(FEET)
        lowest = np.asarray(joints, np.float64)[..., feet, 2].min(axis=-1) - out[..., feet, 2].min(axis=-1)
        out[..., 2] += lowest[..., None]
    return out


def blend_poses(a: np.ndarray, b: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Poses between ``a`` and ``b`` (..., 28, 3) at weights ``w`` (..., 1, 1) in [0, 1]: the pelvis
    moves on the straight line, each bone turns from its direction in ``a`` to that in ``b`` (the
    normalized blend of the two) and its length blends linearly, and each rigid group (RIGID_GROUPS)
    turns as one: its offsets are the blend of a's and of b's turned back by the group's rotation R from
    a to b, turned by R^w. Built outwards from the pelvis. Unlike blending joint positions, a bone that
    turns keeps its length (a 30° turn would shorten a 0.25 m forearm by 9 mm halfway), and a hand
    keeps its shape. Several weights per pair (``a``, ``b`` (N, 1, 28, 3), ``w`` (1, S, 1, 1)) fit each
    group's rotation once per pair."""
    pair = np.broadcast_shapes(np.shape(a), np.shape(b))
    a, b = np.broadcast_to(np.asarray(a, np.float64), pair), np.broadcast_to(np.asarray(b, np.float64), pair)
    w = np.asarray(w, np.float64)
    out = (1 - w) * a + w * b
    kids, parents = _BONE_KIDS, _BONE_PARENTS
    da, db = a[..., kids, :] - a[..., parents, :], b[..., kids, :] - b[..., parents, :]
    la, lb = np.linalg.norm(da, axis=-1, keepdims=True), np.linalg.norm(db, axis=-1, keepdims=True)
    d = (1 - w) * da / np.maximum(la, 1e-9) + w * db / np.maximum(lb, 1e-9)
    bone = ((1 - w) * la + w * lb) * d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-9)
    groups = {}
    for p, group in RIGID_GROUPS:  # each pair's rotation once, however many weights share it
        ga, gb = a[..., group, :] - a[..., p, None, :], b[..., group, :] - b[..., p, None, :]
        rot = wahba(ga, gb, np.ones(len(group)))
        log = Rotation.from_matrix(rot.reshape(-1, 3, 3)).as_rotvec().reshape(rot.shape[:-1])
        turn = log * w[..., 0]  # (..., 3)
        part = Rotation.from_rotvec(turn.reshape(-1, 3)).as_matrix().reshape(turn.shape + (3,))
        mixed = (1 - w) * ga + w * np.einsum("...ji,...kj->...ki", rot, gb)  # b's offsets turned back onto a
        groups.update({j: off for j, off in zip(group, np.moveaxis(np.einsum("...ij,...kj->...ki", part, mixed), -2, 0))})
    for k, (j, p) in enumerate(BONES):  # outwards from the pelvis
        out[..., j, :] = out[..., p, :] + (groups[j] if j in groups else bone[..., k, :])
    return out
