"""BVH of the played humanoid: the 28-joint hierarchy of :mod:`hsi_sim.skeleton`, one frame per pose.

Hierarchy: the root ``pelvis`` (OFFSET 0 0 0; its position channels hold the pelvis position,
so no reader has to decide whether position channels add to the root offset or replace it),
then every joint under its parent in :data:`hsi_sim.skeleton.PARENTS` with OFFSET = the rest
bone ``rest[j] - rest[parent]`` of the episode's body shape. The six fixed points (eyes, index1 /
ring1) are joints whose rotation channels stay 0, so all 28 joints are in the file; leaves end in
a 5 cm End Site along their bone.

Motion: ``Frame Time`` = 1 / fps (30 fps: 0.0333333). Each joint's channels are
``Zrotation Yrotation Xrotation`` in degrees, meaning ``L = Rz(a) @ Ry(b) @ Rx(c)`` (intrinsic, the
listed order), and FK is ``R_j = R_parent @ L_j``, ``p_j = p_parent + R_parent @ OFFSET_j``: since
the humanoid's body frames are world-aligned in its T-pose, L_j is exactly the humanoid's local
rotation, and the T-pose is all zeros. Each Euler channel is unwrapped over time (adding 360
degrees to one angle leaves the rotation as it is), so curves do not jump by 360.

Units and axes: centimetres (``units="cm"``, the usual BVH unit) or metres (``units="m"``); axes
z up, a character at heading 0 facing +x, as in this project (``y_up=True``: the basis change
(x, y, z) -> (x, z, -y), for tools that expect y up). BVH has no comment syntax (a comment line
fails in Blender's importer or in :mod:`hsi_sim.mocap.bvh`, wherever it goes; docs/export.md), so
the units and axes are stated in the side file of object poses, in ``hsi-sim export``'s output and
in docs/export.md.

Held objects: a side file ``NAME.objects.csv`` with one row per frame and object (position in
the same units and axes, quaternion w x y z), see :func:`object_poses_csv`.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from hsi_sim import skeleton as sk
from hsi_sim.export.pose import up_basis

UNITS = {"cm": 100.0, "m": 1.0}
ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation")
ROT_CHANNELS = ("Zrotation", "Yrotation", "Xrotation")
END_SITE_M = 0.05


def _scale(units: str) -> float:
    if units not in UNITS:
        raise ValueError(f"BVH units must be one of {', '.join(UNITS)}, got {units!r}")
    return UNITS[units]


def file_order() -> list[int]:
    """Joint indices in the order the hierarchy lists them (depth first), the order of the channels."""
    order: list[int] = []

    def visit(j: int) -> None:
        order.append(j)
        for c in sk.children(j):
            visit(c)

    visit(sk.PELVIS)
    return order


def bvh_channels(root: np.ndarray, local: np.ndarray, units: str = "cm", y_up: bool = False) -> np.ndarray:
    """Motion rows (T, 6 + 27 * 3): root position (units), then Z Y X Euler degrees per joint in
    :func:`file_order`. ``root`` (T, 3) m, ``local`` (T, 22, 3, 3); joints 22..27 get zero rotations."""
    basis = up_basis(y_up)
    n = root.shape[0]
    rot = np.tile(np.eye(3), (n, sk.NUM_JOINTS, 1, 1))
    rot[:, : sk.NUM_BODY_JOINTS] = basis @ local @ basis.T
    euler = Rotation.from_matrix(rot.reshape(-1, 3, 3)).as_euler("ZYX", degrees=True).reshape(n, sk.NUM_JOINTS, 3)
    euler = np.rad2deg(np.unwrap(np.deg2rad(euler[:, file_order()]), axis=0))
    pos = root @ basis.T * _scale(units)
    return np.concatenate([pos, euler.reshape(n, -1)], axis=1)


def _hierarchy(rest: np.ndarray, units: str, y_up: bool) -> str:
    basis, scale = up_basis(y_up), _scale(units)
    offsets = np.zeros((sk.NUM_JOINTS, 3))
    parents = np.array(sk.PARENTS[1:])
    offsets[1:] = (rest[1:] - rest[parents]) @ basis.T * scale
    out = io.StringIO()

    def fmt(v: np.ndarray) -> str:
        return " ".join(f"{x:.6f}" for x in v)

    def write(j: int, depth: int) -> None:
        pad = "  " * depth
        kind = "ROOT" if j == sk.PELVIS else "JOINT"
        chans = ROOT_CHANNELS if j == sk.PELVIS else ROT_CHANNELS
        out.write(f"{pad}{kind} {sk.NAMES[j]}\n{pad}{{\n{pad}  OFFSET {fmt(offsets[j])}\n"
                  f"{pad}  CHANNELS {len(chans)} {' '.join(chans)}\n")
        kids = sk.children(j)
        for c in kids:
            write(c, depth + 1)
        if not kids:
            bone = offsets[j] / max(np.linalg.norm(offsets[j]), 1e-9)
            out.write(f"{pad}  End Site\n{pad}  {{\n{pad}    OFFSET {fmt(bone * END_SITE_M * scale)}\n{pad}  }}\n")
        out.write(f"{pad}}}\n")

    out.write("HIERARCHY\n")
    write(sk.PELVIS, 0)
    return out.getvalue()


def bvh_text(rest: np.ndarray, root: np.ndarray, local: np.ndarray, fps: float = 30.0, units: str = "cm",
             y_up: bool = False) -> str:
    """The BVH file of a pose sequence: ``rest`` (28, 3) m, ``root`` (T, 3) m, ``local`` (T, 22, 3, 3)."""
    rows = bvh_channels(root, local, units, y_up)
    body = "\n".join(" ".join(f"{v:.6f}" for v in row) for row in rows)
    return (_hierarchy(np.asarray(rest, dtype=np.float64), units, y_up)
            + f"MOTION\nFrames: {len(rows)}\nFrame Time: {1.0 / fps:.7f}\n{body}\n")


def object_poses_csv(names: tuple[str, ...] | list[str], object_qpos: np.ndarray, fps: float = 30.0,
                     units: str = "cm", y_up: bool = False) -> str:
    """Object poses (T, K, 7) (position m, quaternion w x y z, world) as CSV in the BVH's units and axes.

    Columns: frame, time_s, object, x, y, z, qw, qx, qy, qz; '#' lines first state the convention."""
    basis, scale = up_basis(y_up), _scale(units)
    pos = object_qpos[..., :3] @ basis.T * scale
    quat = Rotation.from_matrix(basis @ Rotation.from_quat(object_qpos[..., 3:].reshape(-1, 4), scalar_first=True)
                                .as_matrix() @ basis.T).as_quat(scalar_first=True).reshape(pos.shape[:-1] + (4,))
    axes = "y up (x, y, z) -> (x, z, -y) from the project's z up" if y_up else "z up, x forward at heading 0"
    out = io.StringIO()
    out.write(f"# object poses of the held / moved objects, same frames as the BVH: units {units}, axes {axes}; "
              f"quaternion w x y z of the object's body frame; frame k at time k / {fps:g} s\n")
    out.write("frame,time_s,object,x,y,z,qw,qx,qy,qz\n")
    for t in range(pos.shape[0]):
        for k, name in enumerate(names):
            vals = ",".join(f"{v:.6f}" for v in (*pos[t, k], *quat[t, k]))
            out.write(f"{t},{t / fps:.6f},{name},{vals}\n")
    return out.getvalue()


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (temporary file in the same folder, then os.replace)."""
    from hsi_sim.episode.record import atomic_write

    path = Path(path)
    atomic_write(path, lambda tmp: Path(tmp).write_text(text))
    return path
