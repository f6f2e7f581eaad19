"""How deep a movable object is inside the rest of a scene, from MuJoCo's collision detection.

Used where an object is put somewhere without simulating it: the rollout's put-downs (lifted out
of what they went into before MuJoCo takes them) and the planner's search for free room on a
surface. The humanoid's geoms never count (it is kinematic; held objects pass its hand)."""

from __future__ import annotations

import weakref

import mujoco
import numpy as np

from hsi_sim.scene import format as fmt
from hsi_sim.scene.loader import Scene


_MASKS: "weakref.WeakKeyDictionary[mujoco.MjModel, np.ndarray]" = weakref.WeakKeyDictionary()


def humanoid_geoms(model: mujoco.MjModel) -> np.ndarray:
    """Boolean mask (ngeom,) of the humanoid's geoms (bodies named with the humanoid prefix); kept per
    model while it lives (a copy is returned)."""
    mask = _MASKS.get(model)
    if mask is None:
        names = [model.body(int(b)).name for b in model.geom_bodyid]
        mask = _MASKS[model] = np.array([n.startswith(fmt.HUMANOID_PREFIX) for n in names], dtype=bool)
    return mask.copy()


def set_object_poses(scene: Scene, data: mujoco.MjData, poses: dict[str, np.ndarray]) -> None:
    """Put the dynamic objects ``poses`` {name: (7,)} into ``data.qpos``."""
    if poses:
        data.qpos[scene.object_qpos_index(list(poses))] = np.stack([np.asarray(q) for q in poses.values()])


def _contacts(scene: Scene, name: str, pose: np.ndarray, object_poses: dict[str, np.ndarray] | None,
              data: mujoco.MjData | None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(pairs (K, 2), dist (K,), mine (ngeom,), root (ngeom,)) of the penetrating contacts between
    ``name`` at ``pose`` and everything but itself and the humanoid: MuJoCo's collision detection."""
    model = scene.model
    data = scene.make_data() if data is None else data
    if object_poses is not None:
        set_object_poses(scene, data, {k: v for k, v in object_poses.items() if k != name})
    data.qpos[scene.object_qpos_index([name])[0]] = pose
    mujoco.mj_kinematics(model, data)  # geom poses, then the contacts (all this needs of mj_forward)
    mujoco.mj_collision(model, data)
    root = model.body_rootid[model.geom_bodyid]
    mine = root == scene.object(name).body_id
    human = humanoid_geoms(model)
    pairs = np.asarray(data.contact.geom[: data.ncon]).reshape(-1, 2)
    dist = np.asarray(data.contact.dist[: data.ncon])
    hit = (mine[pairs[:, 0]] ^ mine[pairs[:, 1]]) & ~human[pairs[:, 0]] & ~human[pairs[:, 1]] & (dist < 0)
    return pairs[hit], dist[hit], mine, root


def depths(scene: Scene, name: str, pose: np.ndarray, object_poses: dict[str, np.ndarray] | None,
           data: mujoco.MjData | None = None) -> dict[str, float]:
    """How deep (m, > 0) the object ``name`` at ``pose`` (7,) is inside each thing it touches: {the
    touched geom's root body name (the object or furniture; "world" for walls and floor): deepest
    MuJoCo contact}, the humanoid ignored. ``data``: a scratch MjData of ``scene.model`` to reuse (one
    is made otherwise); ``object_poses`` None: the others as ``data`` already has them
    (:func:`set_object_poses`)."""
    pairs, dist, mine, root = _contacts(scene, name, pose, object_poses, data)
    out: dict[str, float] = {}
    for (g0, g1), d in zip(pairs, dist):
        other = scene.model.body(int(root[g1] if mine[g0] else root[g0])).name
        out[other] = max(out.get(other, 0.0), float(-d))
    return out


def penetration(scene: Scene, name: str, pose: np.ndarray, object_poses: dict[str, np.ndarray] | None,
                data: mujoco.MjData | None = None) -> float:
    """How deep (m, >= 0) the object ``name`` at ``pose`` (7,) is inside the scene's geoms and the
    other objects at ``object_poses`` (the humanoid ignored): the deepest contact of :func:`depths`;
    0 when it touches nothing."""
    _, dist, _, _ = _contacts(scene, name, pose, object_poses, data)
    return float(-dist.min()) if len(dist) else 0.0
