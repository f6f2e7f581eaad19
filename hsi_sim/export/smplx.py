"""SMPL-X-style motion ``.npz`` (AMASS key names) out of, and back into, the humanoid's pose.

Keys written (T frames; float64; no pickles):

| key | shape | meaning |
|---|---|---|
| ``trans`` | (T, 3) | pelvis joint position, m (see below) |
| ``root_orient`` | (T, 3) | axis-angle (rad) of the pelvis in SMPL-X's body frame |
| ``pose_body`` | (T, 63) | axis-angle of SMPL-X joints 1..21 (left_hip .. right_wrist, SMPL-X order) |
| ``poses`` | (T, 165) | AMASS's full vector: root_orient, pose_body, then 0 for jaw, eyes, hands |
| ``mocap_frame_rate`` | () | frames per second (30) |
| ``joints`` | (T, 28, 3) | the played 28 joints (:mod:`hsi_sim.skeleton` order), m, same axes as ``trans`` |
| ``joint_names`` | (28,) | their names |
| ``rest`` | (28, 3) | the humanoid's rest joints (T-pose, z up, facing +x), m: the body shape |
| ``up_axis`` | () | ``"z"`` (this project's world and AMASS's) or ``"y"`` (``y_up=True``) |
| ``note`` | () | the body-shape note below |

The body shape is this humanoid's (``rest``), not fitted SMPL-X ``betas``, so no ``betas`` key is
written: a SMPL-X body driven by these rotations has SMPL-X's own bone lengths, and ``joints``
are this humanoid's.

Frames. SMPL-X's rest pose faces +z with y up and +x on the body's left; this humanoid's T-pose
faces +x with z up and +y on its left. ``B`` maps SMPL-X body axes to the humanoid's:
B e_x = e_y, B e_y = e_z, B e_z = e_x. Both rest poses have world-aligned body frames, so with
the humanoid's local rotations L_j and world pelvis rotation R_0 (see :mod:`hsi_sim.export.pose`):

    pose_body_j = log(B^T L_j B),    root_orient = log(W R_0 B),    trans = W p_pelvis

where W is the identity for z up and :data:`hsi_sim.export.pose.Y_UP` for y up. SMPL-X's
forward kinematics rotates about its pelvis joint, so ``trans`` here is the pelvis position;
for a SMPL-X body whose rest pelvis joint is J_0, AMASS's trans is ``trans - J_0``.
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from hsi_sim import skeleton as sk
from hsi_sim.errors import UserError
from hsi_sim.export.pose import up_basis

#: SMPL-X body axes -> the humanoid's: left -> +y, up -> +z, forward -> +x
B = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
NOTE = ("SMPL-X-style motion of the hsi-sim humanoid: pose_body / root_orient are SMPL-X joint rotations, "
        "but the body shape is this humanoid's (key rest), not fitted SMPL-X betas; trans is the pelvis position")
BODY = sk.NUM_BODY_JOINTS - 1  # 21 SMPL-X body joints after the pelvis
POSES = 165  # AMASS SMPL-X: 55 joints x 3


def to_smplx(rest: np.ndarray, root: np.ndarray, local: np.ndarray, joints: np.ndarray, fps: float = 30.0,
             y_up: bool = False) -> dict[str, np.ndarray]:
    """Arrays of the SMPL-X-style file from the pose: ``rest`` (28, 3) m, ``root`` (T, 3) m,
    ``local`` (T, 22, 3, 3), ``joints`` (T, 28, 3) m (z up)."""
    w = up_basis(y_up)
    n = root.shape[0]
    root_orient = Rotation.from_matrix(w @ local[:, 0] @ B).as_rotvec()
    body = Rotation.from_matrix((B.T @ local[:, 1:] @ B).reshape(-1, 3, 3)).as_rotvec().reshape(n, BODY * 3)
    poses = np.zeros((n, POSES))
    poses[:, :3], poses[:, 3: 3 + BODY * 3] = root_orient, body
    return {"trans": root @ w.T, "root_orient": root_orient, "pose_body": body, "poses": poses,
            "mocap_frame_rate": np.float64(fps), "joints": np.asarray(joints, dtype=np.float64) @ w.T,
            "joint_names": np.array(sk.NAMES), "rest": np.asarray(rest, dtype=np.float64),
            "up_axis": np.array("y" if y_up else "z"), "note": np.array(NOTE)}


def from_smplx(data: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, float]:
    """Inverse of :func:`to_smplx`: pelvis positions (T, 3) m and local rotations (T, 22, 3, 3) in
    this project's z-up world, and the frame rate. Reads ``up_axis`` (``"z"`` when absent, as AMASS)."""
    w = up_basis(str(data.get("up_axis", "z")) == "y")
    trans, orient, body = (np.asarray(data[k], dtype=np.float64) for k in ("trans", "root_orient", "pose_body"))
    n = trans.shape[0]
    local = np.empty((n, sk.NUM_BODY_JOINTS, 3, 3))
    local[:, 0] = w.T @ Rotation.from_rotvec(orient).as_matrix() @ B.T
    local[:, 1:] = B @ Rotation.from_rotvec(body.reshape(-1, 3)).as_matrix().reshape(n, BODY, 3, 3) @ B.T
    return trans @ w, local, float(data.get("mocap_frame_rate", 30.0))


