"""Poses of the default humanoid, two-bone IK, a small key-pose library and the motion between poses.

A :class:`Pose` is root (pelvis) positions (N, 3) in metres and local rotations (N, 22, 3, 3) of
``BodyShape.default()``; its joints come from ``forward_kinematics``, so everything built here has
the default humanoid's bone lengths exactly.

Motion between poses: per joint quaternion slerp with the minimum-jerk profile
``ease(s) = 10 s^3 - 15 s^4 + 6 s^5`` (zero velocity and acceleration at both ends), and
overlapping action: joint j starts ``DELAY[j]`` frames late (pelvis and spine first, then neck and
collars, shoulders, elbows, wrists) and all joints arrive together, so the torso leads the arm.

Key poses (:class:`KeyPose`) are rotation offsets, rotation vectors in degrees in the parent
body's frame, applied as ``L_j <- exp(w_j) L_j`` to a neutral standing pose via forward
kinematics, plus optional hand goals (index-finger targets, solved by two-bone arm IK) and a
pelvis shift (the legs follow by leg IK later). Frames: the body frame has its origin at the pelvis
projected to the floor, x along the heading, y to the left, z up; a goal may instead be given in a
joint's frame (e.g. the head's, for a phone at the ear).

Idle motion (:func:`breathe`): the spine, collars and neck sway by about a degree at a breathing
rate of 0.2-0.3 Hz, the head drifts slowly by about two degrees, so held poses are not frozen.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import Sequence

import numpy as np

from hsi_sim import skeleton as sk
from hsi_sim.corpus.clip import FPS
from hsi_sim.humanoid.kinematics import forward_kinematics
from hsi_sim.humanoid.model import Humanoid
from hsi_sim.humanoid.retarget import Retargeter
from hsi_sim.humanoid.shape import BodyShape
from hsi_sim.rotations import exp_map, matrix_to_quat, normalize, quat_to_matrix

SHAPE = BodyShape.default()
OFFSETS = SHAPE.offsets
J = sk.INDEX
NB = sk.NUM_BODY_JOINTS
#: (hip, knee, ankle) and (shoulder, elbow, wrist, index1) bodies/joints per side
LEG = {"left": (J["left_hip"], J["left_knee"], J["left_ankle"]),
       "right": (J["right_hip"], J["right_knee"], J["right_ankle"])}
ARM = {"left": (J["left_shoulder"], J["left_elbow"], J["left_wrist"], J["left_index1"]),
       "right": (J["right_shoulder"], J["right_elbow"], J["right_wrist"], J["right_index1"])}
SIDES = ("left", "right")
#: bodies moved by the arm of each side (collar excluded)
ARM_BODIES = {s: ARM[s][:3] for s in SIDES}
#: overlapping action: frames each body starts late in a transition of 0.8 s or more
DELAY = np.zeros(NB)
for _name, _d in (("spine2", 1), ("spine3", 2), ("neck", 3), ("head", 4), ("collar", 3), ("shoulder", 4),
                  ("elbow", 6), ("wrist", 8)):
    for _side in ("", "left_", "right_"):
        if _side + _name in J:
            DELAY[J[_side + _name]] = _d
#: rest direction the knee points to (forward) and the elbow points to (backward)
KNEE_REST_POLE = np.array([1.0, 0.0, 0.0])
ELBOW_REST_POLE = np.array([-1.0, 0.0, 0.0])
#: rest thumb direction of both hands (T-pose, palms down: thumbs forward)
THUMB_REST = np.array([1.0, 0.0, 0.0])
#: height (m) of the ankle joint over the floor when the foot is flat
ANKLE_HEIGHT = float(SHAPE.rest[J["left_ankle"], 2])


@dataclass
class Pose:
    """Root positions (N, 3) m and local rotations (N, 22, 3, 3) of the default humanoid."""

    root: np.ndarray
    local: np.ndarray

    def __len__(self) -> int:
        return len(self.root)

    def fk(self) -> tuple[np.ndarray, np.ndarray]:
        """World rotations (N, 22, 3, 3) and joints (N, 28, 3)."""
        return forward_kinematics(OFFSETS, self.root, self.local)

    def joints(self) -> np.ndarray:
        return self.fk()[1]

    def __getitem__(self, idx) -> "Pose":
        if isinstance(idx, (int, np.integer)):
            idx = slice(int(idx), int(idx) + 1 if idx != -1 else None)
        return Pose(self.root[idx].copy(), self.local[idx].copy())

    def copy(self) -> "Pose":
        return Pose(self.root.copy(), self.local.copy())

    def repeat(self, n: int) -> "Pose":
        """A one-frame pose held for ``n`` frames."""
        return Pose(np.repeat(self.root[:1], n, axis=0), np.repeat(self.local[:1], n, axis=0))

    @staticmethod
    def cat(poses: Sequence["Pose"]) -> "Pose":
        return Pose(np.concatenate([p.root for p in poses]), np.concatenate([p.local for p in poses]))


@lru_cache(maxsize=1)
def _retargeter() -> Retargeter:
    return Retargeter(Humanoid())


def fit_pose(joints: np.ndarray) -> Pose:
    """Pose of joints (N, 28, 3) or (28, 3) on the default humanoid (exact for default-shape joints)."""
    joints = sk.check_joints(joints).reshape(-1, sk.NUM_JOINTS, 3)
    res = _retargeter().solve(joints)
    root, local = res.humanoid.qpos_to_pose(res.qpos)
    return Pose(root, local)


# -- rotations and interpolation ---------------------------------------------------------------

def ease(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk profile 10 s^3 - 15 s^4 + 6 s^5 of s clipped to [0, 1]."""
    s = np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def rot_y(a: float) -> np.ndarray:
    """Rotation (3, 3) about +y by ``a`` radians."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def rotvec_deg(v: Sequence[float]) -> np.ndarray:
    """Rotation matrix (3, 3) of a rotation vector in degrees."""
    return exp_map(np.deg2rad(np.asarray(v, dtype=np.float64)))


def slerp(a: np.ndarray, b: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Rotations (..., 3, 3) along the shortest arc from ``a`` to ``b`` at fractions ``w`` (...)."""
    qa, qb = matrix_to_quat(np.asarray(a)), matrix_to_quat(np.asarray(b))
    w = np.asarray(w, dtype=np.float64)
    dot = np.sum(qa * qb, axis=-1)
    qb = np.where((dot < 0)[..., None], -qb, qb)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    small = theta < 1e-6
    sin = np.where(small, 1.0, np.sin(theta))
    wa = np.where(small, 1.0 - w, np.sin((1.0 - w) * theta) / sin)
    wb = np.where(small, w, np.sin(w * theta) / sin)
    q = wa[..., None] * qa + wb[..., None] * qb
    return quat_to_matrix(q / np.linalg.norm(q, axis=-1, keepdims=True))


