"""The played motion of a trajectory as the exporters see it, and the axis change to y up.

A trajectory (``episode.npz`` or a ``hsi-sim check`` file) stores the humanoid's qpos; the pose
is ``root`` (T, 3), the pelvis position in metres, and ``local`` (T, 22, 3, 3), each body's rotation
from the T-pose relative to its parent (body 0: the pelvis's world rotation). Because the
humanoid's body frames are world-aligned in its T-pose, forward kinematics is

    R_j = R_parent(j) @ L_j,        p_j = p_parent(j) + R_parent(j) @ (rest_j - rest_parent(j))

(:mod:`hsi_sim.humanoid.kinematics`), the same recursion as BVH and SMPL-X.

World here: z up, metres, a character at heading 0 faces +x. ``Y_UP`` is the change of basis to
the y-up convention of glTF and many SMPL-X tools, (x, y, z) -> (x, z, -y), a rotation of -90
degrees about x: up stays up, +x stays +x, and the old +y (the character's left at heading 0)
becomes -z. Points map as ``Y_UP @ p``, rotations as ``Y_UP @ R @ Y_UP.T``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hsi_sim.errors import UserError

#: change of basis from z up to y up: (x, y, z) -> (x, z, -y)
Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def up_basis(y_up: bool) -> np.ndarray:
    """The 3x3 change of basis from this project's z-up world to the exported one."""
    return Y_UP if y_up else np.eye(3)


@dataclass(frozen=True)
class PlayedMotion:
    """The played humanoid of a trajectory in this project's world (z up, metres)."""

    scene: str  # library scene name or MJCF path (relative paths resolved from the file's folder)
    rest: np.ndarray  # (28, 3) rest joints of the played body shape
    root: np.ndarray  # (T, 3) pelvis positions
    local: np.ndarray  # (T, 22, 3, 3) local rotations from the T-pose
    joints: np.ndarray  # (T, 28, 3) forward kinematics of (root, local): the played joints
    fps: float
    object_names: tuple[str, ...]
    object_qpos: np.ndarray | None  # (T, K, 7) free-joint poses (position m, quaternion w x y z)
    qpos: np.ndarray  # (T, 91) the humanoid's qpos as stored
    source: Path | None = None

    @property
    def frames(self) -> int:
        return int(self.root.shape[0])


def trajectory_file(path: str | os.PathLike) -> Path:
    """The trajectory ``.npz`` of an episode folder (its ``episode.npz``) or the file itself."""
    p = Path(path)
    if p.is_dir():
        p = p / "episode.npz"
        if not p.is_file():
            raise UserError(f"{path} holds no episode.npz; give an episode folder from `hsi-sim rollout` "
                            f"or a trajectory .npz")
    elif not p.is_file():
        raise UserError(f"{path} not found; give an episode folder or a trajectory .npz")
    return p


def played_motion(path: str | os.PathLike) -> PlayedMotion:
    """Read an episode folder or trajectory ``.npz`` and compute its played pose and joints.

    The body shape is the file's ``rest`` (the default humanoid without it); joints are the numpy
    forward kinematics of the stored qpos (:meth:`hsi_sim.humanoid.model.Humanoid.joints_from_qpos`)."""
    from hsi_sim.checks.trajectory import _scene_ref, load_trajectory
    from hsi_sim.humanoid.model import Humanoid
    from hsi_sim.humanoid.shape import BodyShape
    from hsi_sim.humanoid.kinematics import forward_kinematics

    traj = load_trajectory(trajectory_file(path))
    shape = BodyShape(traj.rest) if traj.rest is not None else BodyShape.default()
    humanoid = Humanoid(shape)
    root, local = humanoid.qpos_to_pose(traj.qpos)
    joints = forward_kinematics(shape.offsets, root, local)[1]
    return PlayedMotion(_scene_ref(traj), shape.rest, root, local, joints, traj.fps, traj.object_names, traj.object_qpos,
                        traj.qpos, traj.source)
