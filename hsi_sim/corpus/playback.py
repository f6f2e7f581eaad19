"""A corpus sequence on the MuJoCo humanoid in its scene: full-scene qpos per frame."""

from __future__ import annotations

import numpy as np

from hsi_sim.corpus.format import Sequence
from hsi_sim.humanoid.retarget import RetargetResult, retarget
from hsi_sim.scene import Scene, load_scene


def sequence_qpos(seq: Sequence, frames: slice = slice(None)) -> tuple[Scene, np.ndarray, RetargetResult]:
    """Fit the humanoid to ``seq.joints[frames]``, load the scene with that body, and return
    (scene, qpos (T, nq) with the humanoid and the sequence's object poses, the fit)."""
    fit = retarget(seq.joints[frames].astype(np.float64))
    scene = load_scene(seq.scene, shape=fit.humanoid.shape)
    qpos = np.repeat(scene.make_data().qpos[None], len(fit.qpos), axis=0)
    qpos[:, scene.qpos_index] = fit.qpos
    if seq.object_names:
        adr = scene.object_qpos_index(seq.object_names)  # (K, 7)
        qpos[:, adr] = seq.object_pose[frames]
    return scene, qpos, fit