def blend(a: Pose, b: Pose, w: np.ndarray) -> Pose:
    """Per-joint slerp from ``a`` to ``b`` (same length N) with weights (N,) or (N, 22); the root
    follows the pelvis weight."""
    w = np.asarray(w, dtype=np.float64)
    w = np.broadcast_to(w[:, None] if w.ndim == 1 else w, (len(a), NB))
    root = a.root + (b.root - a.root) * w[:, :1]
    return Pose(root, slerp(a.local, b.local, w))


def resample(pose: Pose, n: int) -> Pose:
    """Time normalization: ``n`` frames evenly spanning the same interval as ``pose`` (nlerp of
    sign-continuous quaternions between neighbouring frames, linear root)."""
    m = len(pose)
    t = np.linspace(0.0, m - 1.0, n)
    i0 = np.clip(np.floor(t).astype(int), 0, max(m - 2, 0))
    i1 = np.minimum(i0 + 1, m - 1)
    f = (t - i0)[:, None]
    root = pose.root[i0] * (1 - f) + pose.root[i1] * f
    q = matrix_to_quat(pose.local)
    q1 = q[i1] * np.where(np.sum(q[i0] * q[i1], axis=-1, keepdims=True) < 0, -1.0, 1.0)
    qi = q[i0] * (1 - f[..., None]) + q1 * f[..., None]
    return Pose(root, quat_to_matrix(qi / np.linalg.norm(qi, axis=-1, keepdims=True)))