def unit_joints(data: dict[str, np.ndarray]) -> np.ndarray | None:
    """The file's ``joints`` (T, 28, 3) back in the z-up world, or None when it has none."""
    if "joints" not in data:
        return None
    return np.asarray(data["joints"], dtype=np.float64) @ up_basis(str(data.get("up_axis", "z")) == "y")


def load_smplx(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read and check a SMPL-X-style ``.npz``; a one-line UserError names what is wrong and the fix."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, AttributeError) as exc:
        raise UserError(f"{path} is not a readable .npz without pickles ({' '.join(str(exc).split())}); "
                        f"write it with `hsi-sim export --format smplx`") from None
    missing = [k for k in ("trans", "root_orient", "pose_body") if k not in data]
    if missing:
        raise UserError(f"{path} lacks {', '.join(missing)}; a SMPL-X-style motion needs trans (T, 3), "
                        f"root_orient (T, 3) and pose_body (T, 63)")
    n = data["trans"].shape[0] if data["trans"].ndim == 2 else -1
    want = {"trans": (n, 3), "root_orient": (n, 3), "pose_body": (n, BODY * 3)}
    for k, shape in want.items():
        a = data[k]
        if a.shape != shape or n < 1 or not np.issubdtype(a.dtype, np.number):
            raise UserError(f"{k} in {path} must be numeric with shape (T, {shape[1]}), T >= 1 frames (the same T in "
                            f"trans, root_orient and pose_body), "
                            f"got {a.dtype} {a.shape}")
        if not np.all(np.isfinite(a)):
            raise UserError(f"{k} in {path} has NaN or infinite values; clean or drop those frames")
    up = str(data.get("up_axis", "z"))
    if up not in ("z", "y"):
        raise UserError(f"up_axis in {path} must be 'z' or 'y', got {up!r}")
    fps = np.asarray(data.get("mocap_frame_rate", 30.0))
    if fps.size != 1 or not np.issubdtype(fps.dtype, np.number) or not float(fps) > 0:
        raise UserError(f"mocap_frame_rate in {path} must be one positive number, got {fps!r}")
    for k, shape, fix in (("rest", (sk.NUM_JOINTS, 3), "drop it to use the default humanoid"),
                          ("joints", (n, sk.NUM_JOINTS, 3), "drop it to compare against nothing")):
        a = data.get(k)
        if a is not None and (a.shape != shape or not np.issubdtype(a.dtype, np.number) or not np.all(np.isfinite(a))):
            raise UserError(f"{k} in {path} must be finite numbers with shape {shape}, got {a.dtype} {a.shape}; {fix}")
    return data


def resample_pose(root: np.ndarray, local: np.ndarray, src_fps: float, dst_fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Pose at ``dst_fps``: positions linearly, rotations by slerp, over the same time span."""
    from hsi_sim.mocap.bvh import resample

    if src_fps == dst_fps or len(root) < 2:
        return root, local
    out_root = resample(root, src_fps, dst_fps)
    t_src = np.arange(len(root)) / src_fps
    t_dst = np.minimum(np.arange(len(out_root)) / dst_fps, t_src[-1])
    out = np.stack([Slerp(t_src, Rotation.from_matrix(local[:, j]))(t_dst).as_matrix()
                    for j in range(local.shape[1])], axis=1)
    return out_root, out
