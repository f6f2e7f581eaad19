"""The ways a movable object may come to rest: which of its body axes may point up.

An object's scene-file pose is one rest: its body up axis u = R₀ᵀ ẑ (R₀ its starting rotation).
Some of those rests are tippy: a book standing on its bottom edge on a shelf leans on its
neighbours, and alone on a desk it falls over (measured: released standing on a desk or a bed, shelf
books toppled, and two of three rolled off onto the floor). The tip angle of a rest is the angle
the object must lean before its centre of mass c passes the nearest edge of its base:
θ = atan(d / h), d the shortest distance from c to the footprint's edge (over the body's
axis-aligned box, perpendicular to u) and h the height of c above the base, both m. A rest with
θ < ``TIP_DEG`` is tippy, and the object then also rests (and is put down) on its broadest face:
its thinnest box axis ±a up (put down: +a). Measured: the library's standing shelf books are
4.7–11.1° (up to 12.7° over the sizes ``scene.library.books`` draws), and those at 10–11° still
fell over when put down on a bed; a standing cereal box is 13.3° (laid down too), a bottle 17.5°,
a can 29° (they stand).

An object laid down in another rest than its starting one has its origin off its middle (a shelf
book's origin is the middle of its bottom edge), so where it goes on a surface is given by its
place point (:func:`place_point`): its box centre's (x, y) at its origin's height; for every
other object that is its origin."""

from __future__ import annotations

import weakref

import numpy as np

import mujoco
from scipy.spatial.transform import Rotation

from hsi_sim.scene.loader import Scene


TIP_DEG = 15.0  # deg: a rest that tips over below this lean is not one an object stays in alone


_BOXES: "weakref.WeakKeyDictionary[mujoco.MjModel, dict[int, tuple[np.ndarray, np.ndarray]]]" = \
    weakref.WeakKeyDictionary()


def _corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The 8 corners (8, 3) of the box lo..hi."""
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


def body_box(model: mujoco.MjModel, body: int) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned box (lo (3,), hi (3,)) m in the body's frame covering its geoms' bounding boxes
    (kept per model while it lives)."""
    boxes = _BOXES.setdefault(model, {})
    if body not in boxes:
        geoms = np.flatnonzero(model.geom_bodyid == body)
        local = np.concatenate([_corners(c - h, c + h) for c, h in model.geom_aabb[geoms].reshape(-1, 2, 3)])
        rot = Rotation.from_quat(np.repeat(model.geom_quat[geoms], 8, axis=0), scalar_first=True)
        pts = rot.apply(local) + np.repeat(model.geom_pos[geoms], 8, axis=0)
        boxes[body] = (pts.min(axis=0), pts.max(axis=0))
    lo, hi = boxes[body]
    return lo.copy(), hi.copy()


def tip_angle(model: mujoco.MjModel, body: int, up: np.ndarray) -> float:
    """Tip angle θ (deg) of the body resting with its body-frame unit axis ``up`` (3,) pointing up;
    ``up`` is taken as the nearest box axis."""
    lo, hi = body_box(model, body)
    com = model.body_ipos[body]
    axis = int(np.argmax(np.abs(up)))
    sign = np.sign(up[axis])
    h = (com[axis] - lo[axis]) if sign > 0 else (hi[axis] - com[axis])
    d = min(min(com[i] - lo[i], hi[i] - com[i]) for i in range(3) if i != axis)
    return float(np.degrees(np.arctan2(max(d, 0.0), max(h, 1e-6))))


def up_axes(scene: Scene, name: str, start_quat: np.ndarray) -> np.ndarray:
    """Body-frame unit axes (K, 3) that may point up when ``name`` rests: its starting up axis
    R₀ᵀ ẑ (``start_quat`` wxyz), and when that rest is tippy (θ < ``TIP_DEG``) instead ±a, its
    thinnest box axis (it lies on its broadest face)."""
    body = scene.object(name).body_id
    up = Rotation.from_quat(start_quat, scalar_first=True).inv().apply([0.0, 0.0, 1.0])
    if tip_angle(scene.model, body, up) >= TIP_DEG:
        return up[None]
    lo, hi = body_box(scene.model, body)
    a = np.eye(3)[int(np.argmin(hi - lo))]
    return np.stack([a, -a])


def put_down_rotation(scene: Scene, name: str, start_quat: np.ndarray) -> tuple[Rotation, bool]:
    """(R, laid): the world rotation a put-down sets ``name`` down in (turned about world z as it is
    set down), and whether that is not its starting rest. R = R₀ for a steady start; for a tippy
    one R₀·M, M the shortest turn of its thinnest axis +a onto R₀ᵀ ẑ (it lies on its broadest face)."""
    r0 = Rotation.from_quat(start_quat, scalar_first=True)
    up = r0.inv().apply([0.0, 0.0, 1.0])
    a = up_axes(scene, name, start_quat)[0]
    if np.allclose(a, up):
        return r0, False
    m, _ = Rotation.align_vectors(up[None], a[None])  # m · a = up
    return r0 * m, True


def box_centre(scene: Scene, name: str) -> np.ndarray:
    """Centre (3,) m of the object's body box (:func:`body_box`) in its body frame."""
    lo, hi = body_box(scene.model, scene.object(name).body_id)
    return 0.5 * (lo + hi)


def resting_height(scene: Scene, name: str, rot: Rotation) -> float:
    """Height (m) of the origin above the object's lowest box corner when it is turned by ``rot``."""
    return float(-rot.apply(_corners(*body_box(scene.model, scene.object(name).body_id)))[:, 2].min())


def place_point(pose: np.ndarray, centre: np.ndarray | None) -> np.ndarray:
    """The point (3,) m of an object at ``pose`` (7,) that a put-down brings to its place point (or
    points (T, 3) of poses (T, 7)): its origin, or with ``centre`` (its body-frame box centre, for an
    object laid down) the box centre's (x, y) at the origin's height."""
    pose = np.asarray(pose, np.float64)
    out = pose[..., :3].copy()
    if centre is not None:
        out[..., :2] += Rotation.from_quat(pose[..., 3:], scalar_first=True).apply(centre)[..., :2]
    return out