def transition(a: Pose, b: Pose, frames: int) -> Pose:
    """``frames`` frames (the first after ``a``, the last equal to ``b``) from one-frame poses ``a``
    to ``b``; overlapping action: joint j starts DELAY[j] frames late (delays shrink for
    transitions under 0.8 s) and every joint arrives at the last frame."""
    frames = max(int(frames), 1)
    delay = DELAY * min(1.0, frames / (0.8 * FPS))
    f = np.arange(1, frames + 1)[:, None]
    span = max(frames - delay.max(), 1.0)
    w = ease((f - delay[None]) / span)
    return blend(a.repeat(frames), b.repeat(frames), w)


def animate(start: Pose, keys: Sequence[tuple[Pose, int, int]]) -> Pose:
    """Frames from ``start`` (one frame, included) through key poses, each given as
    (pose, transition frames, hold frames)."""
    out, cur = [start[:1]], start[:1]
    for key, frames, hold in keys:
        out.append(transition(cur, key, frames))
        if hold > 0:
            out.append(key.repeat(hold))
        cur = key
    return Pose.cat(out)


def breathe(pose: Pose, rng: np.random.Generator, envelope: np.ndarray | None = None) -> Pose:
    """``pose`` with breathing sway on the spine, collars and neck and a slow head drift (radians
    of about 0.01-0.03), scaled per frame by ``envelope`` (N,) (default: ramps in over 0.5 s from 0,
    so the first frame is unchanged)."""
    n = len(pose)
    t = np.arange(n) / FPS
    if envelope is None:
        envelope = ease(t / 0.5)
    freq, phase = rng.uniform(0.2, 0.3), rng.uniform(0.0, 2.0 * np.pi)
    amp = np.deg2rad(rng.uniform(0.7, 1.2))
    breath = np.sin(2.0 * np.pi * freq * t + phase) * amp * envelope
    drift = np.stack([np.sin(2.0 * np.pi * rng.uniform(0.05, 0.12) * t + rng.uniform(0, 2 * np.pi))
                      for _ in range(2)], axis=1) * np.deg2rad(1.5) * envelope[:, None]
    out = pose.copy()
    # inhale: the chest extends (pitch back about the parent's y axis), collars rise, the neck compensates
    for name, axis, gain in (("spine1", (0, -1, 0), 0.4), ("spine2", (0, -1, 0), 0.4), ("spine3", (0, -1, 0), 0.5),
                             ("neck", (0, 1, 0), 0.8), ("left_collar", (1, 0, 0), -0.8),
                             ("right_collar", (1, 0, 0), 0.8)):
        rv = np.asarray(axis, dtype=np.float64)[None] * (gain * breath)[:, None]
        out.local[:, J[name]] = exp_map(rv) @ out.local[:, J[name]]
    head = np.zeros((n, 3))
    head[:, 1], head[:, 2] = drift[:, 0] * 0.5, drift[:, 1]
    out.local[:, J["head"]] = exp_map(head) @ out.local[:, J["head"]]
    return out


# -- two-bone IK --------------------------------------------------------------------------------

