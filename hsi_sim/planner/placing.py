"""Free room on a place surface: where a put-down can leave an object without it going into anything.

A point p = (x, y) of a place anchor is free for object o when o, as a put-down sets it down (its
resting orientation R_rest from the scene file, or lying on its broadest face where that rest is
tippy: ``scene.rests``), turned by each of ``YAWS``
about z (R = Rz(ψ) R_rest: the carry decides the yaw, not the planner), its lowest point
``CLEAR_M`` above the surface, penetrates neither the scene's geoms (the shelf's sides and back
included) nor the other objects at their poses by more than ``TOUCH_M``
(:func:`hsi_sim.scene.contact.penetration`, MuJoCo's contacts).

The candidates are a 5 cm lattice within 0.7 of the anchor's half extents, plus the surface point
nearest the character ``PLACE_MARGIN_M`` inside where the rollout lets go (``OVER_SURFACE_M`` in
from the edges), tried nearest that point first; points inside that margin before the others."""

from __future__ import annotations

import math

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from hsi_sim.scene import Scene
from hsi_sim.scene.contact import penetration, set_object_poses
from hsi_sim.scene.loader import Anchor
from hsi_sim.scene.rests import box_centre, put_down_rotation, resting_height
from hsi_sim.vocabulary.actions import OVER_SURFACE_M, PLACE_MARGIN_M

YAWS = np.deg2rad([0.0, 45.0, 90.0, 135.0])  # a footprint turned by 180 deg covers the same box
CLEAR_M = 0.002  # m: the object's lowest point this far above the surface
TOUCH_M = 0.004  # m: deeper contacts than this are in the way
LATTICE_M = 0.05


def scene_object_poses(scene: Scene, data: mujoco.MjData | None = None) -> dict[str, np.ndarray]:
    """Each dynamic object's pose (7,) as the scene file places it (world position m, quaternion wxyz)."""
    data = scene.make_data() if data is None else data
    return {o.name: np.concatenate([data.xpos[o.body_id], data.xquat[o.body_id]]) for o in scene.index.dynamic_objects}


def has_room(scene: Scene, name: str, support: str, poses: dict[str, np.ndarray],
             data: mujoco.MjData | None = None) -> bool:
    """Whether some place anchor of ``support`` has a free point for ``name`` (the others at ``poses``,
    ``name``'s own entry its resting pose)."""
    places = [a for a in scene.index.objects[support].anchors if a.kind == "place"]
    return any(free_place_point(scene, a, name, poses[name], poses, a.pos[:2], data) is not None for a in places)


def resting_base(rest_pose: np.ndarray, aabb: np.ndarray) -> float:
    """Height (m) of an object's origin above its lowest point as it rests: pose z - box bottom."""
    return float(rest_pose[2] - aabb[0, 2])


def place_candidates(place: Anchor, toward_xy: np.ndarray) -> np.ndarray:
    """Candidate (x, y) points (N, 2) on ``place``, in the order they are tried (see the module)."""
    c, s = math.cos(place.facing), math.sin(place.facing)
    d = np.asarray(toward_xy, np.float64) - place.pos[:2]
    lim = 0.7 * place.size[:2]
    inner = np.minimum(lim, np.maximum(place.size[:2] - OVER_SURFACE_M - PLACE_MARGIN_M, 0.0))
    gx, gy = (np.linspace(-m, m, max(1, int(2 * m / LATTICE_M) + 1)) for m in lim)
    local = np.stack(np.meshgrid(gx, gy, indexing="ij"), axis=-1).reshape(-1, 2)
    local = np.vstack([np.clip([c * d[0] + s * d[1], -s * d[0] + c * d[1]], -inner, inner)[None], local])
    order = np.argsort(np.linalg.norm(local - local[0], axis=1), kind="stable")
    local = local[order]
    within = np.all(np.abs(local) <= inner + 1e-9, axis=1)
    local = np.concatenate([local[within], local[~within]])
    return place.pos[:2] + local @ np.array([[c, s], [-s, c]])


def free_place_point(scene: Scene, place: Anchor, name: str, rest_pose: np.ndarray,
                     object_poses: dict[str, np.ndarray], toward_xy: np.ndarray,
                     data: mujoco.MjData | None = None) -> np.ndarray | None:
    """Where ``name``'s place point goes on ``place`` (3,): the first free candidate (module
    docstring), z = surface + the object's resting base + ``CLEAR_M``; None when no candidate is
    free. ``rest_pose`` (7,): the object as the scene file has it; ``object_poses``: the others'
    poses. The place point is the origin, or for an object a put-down lays down
    (``scene.rests.put_down_rotation``: a shelf book) its box centre's (x, y) at the origin's height."""
    rest, laid = put_down_rotation(scene, name, rest_pose[3:])
    turns = [Rotation.from_euler("z", a) * rest for a in YAWS]
    if laid:
        base, centre = resting_height(scene, name, rest), box_centre(scene, name)
        offsets = [-r.apply(centre)[:2] for r in turns]  # origin = place point's (x, y) + this
    else:
        base, offsets = resting_base(rest_pose, scene.object(name).aabb), [np.zeros(2)] * len(turns)
    z = float(place.pos[2] + base + CLEAR_M)
    quats = [r.as_quat(scalar_first=True) for r in turns]
    data = scene.make_data() if data is None else data
    set_object_poses(scene, data, {k: v for k, v in object_poses.items() if k != name})  # once: only name moves
    for xy in place_candidates(place, toward_xy):
        if all(penetration(scene, name, np.r_[xy + o, z, q], None, data) <= TOUCH_M for q, o in zip(quats, offsets)):
            return np.array([xy[0], xy[1], z])
    return None
