"""How deep a movable object is inside the rest of a scene, from MuJoCo's collision detection.

Used where an object is put somewhere without simulating it: the rollout's put-downs (lifted out
of what they went into before MuJoCo takes them) and the planner's search for free room on a
surface. The humanoid's geoms never count (it is kinematic; held objects pass its hand)."""

from __future__ import annotations

import mujoco
import numpy as np

from hsi_sim.scene import format as fmt
from hsi_sim.scene.loader import Scene


_MASKS: dict[int, tuple[mujoco.MjModel, np.ndarray]] = {}  # id(model) -> (model, its humanoid mask)


def humanoid_geoms(model: mujoco.MjModel) -> np.ndarray:
    """Boolean mask (ngeom,) of the humanoid's geoms (bodies named with the humanoid prefix); kept per
    model (a copy is returned)."""
    hit = _MASKS.get(id(model))
    if hit is None or hit[0] is not model:
        names = [model.body(int(b)).name for b in model.geom_bodyid]
        hit = _MASKS[id(model)] = (model, np.array([n.startswith(fmt.HUMANOID_PREFIX) for n in names], dtype=bool))
    return hit[1].copy()


def penetration(scene: Scene, name: str, pose: np.ndarray, object_poses: dict[str, np.ndarray],
                data: mujoco.MjData | None = None) -> float:
    """How deep (m, >= 0) the object ``name`` at ``pose`` (7,) is inside the scene's geoms and the
    other objects at ``object_poses`` (the humanoid ignored): the deepest MuJoCo contact; 0 when it
    touches nothing. ``data``: a scratch MjData of ``scene.model`` to reuse (one is made otherwise)."""
    model = scene.model
    data = scene.make_data() if data is None else data
    for other, q in object_poses.items():
        if other != name:
            data.qpos[scene.object_qpos_index([other])[0]] = q
    data.qpos[scene.object_qpos_index([name])[0]] = pose
    mujoco.mj_kinematics(model, data)  # geom poses, then the contacts (all this needs of mj_forward)
    mujoco.mj_collision(model, data)
    body = scene.object(name).body_id
    mine = model.body_rootid[model.geom_bodyid] == body
    human = humanoid_geoms(model)
    pairs = np.asarray(data.contact.geom[: data.ncon]).reshape(-1, 2)
    dist = np.asarray(data.contact.dist[: data.ncon])
    hit = (mine[pairs[:, 0]] ^ mine[pairs[:, 1]]) & ~human[pairs[:, 0]] & ~human[pairs[:, 1]] & (dist < 0)
    return float(-dist[hit].min()) if hit.any() else 0.0
