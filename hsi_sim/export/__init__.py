"""Export an episode or trajectory to other tools' formats; docs/export.md has the conventions.

One module per format, numpy in and out: :mod:`~hsi_sim.export.bvh` (the 28-joint BVH and a CSV
of object poses), :mod:`~hsi_sim.export.gltf` (the animated room as .glb),
:mod:`~hsi_sim.export.smplx` (SMPL-X-style AMASS npz, and its reader for ``hsi-sim retarget``);
:mod:`~hsi_sim.export.pose` reads a trajectory into the played pose. :func:`export_motion` writes
the files of ``hsi-sim export``; every file is written atomically (temporary file, os.replace).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from hsi_sim.export.pose import PlayedMotion, played_motion

if TYPE_CHECKING:
    from hsi_sim.scene.loader import Scene

FORMATS = ("bvh", "glb", "smplx")

__all__ = ["FORMATS", "PlayedMotion", "export_motion", "played_motion", "scene_qpos"]


def scene_qpos(motion: PlayedMotion) -> tuple[Scene, np.ndarray]:
    """The scene (loaded with the motion's body shape) and its full qpos (T, nq) per frame: the
    file's initial state, the humanoid's qpos and the recorded objects' poses put in."""
    from hsi_sim.humanoid.shape import BodyShape
    from hsi_sim.scene import load_scene

    scene = load_scene(motion.scene, shape=BodyShape(motion.rest))
    qpos = np.repeat(scene.make_data().qpos[None], motion.frames, axis=0)
    qpos[:, scene.qpos_index] = motion.qpos
    if motion.object_names:
        qpos[:, scene.object_qpos_index(motion.object_names)] = motion.object_qpos
    return scene, qpos


def export_motion(motion: PlayedMotion, out: str | os.PathLike, name: str, formats: tuple[str, ...] = FORMATS,
                  units: str = "cm", y_up: bool = False) -> dict[str, Path]:
    """Write ``out/name.bvh`` (+ ``name.objects.csv`` with objects), ``name.glb``, ``name.smplx.npz``
    for the chosen ``formats``; ``units`` (cm | m) and ``y_up`` apply to the BVH and the npz (glTF is
    always metres, y up). Returns the written paths by kind."""
    from hsi_sim.episode.record import atomic_write
    from hsi_sim.export import bvh, gltf, smplx

    out = Path(out)
    written: dict[str, Path] = {}
    m = motion
    if "bvh" in formats:
        written["bvh"] = bvh.write_text(out / f"{name}.bvh", bvh.bvh_text(m.rest, m.root, m.local, m.fps, units, y_up))
        if m.object_names:
            written["objects"] = bvh.write_text(out / f"{name}.objects.csv", bvh.object_poses_csv(
                m.object_names, m.object_qpos, m.fps, units, y_up))
    if "glb" in formats:
        scene, qpos = scene_qpos(m)
        data, _ = gltf.scene_glb(scene.model, qpos, m.fps, gltf.humanoid_joint_sites())
        written["glb"] = out / f"{name}.glb"
        atomic_write(written["glb"], lambda tmp: Path(tmp).write_bytes(data))
    if "smplx" in formats:
        arrays = smplx.to_smplx(m.rest, m.root, m.local, m.joints, m.fps, y_up)
        written["smplx"] = out / f"{name}.smplx.npz"
        atomic_write(written["smplx"], lambda tmp: np.savez_compressed(tmp, **arrays))
    return written