def _frame(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Orthonormal frames (..., 3, 3) with columns a, b made orthogonal to a, a x b."""
    a = normalize(a)
    b = normalize(b - np.sum(a * b, axis=-1, keepdims=True) * a)
    return np.stack([a, b, np.cross(a, b)], axis=-1)


def two_bone(base: np.ndarray, o1: np.ndarray, o2: np.ndarray, target: np.ndarray, pole: np.ndarray,
             rest_pole: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World rotations (N, 3, 3) of the upper and lower bone bodies of a two-bone chain.

    The chain starts at ``base`` (N, 3); the middle joint sits at rest offset ``o1`` in the upper
    body, the end joint at ``o2`` in the lower body. The end reaches ``target`` (N, 3) (or as close
    as the bone lengths allow); the middle joint bends toward ``pole`` (N, 3). With D the clamped
    base-target distance, the law of cosines gives the angle at the base,
    cos a = (l1^2 + D^2 - l2^2) / (2 l1 D); each body's rotation maps its rest (bone, rest_pole)
    frame onto (bone, pole side), so the middle joint works as a hinge."""
    l1, l2 = np.linalg.norm(o1), np.linalg.norm(o2)
    d = target - base
    dist = np.linalg.norm(d, axis=-1)
    u = d / np.maximum(dist, 1e-9)[:, None]
    dist = np.clip(dist, abs(l1 - l2) + 1e-6, (l1 + l2) * (1.0 - 1e-7))
    v = pole - np.sum(pole * u, axis=-1, keepdims=True) * u
    fallback = np.cross(u, np.where(np.abs(u[:, 2:]) < 0.9, [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]))
    v = normalize(np.where((np.linalg.norm(v, axis=-1) < 1e-6)[:, None], fallback, v))
    cos_a = np.clip((l1 * l1 + dist * dist - l2 * l2) / (2.0 * l1 * dist), -1.0, 1.0)
    sin_a = np.sqrt(1.0 - cos_a * cos_a)
    f1 = cos_a[:, None] * u + sin_a[:, None] * v
    g1 = -sin_a[:, None] * u + cos_a[:, None] * v
    f2 = normalize(dist[:, None] * u - l1 * f1)
    rest1 = _frame(o1, rest_pole)
    rest2 = _frame(o2, rest_pole)
    r1 = _frame(f1, g1) @ np.swapaxes(rest1, -1, -2)
    r2 = _frame(f2, v) @ np.swapaxes(rest2, -1, -2)
    return r1, r2


def solve_leg(pose: Pose, side: str, ankle: np.ndarray, foot: np.ndarray, pole: np.ndarray) -> None:
    """Put the ``side`` ankle joint at ``ankle`` (N, 3) with the foot body's world rotation ``foot``
    (N, 3, 3), knee toward ``pole`` (N, 3); edits ``pose.local`` in place (hip, knee, ankle)."""
    hip, knee, ank = LEG[side]
    pelvis = pose.local[:, 0]
    base = pose.root + pelvis @ OFFSETS[hip]
    r1, r2 = two_bone(base, OFFSETS[knee], OFFSETS[ank], ankle, pole, KNEE_REST_POLE)
    pose.local[:, hip] = np.swapaxes(pelvis, -1, -2) @ r1
    pose.local[:, knee] = np.swapaxes(r1, -1, -2) @ r2
    pose.local[:, ank] = np.swapaxes(r2, -1, -2) @ foot


def solve_arm(pose: Pose, side: str, index: np.ndarray, pole: np.ndarray, hand: np.ndarray | None = None,
              wrist: np.ndarray | None = None) -> None:
    """Put the ``side`` index1 joint at ``index`` (N, 3), elbow toward ``pole`` (N, 3); edits
    ``pose.local`` in place (shoulder, elbow, wrist).

    The hand's world rotation is ``hand`` (N, 3, 3) if given (then the finger is exact), else the
    forearm's rotation times the local ``wrist`` rotation (default identity), found by three
    fixed-point rounds (wrist target = index target - R_hand o_index), within a few mm."""
    sh, el, wr, ix = ARM[side]
    world, joints = pose.fk()
    parent = world[:, sk.PARENTS[sh]]
    base = joints[:, sh]
    n = len(pose)
    wrist = np.broadcast_to(np.eye(3) if wrist is None else wrist, (n, 3, 3))
    rot_hand = hand if hand is not None else world[:, el] @ wrist
    for _ in range(1 if hand is not None else 3):
        target = index - rot_hand @ OFFSETS[ix]
        r1, r2 = two_bone(base, OFFSETS[el], OFFSETS[wr], target, pole, ELBOW_REST_POLE)
        if hand is None:
            rot_hand = r2 @ wrist
    pose.local[:, sh] = np.swapaxes(parent, -1, -2) @ r1
    pose.local[:, el] = np.swapaxes(r1, -1, -2) @ r2
    pose.local[:, wr] = np.swapaxes(r2, -1, -2) @ rot_hand


def knee_poles(pose: Pose) -> np.ndarray:
    """Directions (N, 2, 3) the knees point to (left, right): knee minus its foot on the hip-ankle line."""
    j = pose.joints()
    out = []
    for side in SIDES:
        hip, knee, ank = LEG[side]
        u = normalize(j[:, ank] - j[:, hip])
        k = j[:, knee] - j[:, hip]
        out.append(normalize(k - np.sum(k * u, axis=-1, keepdims=True) * u))
    return np.stack(out, axis=1)


def hand_rotation(side: str, along: np.ndarray, thumb: np.ndarray) -> np.ndarray:
    """World rotation (..., 3, 3) of a hand pointing (wrist to index) along ``along`` with the thumb
    toward ``thumb`` (made orthogonal): maps the rest (finger, thumb) frame onto it."""
    rest = _frame(OFFSETS[ARM[side][3]], THUMB_REST)
    return _frame(along, thumb) @ rest.T


# -- key poses ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class HandGoal:
    """An index-finger target ``at`` (m) in the body frame, or in the frame of joint ``frame``;
    ``pole`` (body frame) is where the elbow points; ``wrist`` the hand's rotation relative to the
    forearm (rotation vector, degrees)."""

    at: tuple[float, float, float]
    pole: tuple[float, float, float]
    wrist: tuple[float, float, float] = (0.0, 0.0, 0.0)
    frame: str = "body"


@dataclass(frozen=True)
class KeyPose:
    """Rotation offsets (degrees, parent frame) per body, hand goals per side, and a pelvis shift
    (m, body frame; the legs follow by IK where the feet are planted)."""

    offsets: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    hands: dict[str, HandGoal] = field(default_factory=dict)
    pelvis: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def mirrored(self) -> "KeyPose":
        """The left-right mirror image (y -> -y: positions (x, -y, z), rotation vectors (-x, y, -z))."""
        def name(n: str) -> str:
            return n.replace("left", "@").replace("right", "left").replace("@", "right")
        def vec(v, axial: bool):
            return (-v[0], v[1], -v[2]) if axial else (v[0], -v[1], v[2])
        offs = {name(k): vec(v, True) for k, v in self.offsets.items()}
        hands = {name(s): HandGoal(vec(g.at, False), vec(g.pole, False), vec(g.wrist, True), name(g.frame))
                 for s, g in self.hands.items()}
        return KeyPose(offs, hands, vec(self.pelvis, False))


def body_frame(pose: Pose) -> tuple[np.ndarray, np.ndarray]:
    """Origin (3,) on the floor under the pelvis and yaw rotation (3, 3) of a one-frame pose."""
    j = pose.joints()[0]
    origin = np.array([j[0, 0], j[0, 1], 0.0])
    return origin, sk.yaw_matrix(sk.heading(j))


#: natural variation of key poses: normal jitter of each offset component (deg) and hand goal (m)
JITTER_DEG, JITTER_M = 2.0, 0.012


def key_pose(neutral: Pose, key: KeyPose, rng: np.random.Generator | None = None) -> Pose:
    """A one-frame pose: ``key`` applied to the one-frame ``neutral`` pose, with normal jitter of
    JITTER_DEG on each offset component and JITTER_M on each hand goal when ``rng`` is given."""
    out = neutral[:1].copy()
    origin, yaw = body_frame(neutral)
    for name, rv in key.offsets.items():
        v = np.asarray(rv, dtype=np.float64)
        if rng is not None:
            v = v + rng.normal(0.0, JITTER_DEG, 3)
        rot = rotvec_deg(v)
        if name == "pelvis":  # the root's parent frame is the world: turn about the body frame's axes
            rot = yaw @ rot @ yaw.T
        out.local[0, J[name]] = rot @ out.local[0, J[name]]
    out.root[0] += yaw @ np.asarray(key.pelvis, dtype=np.float64)
    for side, goal in key.hands.items():
        world, joints = out.fk()
        at = np.asarray(goal.at, dtype=np.float64)
        if rng is not None:
            at = at + rng.normal(0.0, JITTER_M, 3)
        if goal.frame == "body":
            target = origin + yaw @ at
        else:
            target = joints[0, J[goal.frame]] + world[0, J[goal.frame]] @ at
        pole = yaw @ np.asarray(goal.pole, dtype=np.float64)
        solve_arm(out, side, target[None], pole[None], wrist=rotvec_deg(goal.wrist)[None])
    return out


# Library: left/right as written; KeyPose.mirrored() swaps sides. Offsets rotate about the parent's
# axes (x forward, y left, z up when upright): +y pitches forward, +z turns left, +x rolls right-down.
# A wrist rotation is about the hand's rest axes: +y turns the thumb toward the palm (pronation).
_HEAD_DOWN = {"neck": (0.0, 10.0, 0.0), "head": (0.0, 14.0, 0.0)}
_R_POLE = (-0.25, -0.55, -0.8)  # right elbow down, out and a little back
_L_POLE = (-0.25, 0.55, -0.8)
KEYS: dict[str, KeyPose] = {
    "cup_to_mouth": KeyPose({"neck": (0, -6, 0), "head": (0, -8, 0)},
                            {"right": HandGoal((0.11, -0.03, -0.07), (0.1, -0.6, -0.8), frame="head")}),
    "bowl": KeyPose(_HEAD_DOWN | {"spine3": (0, 4, 0)},
                    {"left": HandGoal((0.30, 0.06, 0.98), _L_POLE),
                     "right": HandGoal((0.33, -0.01, 1.02), _R_POLE)}),
    "spoon_to_mouth": KeyPose({"neck": (0, 4, 0), "head": (0, 4, 0)},
                              {"left": HandGoal((0.30, 0.06, 1.00), _L_POLE),
                               "right": HandGoal((0.10, -0.02, -0.06), (0.1, -0.6, -0.8), frame="head")}),
    "book": KeyPose(_HEAD_DOWN | {"neck": (0, 14, 0), "head": (0, 18, 0)},
                    {"left": HandGoal((0.32, 0.12, 1.10), _L_POLE),
                     "right": HandGoal((0.32, -0.12, 1.10), _R_POLE)}),
    "page_turn": KeyPose({"neck": (0, 14, 0), "head": (0, 18, 0), "spine3": (0, 0, 4)},
                         {"left": HandGoal((0.32, 0.12, 1.10), _L_POLE),
                          "right": HandGoal((0.34, 0.04, 1.14), _R_POLE)}),
    "phone_at_ear": KeyPose({"neck": (-5, 3, 0), "head": (-6, 4, 0)},
                            {"right": HandGoal((0.03, -0.10, 0.02), (0.25, -0.55, -0.8), frame="head")}),
    "gamepad": KeyPose(_HEAD_DOWN | {"neck": (0, 14, 0), "head": (0, 16, 0)},
                       {"left": HandGoal((0.29, 0.07, 1.00), _L_POLE),
                        "right": HandGoal((0.29, -0.07, 1.00), _R_POLE)}),
    "gamepad_press": KeyPose(_HEAD_DOWN | {"neck": (0, 14, 0), "head": (0, 16, 0)},
                             {"left": HandGoal((0.30, 0.07, 1.01), _L_POLE),
                              "right": HandGoal((0.28, -0.065, 0.985), _R_POLE)}),
    "type": KeyPose({"spine1": (0, 6, 0), "spine2": (0, 5, 0), "spine3": (0, 4, 0)} | _HEAD_DOWN,
                    {"left": HandGoal((0.34, 0.12, 0.93), _L_POLE),
                     "right": HandGoal((0.34, -0.12, 0.92), _R_POLE)}),
    "type_other": KeyPose({"spine1": (0, 6, 0), "spine2": (0, 5, 0), "spine3": (0, 4, 0)} | _HEAD_DOWN,
                          {"left": HandGoal((0.35, 0.11, 0.92), _L_POLE),
                           "right": HandGoal((0.33, -0.13, 0.94), _R_POLE)}),
    "remote": KeyPose({"head": (0, -3, 0)},
                      {"right": HandGoal((0.38, -0.17, 1.08), _R_POLE)}),
    "remote_press": KeyPose({"head": (0, -3, 0)},
                            {"right": HandGoal((0.39, -0.17, 1.10), _R_POLE)}),
    "wipe": KeyPose({"spine1": (0, 14, 0), "spine2": (0, 10, 0), "spine3": (0, 8, 0)} | _HEAD_DOWN,
                    {"left": HandGoal((0.36, 0.20, 0.82), _L_POLE),
                     "right": HandGoal((0.42, -0.24, 0.80), _R_POLE)}, pelvis=(-0.03, 0.0, 0.0)),
    "wipe_stroke": KeyPose({"spine1": (0, 14, 0), "spine2": (0, 10, 0), "spine3": (0, 8, -4)} | _HEAD_DOWN,
                           {"left": HandGoal((0.36, 0.20, 0.82), _L_POLE),
                            "right": HandGoal((0.46, -0.02, 0.80), _R_POLE)}, pelvis=(-0.03, 0.0, 0.0)),
    "pour_hold": KeyPose({"neck": (0, 8, 0), "head": (0, 10, 0)},
                         {"left": HandGoal((0.34, 0.08, 0.98), _L_POLE),
                          "right": HandGoal((0.36, -0.12, 1.06), _R_POLE)}),
    "pour_tilt": KeyPose({"neck": (0, 8, 0), "head": (0, 10, 0), "spine3": (0, 0, 5)},
                         {"left": HandGoal((0.34, 0.08, 0.98), _L_POLE),
                          "right": HandGoal((0.36, -0.07, 1.10), (-0.1, -0.8, -0.5), (0.0, 65.0, 0.0))}),
    "point": KeyPose({"spine3": (0, 0, -4)},
                     {"right": HandGoal((0.62, -0.30, 1.42), (-0.2, -0.3, -1.0))}),
    "stretch_up": KeyPose({"spine1": (0, -4, 0), "spine2": (0, -4, 0), "spine3": (0, -5, 0), "head": (0, -12, 0)},
                          {"left": HandGoal((0.04, 0.16, 2.10), (-0.2, 1.0, 0.0)),
                           "right": HandGoal((0.04, -0.16, 2.10), (-0.2, -1.0, 0.0))}),
    "stretch_side": KeyPose({"spine1": (-6, 0, 0), "spine2": (-8, 0, 0), "spine3": (-8, 0, 0), "head": (0, -6, 0)},
                            {"left": HandGoal((0.04, 0.16, 2.10), (-0.2, 1.0, 0.0)),
                             "right": HandGoal((0.04, -0.16, 2.10), (-0.2, -1.0, 0.0))}),
    "look_left": KeyPose({"spine2": (0, 0, 5), "spine3": (0, 0, 8), "neck": (0, 0, 18), "head": (0, -3, 26)}),
    "look_right": KeyPose({"spine2": (0, 0, -5), "spine3": (0, 0, -8), "neck": (0, 0, -18), "head": (0, -3, -26)}),
    "squat": KeyPose({"pelvis": (0, 25, 0), "spine1": (0, 8, 0), "spine2": (0, 4, 0), "head": (0, -15, 0)},
                     {"left": HandGoal((0.45, 0.15, 0.72), (-0.3, 0.5, -0.8)),
                      "right": HandGoal((0.45, -0.15, 0.72), (-0.3, -0.5, -0.8))}, pelvis=(-0.08, 0.0, -0.38)),
}
