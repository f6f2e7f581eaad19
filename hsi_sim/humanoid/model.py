"""The compiled humanoid: MjModel + shape + the maps between qpos and the 28 joints.

qpos layout (91 values): free root joint (pelvis position xyz, quaternion wxyz), then one ball
joint quaternion per body 1..21. Quaternions are local rotations from the T-pose.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from hsi_sim import skeleton as sk
from hsi_sim.humanoid.kinematics import forward_kinematics
from hsi_sim.humanoid.mjcf import ROOT_JOINT, build_humanoid_spec, joint_limit
from hsi_sim.humanoid.shape import BodyShape
from hsi_sim.rotations import continuous_quats, matrix_to_quat, quat_to_matrix


@dataclass
class Humanoid:
    """A humanoid of a given shape, compiled on its own (no scene) for kinematics and IK."""

    shape: BodyShape = field(default_factory=BodyShape.default)

    def __post_init__(self) -> None:
        self.spec = build_humanoid_spec(self.shape)
        self.model = self.spec.compile()
        m = self.model
        self.site_ids = np.array([m.site(n).id for n in sk.NAMES])
        self.body_ids = np.array([m.body(n).id for n in sk.NAMES[: sk.NUM_BODY_JOINTS]])
        root = m.joint(ROOT_JOINT)
        self.root_qposadr = int(m.jnt_qposadr[root.id])
        #: qpos address of the quaternion of body j (index 0 = the root's quaternion)
        self.quat_adr = np.array([self.root_qposadr + 3] + [
            int(m.jnt_qposadr[m.joint(n).id]) for n in sk.NAMES[1: sk.NUM_BODY_JOINTS]])
        #: cone limit (radians) per body; the root is unlimited
        self.limits = np.array([np.pi] + [joint_limit(n) for n in sk.NAMES[1: sk.NUM_BODY_JOINTS]])

    @property
    def nq(self) -> int:
        return int(self.model.nq)

    def pose_to_qpos(self, root: np.ndarray, local: np.ndarray) -> np.ndarray:
        """qpos (N, nq) from root positions (N, 3) and local rotations (N, 22, 3, 3)."""
        qpos = np.zeros((root.shape[0], self.nq))
        qpos[:, self.root_qposadr: self.root_qposadr + 3] = root
        quats = continuous_quats(matrix_to_quat(local), axis=0)
        for j, adr in enumerate(self.quat_adr):
            qpos[:, adr: adr + 4] = quats[:, j]
        return qpos

    def qpos_to_pose(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Root positions (N, 3) and local rotations (N, 22, 3, 3) from qpos (N, nq)."""
        qpos = np.atleast_2d(qpos)
        root = qpos[:, self.root_qposadr: self.root_qposadr + 3].copy()
        quats = np.stack([qpos[:, a: a + 4] for a in self.quat_adr], axis=1)
        return root, quat_to_matrix(quats)

    def joints_from_qpos(self, qpos: np.ndarray) -> np.ndarray:
        """The 28 joint positions (N, 28, 3) of qpos (N, nq) by numpy forward kinematics."""
        root, local = self.qpos_to_pose(qpos)
        return forward_kinematics(self.shape.offsets, root, local)[1]

    def rest_qpos(self) -> np.ndarray:
        """qpos of the T-pose with the pelvis at its rest position (nq,)."""
        return self.pose_to_qpos(self.shape.rest[None, 0], np.tile(np.eye(3), (1, sk.NUM_BODY_JOINTS, 1, 1)))[0]
