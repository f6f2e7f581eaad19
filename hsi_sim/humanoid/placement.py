"""Where a humanoid's qpos lives inside a composed scene model (attached with a name prefix)."""

from __future__ import annotations

import mujoco
import numpy as np

from hsi_sim.humanoid.model import Humanoid


def scene_qpos_index(scene: mujoco.MjModel, humanoid: Humanoid, prefix: str) -> np.ndarray:
    """Indices (nq_humanoid,) into the scene's qpos of each entry of the humanoid's own qpos."""
    own = humanoid.model
    index = np.empty(own.nq, dtype=np.int64)
    for j in range(own.njnt):
        name = own.joint(j).name
        try:
            sj = scene.joint(prefix + name).id
        except KeyError as exc:
            raise ValueError(f"scene has no joint {prefix + name!r}: was the humanoid attached with prefix {prefix!r}?") from exc
        a, size = own.jnt_qposadr[j], (7 if own.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE else 4)
        index[a: a + size] = np.arange(scene.jnt_qposadr[sj], scene.jnt_qposadr[sj] + size)
    return index
