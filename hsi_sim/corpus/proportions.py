"""One body for all corpus motion: clips replayed on the default humanoid's proportions.

A clip's joints (N, 28, 3) (any performer, metres, z up) are fitted by the humanoid rebuilt to the
clip's own bone lengths (:func:`hsi_sim.humanoid.retarget.retarget` with the scale fit). The
fitted local rotations L (N, 22, 3, 3) are then replayed on ``BodyShape.default()`` by forward
kinematics, with the root (pelvis) trajectory scaled by the ratio of leg lengths

    k = (|hip - knee| + |knee - ankle|)_default / (|hip - knee| + |knee - ankle|)_clip,

so step length and pelvis height scale with the leg and the feet keep their stride.

Foot calibration: a performer's toe marker need not sit where the humanoid's toe joint does, so a
flat foot of the clip may come out pitched on the default foot (heel up). Per side, over the
clip's flat-foot frames (toe and ankle both within 1 cm of their low heights, toe slower than
0.1 m/s) the ankle's local rotation gets one constant correction C, the smallest rotation taking
the rest foot bone o (ankle -> toe) to the mean over those frames of R_ankle^T g, with g the world
direction of the observed foot bone re-pitched to the rest pitch: stance feet then lie as in the
humanoid's rest pose (ankle about 0.08 m up).

Floor: the clip is shifted in z so the lowest foot joint (ankles, toe bases) over the clip, taken
as the 5th percentile over frames of the per-frame minimum (robust to single-frame glitches), sits
at the default humanoid's rest toe height (0.022 m).
"""

from __future__ import annotations

import numpy as np

from hsi_sim import skeleton as sk
from hsi_sim.humanoid.kinematics import forward_kinematics
from hsi_sim.humanoid.retarget import retarget
from hsi_sim.humanoid.shape import BodyShape
from hsi_sim.rotations import normalize, rotation_between

#: percentile over frames of the lowest foot joint that is put at the rest toe height
FLOOR_PERCENTILE = 5.0
#: flat-foot frames: toe and ankle within this height (m) of their low heights, toe slower than this (m/s)
FLAT_MARGIN, FLAT_SPEED = 0.01, 0.1
_LEG = (sk.INDEX["left_knee"], sk.INDEX["left_ankle"], sk.INDEX["right_knee"], sk.INDEX["right_ankle"])


def leg_length(shape: BodyShape) -> float:
    """Mean of the left and right hip-knee + knee-ankle lengths of ``shape`` (m)."""
    return float(shape.bone_lengths()[list(_LEG)].sum() / 2.0)


def _flat_foot_correction(shape: BodyShape, rot: np.ndarray, ankle: np.ndarray, toe: np.ndarray,
                          fps: float = 30.0) -> np.ndarray:
    """Constant local correction (3, 3) of an ankle body with world rotations ``rot`` (N, 3, 3) and
    joint paths ``ankle``, ``toe`` (N, 3): see the module docstring; identity without flat frames."""
    bone = shape.offsets[sk.INDEX["left_foot"]]
    rest_pitch = np.arctan2(-bone[2], np.hypot(bone[0], bone[1]))
    speed = np.linalg.norm(np.gradient(toe[:, :2], axis=0), axis=1) * fps
    flat = ((toe[:, 2] < np.percentile(toe[:, 2], 20.0) + FLAT_MARGIN)
            & (ankle[:, 2] < np.percentile(ankle[:, 2], 20.0) + FLAT_MARGIN) & (speed < FLAT_SPEED))
    if flat.sum() < 5:
        return np.eye(3)
    along = normalize((toe - ankle)[flat, :2])
    target = np.concatenate([np.cos(rest_pitch) * along, -np.sin(rest_pitch) * np.ones((len(along), 1))], axis=1)
    local = normalize(np.einsum("nji,nj->ni", rot[flat], target).mean(axis=0))
    return rotation_between(normalize(bone), local)


def normalized_pose(joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Root positions (N, 3) and local rotations (N, 22, 3, 3) of a clip on the default humanoid.

    ``forward_kinematics(BodyShape.default().offsets, root, local)`` gives the normalized joints;
    see the module docstring for the scaling and the floor."""
    joints = sk.check_joints(joints).reshape(-1, sk.NUM_JOINTS, 3)
    fit = retarget(joints, fit_scale=True)
    root, local = fit.humanoid.qpos_to_pose(fit.qpos)
    default = BodyShape.default()
    root = root * (leg_length(default) / leg_length(fit.humanoid.shape))
    world, out = forward_kinematics(default.offsets, root, local)
    for ankle, toe in zip(sk.ANKLES, sk.TOES):
        correction = _flat_foot_correction(default, world[:, ankle], out[:, ankle], out[:, toe])
        local[:, ankle] = local[:, ankle] @ correction
    _, out = forward_kinematics(default.offsets, root, local)
    lowest = np.percentile(out[:, list(sk.FEET), 2].min(axis=1), FLOOR_PERCENTILE)
    root[:, 2] += default.rest[list(sk.TOES), 2].mean() - lowest
    return root, local


def normalize_clip(joints: np.ndarray) -> np.ndarray:
    """Joints (N, 28, 3) of a clip mapped onto the default humanoid's proportions, feet on the floor."""
    root, local = normalized_pose(joints)
    return forward_kinematics(BodyShape.default().offsets, root, local)[1]
