"""Interaction motions from a standing pose, each a :class:`MotionPiece` in the world at 30 fps.

Every synthesizer starts at the given pose exactly (its fit on the default humanoid) and builds the
pelvis and upper body first; the legs are then solved by two-bone IK to planted feet
(:class:`_Track`), and everything is replayed by forward kinematics on ``BodyShape.default()``, so
bone lengths are the default humanoid's. Clips are put on the default proportions by
:func:`hsi_sim.corpus.proportions.normalized_pose` (fit with the clip's own bone lengths, local
rotations replayed on the default body, feet on the floor). Human variation comes from ``rng``:
phase durations times U(0.85, 1.15), foot placement and pose offsets of 1-3 cm / 2-4 degrees, clip
takes; held poses breathe (:func:`hsi_sim.corpus.keyposes.breathe`).

- Sit down / stand up (CMU 113_15, cut into approach, descent, seated, rise by pelvis height and
  foot speed, each phase time-normalized). The clip is placed so its first seated pelvis is the
  anchor, facing ``facing_yaw``; the descent's pelvis path is re-targeted from the pre-descent
  standing pelvis P_d to the anchor A by the clip's own progress curves,
  ``p(t) = P_d + h(t) (A - P_d)_xy + v(t) (A - P_d)_z`` (h: horizontal progress, v: vertical, both
  0 -> 1 in the clip), so hips go back before they go down. The seated feet are the clip's moved
  forward or back so the hip-ankle distance D keeps the clip's knee bend for the seat height
  (``D = max(D_clip, sqrt(V^2 + 0.22^2))`` with V the hip-over-ankle height); the approach is a
  stepping turn (strides of at most 80 degrees and 0.45 m) onto that stance, facing away from the
  seat. Feet stay planted from the last step to the end of the rise.
- Lie down / get up (procedural, no bed clip): sit on the edge (as above, ``edge_offset`` beside
  the anchor), swing the legs up while turning 90 degrees into a long sit with the hands planted
  behind, lie back with the pelvis on the anchor and the head toward ``head_yaw``; get up reverses
  it and stands up with the 113_15 rise.
- Reach / pick up / put down (CMU 111_18): the clip's bend (its descent, down to the deepest frame
  whose hips and knees stay inside the humanoid's limits, as far as needed to bring the shoulder
  within reach of the target; none when bending does not help) carries pelvis and torso; the
  spine leans further when the shoulder is still out of reach; the arm is solved by IK so index1
  is on the target at the contact frame; the character steps first when the target is not in
  front of it. A picked object follows the hand rigidly after contact,
  ``T_obj(t) = T_hand(t) T_hand(c)^-1 T_obj(c)``; a put-down object is held upright and released
  at the place target. Given the scene's SDF (``sdf``), stance, elbow swivel, hand tilt, the
  hand's arc over furniture, the free arm and the carry position are chosen on skin depth
  (:mod:`hsi_sim.corpus.clearance`; docs/corpus.md "Out of the furniture").
- In-place actions (:data:`ACTIONS`): clip-based ones (drink: CMU 79_38; wave, raise a hand:
  Bandai-Namco dataset-2; bow: dataset-1 "normal") are re-headed onto the start stance and blended
  in from / out to the start pose; procedural ones are key-pose scripts
  (:mod:`hsi_sim.corpus.keyposes`) that return to the start pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache, partial
from pathlib import Path
from typing import Callable

import numpy as np
from scipy.ndimage import gaussian_filter1d, maximum_filter1d

from hsi_sim import skeleton as sk
from hsi_sim.corpus import clearance as _cl
from hsi_sim.corpus.clearance import SDF
from hsi_sim.corpus.clip import FPS, MotionPiece
from hsi_sim.corpus.keyposes import (ANKLE_HEIGHT, ARM, ARM_BODIES, KEYS, LEG, OFFSETS, SIDES, Pose, animate, blend,
                                     body_frame, breathe, ease, fit_pose, hand_rotation, key_pose, knee_poles,
                                     resample, rot_y, rotvec_deg, slerp, solve_arm, solve_leg, transition)
from hsi_sim.corpus.proportions import normalized_pose
from hsi_sim.errors import MissingInput
from hsi_sim.mocap import load_clip
from hsi_sim.paths import mocap_root
from hsi_sim.rotations import matrix_to_quat, normalize, quat_to_matrix, rotation_angle, rotation_between

J = sk.INDEX
SIT_CLIP, PICK_CLIP, DRINK_CLIP = "cmu/113_15.bvh", "cmu/111_18.bvh", "cmu/79_38.bvh"
#: a relaxed standing frame (frame 0): arms hanging, weight on both feet
REST_CLIP = "bandai-namco/dataset-2/data/dataset-2_wave-right-hand_normal_001.bvh"
#: hip-ankle reach limit (fraction of the straight leg) before the pelvis is lowered
LEG_REACH = 0.99
#: smallest horizontal ankle distance in front of the hips when seated (m)
SEATED_FOOT_MIN = 0.22
#: seconds seated at the end of a sit-down (uniform): the clip's own settled seated frames (after
#: 1.4 s it starts leaning into its rise); longer holds go on in the last of them, breathing
#: (``sit_down``'s ``hold``)
SEATED_HOLD = (0.8, 1.4)
#: pelvis height over a sitting surface (m): the scene format's sit anchor convention
SIT_ABOVE = 0.10
#: stepping: largest turn (rad) and stride (m) per pair of steps
STRIDE_TURN, STRIDE_LENGTH = math.radians(80.0), 0.45
#: longest in-place action (s)
MAX_ACTION_SECONDS = 6.0
#: distance (m) from a lie anchor to the spot where the character sits on the edge first
EDGE_OFFSET_RANGE = (0.25, 1.0)
_UP = np.array([0.0, 0.0, 1.0])


def _jitter(rng: np.random.Generator, lo: float = 0.85, hi: float = 1.15) -> float:
    return float(rng.uniform(lo, hi))


def _frames(seconds: float) -> int:
    return max(1, int(round(seconds * FPS)))


def _yaw_of(rot: np.ndarray) -> np.ndarray:
    """Yaw (rad) of the x axis of rotations (..., 3, 3)."""
    return np.arctan2(rot[..., 1, 0], rot[..., 0, 0])


def _wrap(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def _forward(yaw: float) -> np.ndarray:
    return np.array([math.cos(yaw), math.sin(yaw), 0.0])


# -- clips --------------------------------------------------------------------------------------

def mocap_available() -> bool:
    """Whether the CMU and Bandai-Namco clips these synthesizers use are found."""
    root = mocap_root()
    return root is not None and (root / SIT_CLIP).is_file() and (root / "bandai-namco").is_dir()


@lru_cache(maxsize=None)
def _clip(rel: str, mirror: bool = False) -> Pose:
    """Clip ``rel`` (path under the mocap root) on the default humanoid, optionally mirrored left-right."""
    root = mocap_root()
    if root is None or not (root / rel).is_file():
        raise MissingInput(f"mocap clip {rel} not found (set HSI_SIM_MOCAP to the mocap folder)")
    joints = load_clip(root / rel)
    if mirror:
        joints = joints[:, list(sk.MIRROR)] * np.array([1.0, -1.0, 1.0])
    pose = Pose(*normalized_pose(joints))
    pose.root.flags.writeable = pose.local.flags.writeable = False  # shared by every caller
    return pose


def _takes(pattern: str) -> list[str]:
    """Bandai-Namco clip paths (relative to the mocap root) matching a file-name glob."""
    root = mocap_root()
    files = sorted((root / "bandai-namco").glob(f"dataset-*/data/{pattern}")) if root else []
    if not files:
        raise MissingInput(f"no Bandai-Namco clip matches {pattern} under {root}")
    return [str(f.relative_to(root)) for f in files]


def _source(rel: str) -> str:
    return str(Path(rel).with_suffix("")).replace("dataset-1/data/", "").replace("dataset-2/data/", "")


def _reframe(pose: Pose, origin: np.ndarray, yaw: float, new_origin: np.ndarray, new_yaw: float) -> Pose:
    """``pose`` turned about z by new_yaw - yaw and moved so ``origin`` (x, y) lands on ``new_origin``."""
    rot = sk.yaw_matrix(new_yaw - yaw)
    out = pose.copy()
    shift = np.array([origin[0], origin[1], 0.0])
    out.root = np.array([new_origin[0], new_origin[1], 0.0]) + (pose.root - shift) @ rot.T
    out.local[:, 0] = rot @ pose.local[:, 0]
    return out


def _ankle_speed(pose: Pose) -> np.ndarray:
    """Largest horizontal ankle speed (m/s) per frame."""
    a = pose.joints()[:, list(sk.ANKLES), :2]
    return np.linalg.norm(np.gradient(a, axis=0), axis=-1).max(axis=1) * FPS


@dataclass(frozen=True)
class _SitPhases:
    """Frames of 113_15: descent start (feet planted), first seated, last seated, rise end."""

    d0: int
    s0: int
    s1: int
    r1: int


@lru_cache(maxsize=1)
def _sit_phases() -> _SitPhases:
    """Phases by pelvis height z: seated = within 2 cm of its minimum; the descent starts when the
    ankles last move faster than 0.25 m/s; the rise ends when z is within 2 cm of its later maximum."""
    clip = _clip(SIT_CLIP)
    z, speed = clip.root[:, 2], _ankle_speed(clip)
    seated = np.flatnonzero(z < z.min() + 0.02)
    s0, s1 = int(seated[0]), int(seated[-1])
    d0 = int(np.flatnonzero(speed[:s0] > 0.25)[-1]) + 1
    r1 = s1 + int(np.flatnonzero(z[s1:] > z[s1:].max() - 0.02)[0])
    return _SitPhases(d0, s0, s1, r1)


#: deepest bend used from 111_18: hip and knee angles (deg) on planted feet, under the humanoid's
#: cone limits (130, 160) with a margin (the clip's own squat bottom exceeds the hip cone)
BEND_HIP_MAX, BEND_KNEE_MAX = 120.0, 150.0


@lru_cache(maxsize=1)
def _bend_phases() -> tuple[int, int]:
    """Frames of 111_18: bend start (after the last step, which moves an ankle faster than 0.25 m/s
    while the pelvis is within 8 cm of its top; pelvis within 2 cm of standing) and the deepest
    frame whose legs, solved to the feet planted at the start, stay within BEND_HIP_MAX / BEND_KNEE_MAX."""
    clip = _clip(PICK_CLIP)
    z, speed = clip.root[:, 2], _ankle_speed(clip)
    bottom = int(np.argmin(z))
    planted = int(np.flatnonzero((speed[:bottom] > 0.25) & (z[:bottom] > z.max() - 0.08))[-1]) + 1
    top = z[planted:bottom].max()
    d0 = int(planted + np.flatnonzero(z[planted:bottom] > top - 0.02)[-1])
    bend = _on_floor(clip, d0)
    ankles, feet, _ = _feet_of(bend[d0])
    ankles[:, 2] = ANKLE_HEIGHT
    feet = sk.yaw_matrix(_yaw_of(feet))
    legs = _Track.planted(bend[d0: bottom + 1], ankles, feet, _foot_pole(feet)).solve().local
    ok = np.all(np.degrees(rotation_angle(legs[:, [LEG[s][0] for s in SIDES]])) <= BEND_HIP_MAX, axis=1) \
        & np.all(np.degrees(rotation_angle(legs[:, [LEG[s][1] for s in SIDES]])) <= BEND_KNEE_MAX, axis=1)
    return d0, d0 + (int(np.flatnonzero(~ok)[0]) - 1 if not ok.all() else bottom - d0)


def _on_floor(pose: Pose, frame: int) -> Pose:
    """``pose`` shifted in z so the ankles at ``frame`` are at the flat-foot ankle height (the clip's
    own floor can be off where its fit is poor, e.g. 111_18's deep squat)."""
    out = pose.copy()
    out.root[:, 2] += ANKLE_HEIGHT - pose[frame].joints()[0, list(sk.ANKLES), 2].mean()
    return out


def _relaxed_arms() -> np.ndarray:
    """Local rotations (22, 3, 3) of the relaxed standing frame (REST_CLIP frame 0)."""
    return _clip(REST_CLIP).local[0]


def rest_pose(xy: tuple[float, float] = (0.0, 0.0), yaw: float = 0.0) -> np.ndarray:
    """A relaxed standing pose (28, 3) of the default humanoid (REST_CLIP frame 0, feet on the floor),
    its feet centred on ``xy`` (m) facing ``yaw`` (rad)."""
    j = _upright(np.array([[xy[0], xy[1], 0.0]] * 2), yaw).joints()[0]
    return j


def _upright(ankles: np.ndarray, yaw: float) -> Pose:
    """The relaxed standing frame placed over the feet ``ankles`` (2, 3) facing ``yaw`` (legs unsolved)."""
    rest = _on_floor(_clip(REST_CLIP)[0], 0)
    j = rest.joints()[0]
    return _reframe(rest, j[list(sk.ANKLES)].mean(axis=0), float(sk.heading(j)), ankles.mean(axis=0), yaw)


_ARMS_AND_COLLARS = [J[n] for n in ("left_collar", "right_collar")] + [b for s in SIDES for b in ARM_BODIES[s]]


def _neutral(start: Pose) -> Pose:
    """The one-frame start pose with relaxed, hanging arms."""
    out = start[:1].copy()
    out.local[0, _ARMS_AND_COLLARS] = _relaxed_arms()[_ARMS_AND_COLLARS]
    return out


# -- tracks: pelvis and upper body plus planted feet --------------------------------------------

@dataclass
class _Track:
    """A motion whose legs are still to be solved: pose (pelvis, upper body), ankle targets
    (N, 2, 3), foot body world rotations (N, 2, 3, 3) and knee directions (N, 2, 3), left then right."""

    pose: Pose
    ankles: np.ndarray
    feet: np.ndarray
    poles: np.ndarray

    def __len__(self) -> int:
        return len(self.pose)

    @staticmethod
    def cat(tracks: list["_Track"]) -> "_Track":
        return _Track(Pose.cat([t.pose for t in tracks]), np.concatenate([t.ankles for t in tracks]),
                      np.concatenate([t.feet for t in tracks]), np.concatenate([t.poles for t in tracks]))

    def sub(self, start: int, stop: int | None = None) -> "_Track":
        k = slice(start, stop)
        return _Track(self.pose[k], self.ankles[k], self.feet[k], self.poles[k])

    @staticmethod
    def planted(pose: Pose, ankles: np.ndarray, feet: np.ndarray, poles: np.ndarray) -> "_Track":
        n = len(pose)
        return _Track(pose, np.repeat(ankles[None], n, 0), np.repeat(feet[None], n, 0), np.repeat(poles[None], n, 0))

    def solve(self) -> Pose:
        """The pose with both legs solved; the pelvis is first lowered (smoothly) where a hip is
        farther from its ankle target than LEG_REACH of the straight leg (or than at frame 0, so a
        straight-legged start pose is kept exactly)."""
        pose = self.pose.copy()
        drop = np.zeros(len(pose))
        for k, side in enumerate(SIDES):
            hip, knee, ank = LEG[side]
            hips = pose.root + pose.local[:, 0] @ OFFSETS[hip]
            d = hips - self.ankles[:, k]
            straight = np.linalg.norm(OFFSETS[knee]) + np.linalg.norm(OFFSETS[ank])
            reach = min(max(LEG_REACH * straight, float(np.linalg.norm(d[0]))), straight * (1.0 - 1e-6))
            horiz = np.minimum(np.linalg.norm(d[:, :2], axis=1), reach)
            drop = np.maximum(drop, d[:, 2] - np.sqrt(reach * reach - horiz * horiz))
        if np.any(drop > 0):
            drop = gaussian_filter1d(maximum_filter1d(np.maximum(drop, 0.0), 9), 2.0) * 1.05
            pose.root[:, 2] -= drop * ease(np.arange(len(drop)) / 6.0)  # frame 0 stays exact
        for k, side in enumerate(SIDES):
            solve_leg(pose, side, self.ankles[:, k], self.feet[:, k], self.poles[:, k])
        return pose


def _feet_of(pose: Pose) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ankles (2, 3), foot body rotations (2, 3, 3) and knee directions (2, 3) of a pose's first frame."""
    world, joints = pose[:1].fk()
    ank = [LEG[s][2] for s in SIDES]
    return joints[0, ank].copy(), world[0, ank].copy(), knee_poles(pose[:1])[0]


def _foot_pole(feet: np.ndarray) -> np.ndarray:
    """Knee directions (..., 2, 3) over the toes of foot rotations (..., 2, 3, 3), a little outward."""
    fwd = feet[..., :, 0]
    left = feet[..., :, 1]
    out = np.stack([left[..., 0, :], -left[..., 1, :]], axis=-2)
    return normalize(fwd + 0.15 * out)


def _step_feet(ankles0: np.ndarray, feet0: np.ndarray, yaw0: float, ankles1: np.ndarray, feet1: np.ndarray,
               yaw1: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Alternating steps from feet (ankles0, feet0) under stance yaw0 to (ankles1, feet1) under yaw1.

    Strides: m = max(ceil(|turn| / 80 deg), ceil(distance / 0.45 m)); in stride k both feet go to
    the stance interpolated at k/m (centre, yaw, each foot's offset and yaw in the stance frame
    linear; feet land flat). A step lasts 0.35-0.55 s by length, lifts the foot 4-9 cm on a sine arc,
    eased, and keeps 0.16 m clear of the stance foot; 0.05 s of double support between steps. Returns ankles (N, 2, 3), foot rotations (N, 2, 3, 3) and the
    stance side (N,): +1 while the left foot carries the body alone, -1 for the right, 0 else."""
    c0, c1 = ankles0.mean(axis=0), ankles1.mean(axis=0)
    turn = float(_wrap(yaw1 - yaw0))
    dist = float(np.linalg.norm((c1 - c0)[:2]))
    rot0, rot1 = sk.yaw_matrix(yaw0), sk.yaw_matrix(yaw1)
    local0, local1 = (ankles0 - c0) @ rot0, (ankles1 - c1) @ rot1
    moves = np.linalg.norm(ankles1 - ankles0, axis=1)
    if moves.max() < 0.02 and abs(turn) < math.radians(4.0):
        return ankles0[None].copy(), feet0[None].copy(), np.zeros(1)
    strides = max(1, math.ceil(abs(turn) / STRIDE_TURN), math.ceil(dist / STRIDE_LENGTH))
    if abs(turn) > math.radians(20.0):
        first = 0 if turn > 0 else 1
    else:
        first = int(np.argmax(moves))
    rel0 = _wrap(_yaw_of(feet0) - yaw0)  # foot yaws relative to the stance
    rel1 = _wrap(_yaw_of(feet1) - yaw1)
    cur_a, cur_f = ankles0.copy(), feet0.copy()
    out_a, out_f, side = [cur_a[None].copy()], [cur_f[None].copy()], [0.0]
    for k in range(1, strides + 1):
        f = k / strides
        rot = sk.yaw_matrix(yaw0 + turn * f)
        for foot in (first, 1 - first):
            goal = c0 + (c1 - c0) * f + rot @ (local0[foot] + (local1[foot] - local0[foot]) * f)
            goal_rot = sk.yaw_matrix(yaw0 + turn * f + rel0[foot] + _wrap(rel1[foot] - rel0[foot]) * f)
            if k == strides:
                goal, goal_rot = ankles1[foot], feet1[foot]
            length = float(np.linalg.norm(goal - cur_a[foot]))
            if length < 0.02 and np.degrees(np.arccos(np.clip((np.trace(cur_f[foot].T @ goal_rot) - 1) / 2, -1, 1))) < 4:
                continue
            n = _frames(np.clip(0.3 + 0.5 * length, 0.35, 0.55) * _jitter(rng, 0.9, 1.1))
            s = ease(np.arange(1, n + 1) / n)
            lift = np.clip(0.04 + 0.12 * length, 0.04, 0.09) * np.sin(np.pi * np.arange(1, n + 1) / n)
            a = np.repeat(cur_a[None], n, 0)
            a[:, foot] = cur_a[foot] + (goal - cur_a[foot]) * s[:, None]
            a[:, foot, 2] += lift
            # keep the swing foot 0.16 m clear of the stance foot (no crossing through it)
            away = a[:, foot, :2] - cur_a[1 - foot, :2]
            gap = np.linalg.norm(away, axis=1, keepdims=True)
            push = np.maximum(0.16 - gap, 0.0) * np.sin(np.pi * np.arange(1, n + 1) / n)[:, None]
            a[:, foot, :2] += away / np.maximum(gap, 1e-6) * push
            fr = np.repeat(cur_f[None], n, 0)
            fr[:, foot] = slerp(np.broadcast_to(cur_f[foot], (n, 3, 3)), np.broadcast_to(goal_rot, (n, 3, 3)), s)
            out_a.append(a)
            out_f.append(fr)
            side.append(np.sin(np.pi * np.arange(1, n + 1) / n) * (1.0 if foot == 1 else -1.0))
            cur_a[foot], cur_f[foot] = goal, goal_rot
            hold = _frames(0.05)
            out_a.append(np.repeat(cur_a[None], hold, 0))
            out_f.append(np.repeat(cur_f[None], hold, 0))
            side.append(np.zeros(hold))
    return np.concatenate(out_a), np.concatenate(out_f), np.concatenate([np.atleast_1d(s) for s in side])


def _step_track(start: Pose, goal: Pose, ankles1: np.ndarray, feet1: np.ndarray, rng: np.random.Generator,
                min_seconds: float = 0.4) -> _Track:
    """From the one-frame ``start`` (frame 0, exact) to the one-frame ``goal`` (pelvis and upper
    body) with the feet stepping onto ``ankles1`` / ``feet1``: the pelvis rides on the smoothed ankle
    centroid and turns with the smoothed mean foot yaw (its offsets to them change from the start's
    to the goal's with the eased overall progress), shifting 3 cm toward the stance foot in each
    step; the upper body takes the goal's posture over the last 0.8 s; knee directions turn within
    0.3 s from the start's to over the toes of the (turning) feet."""
    ankles0, feet0, poles0 = _feet_of(start)
    yaw0 = float(sk.heading(start.joints()[0]))
    yaw1 = float(sk.heading(goal.joints()[0]))
    ank, feet, side = _step_feet(ankles0, feet0, yaw0, ankles1, feet1, yaw1, rng)
    n = max(len(ank), _frames(min_seconds))
    if len(ank) == 1:  # no step: the feet settle (under 2 cm and 4 degrees) onto the goal
        w = ease(np.arange(n) / (n - 1))[:, None, None]
        ank = ankles0 + (ankles1 - ankles0) * w
        feet = slerp(np.broadcast_to(feet0, (n, 2, 3, 3)), np.broadcast_to(feet1, (n, 2, 3, 3)),
                     np.broadcast_to(w[..., 0], (n, 2)))
        side = np.zeros(n)
    elif len(ank) < n:
        pad = n - len(ank)
        ank = np.concatenate([ank, np.repeat(ank[-1:], pad, 0)])
        feet = np.concatenate([feet, np.repeat(feet[-1:], pad, 0)])
        side = np.concatenate([side, np.zeros(pad)])
    p = ease(np.arange(n) / max(n - 1, 1))
    late = _frames(0.8)
    w = np.repeat(ease((np.arange(n) - (n - 1 - late)) / late)[:, None], sk.NUM_BODY_JOINTS, 1)
    w[:, 0] = p
    pose = blend(start.repeat(n), goal.repeat(n), w)
    # the pelvis rides on the feet: smoothed ankle centroid plus an offset turning from the start's to the goal's
    raw = ank.mean(axis=1)
    centre = gaussian_filter1d(raw, 5.0, axis=0, mode="nearest")
    centre += (raw[0] - centre[0]) * (1.0 - p[:, None]) + (raw[-1] - centre[-1]) * p[:, None]
    off0, off1 = start.root[0] - ankles0.mean(axis=0), goal.root[0] - ankles1.mean(axis=0)
    pose.root[:, :2] = (centre + off0 + (off1 - off0) * p[:, None])[:, :2]
    # the pelvis turns with the feet (mean foot yaw, smoothed), so the hips never twist far
    yaws = np.unwrap(_yaw_of(feet), axis=0)
    turn = gaussian_filter1d(np.unwrap(np.angle(np.exp(1j * yaws).sum(axis=1))), 4.0, mode="nearest")
    from_start = sk.yaw_matrix(turn - turn[0]) @ start.local[0, 0]
    to_goal = sk.yaw_matrix(turn - turn[-1]) @ goal.local[0, 0]
    pose.local[:, 0] = slerp(from_start, to_goal, p)
    stance = np.where(side[:, None] > 0, ank[:, 0], ank[:, 1])
    toward = stance - pose.root
    toward[:, 2] = 0.0
    pose.root += normalize(toward) * (0.03 * np.abs(side))[:, None]
    q = ease(np.arange(n) / _frames(0.3))[:, None, None]
    poles = normalize(poles0 + (_foot_pole(feet) - poles0) * q)  # knees follow the turning feet
    return _Track(pose, ank, feet, poles)


# -- sit down / stand up ------------------------------------------------------------------------

def _progress(path: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal and vertical progress (N,) of a pelvis path (N, 3) from point a to point b."""
    d = (b - a)[:2]
    h = ((path[:, :2] - a[:2]) @ d) / max(float(d @ d), 1e-9)
    dz = b[2] - a[2]
    v = (path[:, 2] - a[2]) / dz if abs(dz) > 1e-6 else np.linspace(0.0, 1.0, len(path))
    return h, v


def _retarget_path(path: np.ndarray, a: np.ndarray, b: np.ndarray, new_a: np.ndarray, new_b: np.ndarray) -> np.ndarray:
    """Pelvis path (N, 3) from new_a to new_b with the progress curves of ``path`` from a to b."""
    h, v = _progress(path, a, b)
    out = np.empty_like(path)
    out[:, :2] = new_a[:2] + h[:, None] * (new_b - new_a)[:2]
    out[:, 2] = new_a[2] + v * (new_b[2] - new_a[2])
    return out


@dataclass
class _Seat:
    """113_15 placed with its first seated pelvis on the anchor, and the seated stance."""

    clip: Pose
    ankles: np.ndarray  # (2, 3)
    feet: np.ndarray  # (2, 3, 3)


def _seat(anchor: np.ndarray, facing: float, rng: np.random.Generator, foot_min: float = SEATED_FOOT_MIN) -> _Seat:
    """The clip in the seat frame and the seated stance for this seat (see the module docstring);
    the ankles at least ``foot_min`` (m) in front of the hips."""
    ph = _sit_phases()
    raw = _on_floor(_clip(SIT_CLIP), ph.d0)
    yaw_c = float(sk.heading(raw.joints()[ph.s0]))
    clip = _reframe(raw, raw.root[ph.s0], yaw_c, anchor, facing)
    world, j = clip[ph.s0].fk()
    ank_i = [LEG[s][2] for s in SIDES]
    hips, ank = j[0, [LEG[s][0] for s in SIDES]], j[0, ank_i]
    fwd, left = _forward(facing), _forward(facing + np.pi / 2)
    f_c = float(np.mean((ank - hips) @ fwd))
    v_c = float(np.mean(hips[:, 2] - ank[:, 2]))
    v = v_c + (anchor[2] - clip.root[ph.s0, 2])
    foot_min = max(foot_min, SEATED_FOOT_MIN)
    d = max(math.hypot(f_c, v_c), math.hypot(v, foot_min))
    f = math.sqrt(max(d * d - v * v, foot_min ** 2))
    ankles = ank + (f - f_c) * fwd
    ankles += rng.normal(0.0, 0.02, (2, 1)) * fwd + rng.normal(0.0, 0.012, (2, 1)) * left
    ankles[:, 2] = ANKLE_HEIGHT
    yaws = _yaw_of(world[0, ank_i]) + rng.normal(0.0, math.radians(3.0), 2)
    return _Seat(clip, ankles, sk.yaw_matrix(yaws))


def _hands_on_thighs(seated: Pose, ankles: np.ndarray, feet: np.ndarray, rng: np.random.Generator) -> Pose:
    """The one-frame seated pose with both hands resting palm down on the thighs, 55-70 % of the
    way to the knee, by arm IK (113_15's performer rests them on armrests most seats lack)."""
    j = _Track.planted(seated[:1], ankles, feet, _foot_pole(feet)).solve().joints()[0]
    out = seated[:1].copy()
    yaw = float(sk.heading(j))
    fwd, left = _forward(yaw), _forward(yaw + np.pi / 2)
    for side in SIDES:
        sign = 1.0 if side == "left" else -1.0
        hip, knee = LEG[side][:2]
        at = j[hip] + rng.uniform(0.55, 0.7) * (j[knee] - j[hip]) + 0.085 * _UP - sign * 0.015 * left
        rot = hand_rotation(side, j[knee] - j[hip] - sign * 0.3 * left, -sign * left)
        pole = -0.5 * fwd + 0.6 * sign * left - 0.4 * _UP
        solve_arm(out, side, at[None], pole[None], hand=rot[None])
    return out


def _sit_track(start: Pose, anchor: np.ndarray, facing: float, rng: np.random.Generator,
               hold_seconds: float, foot_min: float = SEATED_FOOT_MIN) -> tuple[_Track, int]:
    """Approach (stepping turn), descent and a seated hold; returns the track and the first seated frame."""
    ph = _sit_phases()
    seat = _seat(anchor, facing, rng, foot_min)
    c = seat.clip
    j = c.joints()
    ank_i = list(sk.ANKLES)
    p_d = c.root[ph.d0].copy()
    p_d[:2] = seat.ankles.mean(axis=0)[:2] + (c.root[ph.d0] - j[ph.d0, ank_i].mean(axis=0))[:2]
    n = int(np.clip(round((ph.s0 - ph.d0) * _jitter(rng)), 15, 45))
    desc = resample(c[ph.d0: ph.s0 + 1], n)
    desc.root = _retarget_path(desc.root, c.root[ph.d0], c.root[ph.s0], p_d, anchor)
    approach = _step_track(start, desc[0], seat.ankles, seat.feet, rng)
    poles = _foot_pole(seat.feet)
    # the clip's seated frames up to SEATED_HOLD's longest (later ones lean into its rise), then its
    # last one held
    hold_n = min(_frames(hold_seconds), ph.s1 - ph.s0, _frames(SEATED_HOLD[1]))
    hold = c[ph.s0: ph.s0 + hold_n]
    if _frames(hold_seconds) > hold_n:
        hold = Pose.cat([hold, hold[hold_n - 1: hold_n].repeat(_frames(hold_seconds) - hold_n)])
    hold.root = anchor + (hold.root - c.root[ph.s0])
    rest = _hands_on_thighs(hold[0], seat.ankles, seat.feet, rng)
    arms = _ARMS_AND_COLLARS[2:]
    w = ease(np.arange(len(hold)) / _frames(0.7))[:, None]
    hold.local[:, arms] = slerp(hold.local[:, arms], np.broadcast_to(rest.local[0, arms], hold.local[:, arms].shape), w)
    tracks = [approach, _Track.planted(desc[1:], seat.ankles, seat.feet, poles),
              _Track.planted(hold[1:], seat.ankles, seat.feet, poles)]
    return _Track.cat(tracks), len(approach) + n - 2


def _stand_track(seated: Pose, rng: np.random.Generator, hold_seconds: float) -> tuple[_Track, int]:
    """The 113_15 rise from the one-frame ``seated`` pose (exact at frame 0) over its own feet, a
    settle into the relaxed upright pose, a standing hold; returns the track and the rise's end."""
    ph = _sit_phases()
    raw = _on_floor(_clip(SIT_CLIP), ph.r1)
    jr = raw.joints()
    yaw = float(sk.heading(seated.joints()[0]))
    c = _reframe(raw, raw.root[ph.s1], float(sk.heading(jr[ph.s1])), seated.root[0], yaw)
    j = c.joints()
    ankles, feet, poles0 = _feet_of(seated)
    ank_i = list(sk.ANKLES)
    p_r = c.root[ph.r1].copy()
    p_r[:2] = ankles.mean(axis=0)[:2] + (c.root[ph.r1] - j[ph.r1, ank_i].mean(axis=0))[:2]
    n = int(np.clip(round((ph.r1 - ph.s1) * _jitter(rng)), 15, 45))
    rise = resample(c[ph.s1: ph.r1 + 1], n)
    rise.root = _retarget_path(rise.root, c.root[ph.s1], c.root[ph.r1], seated.root[0], p_r)
    t = np.arange(n)
    rise = blend(rise, seated.repeat(n), 1.0 - ease(t / _frames(0.4)))
    settle = transition(rise[-1], _upright(ankles, yaw), _frames(rng.uniform(0.6, 0.9)))
    hold = settle[-1].repeat(_frames(hold_seconds))
    pose = Pose.cat([rise, settle, hold])
    m = len(pose)
    w = ease(np.arange(m) / n)[:, None, None]
    poles = normalize(poles0 + (_foot_pole(feet) - poles0) * w)
    track = _Track(pose, np.repeat(ankles[None], m, 0), np.repeat(feet[None], m, 0), poles)
    return track, n - 1


def sit_down(start_pose: np.ndarray, sit_anchor_pos: np.ndarray, facing_yaw: float, seat_height: float,
             rng: np.random.Generator, foot_min: float = SEATED_FOOT_MIN,
             hold: tuple[float, float] = SEATED_HOLD) -> MotionPiece:
    """Turn, step in front of the seat and sit so the pelvis lands on ``sit_anchor_pos`` (3,) facing
    ``facing_yaw`` (rad); ends after U(``hold``) s seated (default 0.8-1.4 s, the clip's own seated
    frames; beyond them its last seated frame is held, breathing). Events: "seated". ``seat_height`` (m) is the
    seat surface, 0.40-0.75 m; the anchor must be 0-0.3 m above it (the scene format puts it 0.1 m
    above); the seated stance follows from the anchor's height, the ankles at least ``foot_min`` (m)
    in front of the hips (a seat whose front reaches the floor needs them beyond its front face)."""
    anchor = np.asarray(sit_anchor_pos, dtype=np.float64)
    if not 0.0 <= anchor[2] - seat_height <= 0.3:
        raise ValueError(f"sit anchor at z={anchor[2]:.2f} m is not 0-0.3 m above the seat ({seat_height:.2f} m): "
                         "the anchor is the pelvis target, not the seat surface")
    start = fit_pose(start_pose)
    track, seated = _sit_track(start, anchor, float(facing_yaw), rng, rng.uniform(*hold), foot_min)
    pose = breathe(track.solve(), rng)
    return MotionPiece(pose.joints(), "sit_down", {"seated": seated}, source="cmu/113_15")


def stand_up(seated_pose: np.ndarray, rng: np.random.Generator) -> MotionPiece:
    """Rise from a seated pose over its own feet (113_15 rise). Events: "stand" (back on the feet)."""
    track, stand = _stand_track(fit_pose(seated_pose), rng, rng.uniform(0.3, 0.6))
    pose = breathe(track.solve(), rng)
    return MotionPiece(pose.joints(), "stand_up", {"stand": stand}, source="cmu/113_15")


# -- lie down / get up --------------------------------------------------------------------------

def _lie_rotation(head_yaw: float) -> np.ndarray:
    """Pelvis rotation lying on the back with the head toward head_yaw: body x up, body z toward the head."""
    return sk.yaw_matrix(head_yaw + np.pi) @ rot_y(-np.pi / 2)


def _plant_hand(pose: Pose, side: str, at: np.ndarray, pole: np.ndarray) -> None:
    """Arm IK (in place) putting the one-frame ``pose``'s ``side`` hand flat, palm down, with index1
    at ``at``; of the finger directions every 15 degrees about the vertical, the one that bends the
    wrist least."""
    yaws = np.radians(np.arange(0.0, 360.0, 15.0))
    along = np.stack([np.cos(yaws), np.sin(yaws), np.zeros_like(yaws)], axis=1)
    thumb = np.cross(_UP, along) if side == "right" else np.cross(along, _UP)  # palm down
    trial = pose.repeat(len(yaws))
    solve_arm(trial, side, np.repeat(at[None], len(yaws), 0), np.repeat(pole[None], len(yaws), 0),
              hand=hand_rotation(side, along, thumb))
    best = int(np.argmin(rotation_angle(trial.local[:, ARM[side][2]])))
    pose.local[0, list(ARM_BODIES[side])] = trial.local[best, list(ARM_BODIES[side])]


def _feet_follow_shins(track: _Track) -> _Track:
    """``track`` with each foot's rotation interpolated (eased) in its shin's frame between the
    track's first and last frames, so the ankles bend smoothly while the legs swing."""
    world = track.solve().fk()[0]
    shins = world[:, [LEG[s][1] for s in SIDES]]  # (N, 2, 3, 3)
    local = np.swapaxes(shins, -1, -2) @ track.feet
    n = len(track)
    w = np.broadcast_to(ease(np.arange(n) / max(n - 1, 1))[:, None], (n, 2))
    feet = shins @ slerp(np.broadcast_to(local[0], local.shape), np.broadcast_to(local[-1], local.shape), w)
    return _Track(track.pose, track.ankles, feet, track.poles)


def _pelvis_knee_poles(pose: Pose) -> np.ndarray:
    """Knee directions (N, 2, 3) forward and 30 degrees up in the pelvis frame, a little outward."""
    local = np.array([[1.0, 0.15, 0.55], [1.0, -0.15, 0.55]])
    return normalize(np.einsum("nij,kj->nki", pose.local[:, 0], local))


def _long_sit(seated: Pose, pelvis: np.ndarray, head_yaw: float, surface: float,
              rng: np.random.Generator, room: float | None = None) -> tuple[Pose, np.ndarray, np.ndarray]:
    """Sitting on the surface with the legs along it (toward head_yaw + pi), leaning back 20-25
    degrees on the hands planted behind: one-frame pose, ankles (2, 3), foot rotations (2, 3, 3).
    ``room`` (m along the legs from ``pelvis`` to the furniture, e.g. a sofa's arm; None: open):
    where the legs do not fit, the knees bend up and the feet stand flat within it (:func:`_feet_room`)."""
    yaw = head_yaw + np.pi
    out = seated[:1].copy()
    out.root[0] = pelvis
    out.local[0, 0] = sk.yaw_matrix(yaw) @ rot_y(-math.radians(rng.uniform(20.0, 25.0)))
    out.local[0, J["spine1"]] = rotvec_deg((0, 6, 0))
    out.local[0, [J["spine2"], J["spine3"], J["neck"]]] = np.eye(3)
    out.local[0, J["head"]] = rotvec_deg((0, 12, 0))
    fwd, left = _forward(yaw), _forward(yaw + np.pi / 2)
    for side in SIDES:
        sign = 1.0 if side == "left" else -1.0
        hand = pelvis - 0.2 * fwd + sign * 0.26 * left
        hand[2] = surface + 0.03
        _plant_hand(out, side, hand, -fwd + 0.5 * sign * left)
    along, flat = _feet_room(np.full(2, 0.8), np.zeros(2), room)
    ankles = pelvis + along[:, None] * fwd + np.array([[1.0], [-1.0]]) * 0.1 * left
    ankles[:, 2] = surface + (ANKLE_HEIGHT if flat else 0.07)
    feet = np.repeat((sk.yaw_matrix(yaw) @ (np.eye(3) if flat else rot_y(-math.radians(65.0))))[None], 2, 0)
    return out, ankles, feet


#: lying and long-sitting legs within a ``room``: how far the sole of a foot pointing up reaches past the
#: ankle, the toes of a foot standing flat (the humanoid's foot boxes), the gap kept to the furniture, the
#: shortest ankle distance (heels by the buttocks), m
SOLE_M, TOE_M, ROOM_MARGIN_M, MIN_ANKLE_M = 0.09, 0.21, 0.03, 0.3


def _feet_room(straight: np.ndarray, start: np.ndarray, room: float | None) -> tuple[np.ndarray, bool]:
    """Ankle distances (2,) along the legs and whether the feet stand flat, for legs whose straight
    ankle distance is ``straight`` (2,) m from points ``start`` (2,) m along the same line from the
    pelvis (the hips), with ``room`` m from the pelvis to the furniture (None: open). Straight when
    start + straight + SOLE_M fits within room - ROOM_MARGIN_M; else knees up, the feet flat, the
    toes (TOE_M past the ankle) at that line, no closer than MIN_ANKLE_M."""
    if room is None or float(np.max(start + straight)) + SOLE_M <= room - ROOM_MARGIN_M:
        return straight, False
    return np.clip(room - ROOM_MARGIN_M - TOE_M - start, MIN_ANKLE_M, straight), True


def _lying(start: Pose, anchor: np.ndarray, head_yaw: float, surface: float,
           rng: np.random.Generator, room: float | None = None) -> tuple[Pose, np.ndarray, np.ndarray]:
    """Lying on the back, pelvis on the anchor, head toward head_yaw, relaxed arms at the sides,
    legs almost straight — or, where they do not fit in ``room`` (m from the anchor toward the feet
    to the furniture, e.g. a two-seat sofa's arm; None: open), knees up with the feet flat on the
    surface (:func:`_feet_room`): one-frame pose, ankles (2, 3), foot rotations (2, 3, 3)."""
    out = _neutral(start)
    out.root[0] = anchor
    out.local[0, 0] = _lie_rotation(head_yaw) @ rotvec_deg(rng.normal(0.0, 2.0, 3))
    out.local[0, [J["spine1"], J["spine2"], J["spine3"], J["neck"]]] = np.eye(3)
    out.local[0, J["head"]] = rotvec_deg((0, rng.uniform(12.0, 20.0), 0))
    for side, sign in (("left", 1.0), ("right", -1.0)):
        sh = ARM[side][0]
        out.local[0, sh] = rotvec_deg((sign * 8.0, 0, 0)) @ out.local[0, sh]  # arms a little away from the body
    hips = anchor + OFFSETS[[LEG[s][0] for s in SIDES]] @ out.local[0, 0].T
    down = -_forward(head_yaw)
    reach = 0.975 * (np.linalg.norm(OFFSETS[J["left_knee"]]) + np.linalg.norm(OFFSETS[J["left_ankle"]]))
    dz = hips[:, 2] - (surface + 0.07)
    along, flat = _feet_room(np.sqrt(np.maximum(reach ** 2 - dz ** 2, 0.0)), (hips - anchor) @ down, room)
    ankles = hips + down * along[:, None]
    ankles[:, 2] = surface + (ANKLE_HEIGHT if flat else 0.07)
    feet = []
    for side, sign in (("left", 1.0), ("right", -1.0)):
        toe_out = rotvec_deg((0.0, 0.0, sign * rng.uniform(8.0, 15.0)))
        feet.append(sk.yaw_matrix(head_yaw + np.pi) @ toe_out if flat else
                    _lie_rotation(head_yaw) @ toe_out @ rot_y(math.radians(25.0)))
    return out, ankles, np.stack(feet)


def _swing(a_ank: np.ndarray, a_feet: np.ndarray, b_ank: np.ndarray, b_feet: np.ndarray, pelvis: np.ndarray,
           surface: float, edge: np.ndarray, out: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ankle path (n, 2, 3) and foot rotations (n, 2, 3, 3) lifting the feet from the floor (a) onto
    the surface (b) while the pelvis follows ``pelvis`` (n, 3) (its first and last frames belong to
    a and b). Horizontally each ankle swings on an arc about the pelvis: its polar angle turns from
    20 % of the time on, its radius (the legs extending) grows over the first 60 %. It rises to
    0.1 m above the surface in the first half; wherever it is less than 0.05 m outside ``edge`` (the
    sitting pelvis; ``out`` is the horizontal unit vector off the surface) it stays at least 0.08 m
    above the surface, easing down to the floor 0.05-0.17 m outside."""
    n = len(pelvis)
    t = np.arange(1, n + 1) / n
    hor, reach = ease((t - 0.2) / 0.8)[:, None], ease(t / 0.6)[:, None]
    rel0, rel1 = (a_ank - pelvis[0])[:, :2], (b_ank - pelvis[-1])[:, :2]
    ang0, ang1 = np.arctan2(rel0[:, 1], rel0[:, 0]), np.arctan2(rel1[:, 1], rel1[:, 0])
    ang = ang0 + _wrap(ang1 - ang0) * hor
    rad = np.linalg.norm(rel0, axis=1) + (np.linalg.norm(rel1, axis=1) - np.linalg.norm(rel0, axis=1)) * reach
    ank = np.empty((n, 2, 3))
    ank[..., 0] = pelvis[:, None, 0] + rad * np.cos(ang)
    ank[..., 1] = pelvis[:, None, 1] + rad * np.sin(ang)
    top = surface + 0.10
    rise = ease(t / 0.5)
    z = a_ank[:, 2] + (top - a_ank[:, 2]) * rise[:, None]
    settle = ease((t - 0.6) / 0.4)[:, None]
    ank[..., 2] = z + (b_ank[:, 2] - top) * settle
    outside = (ank[..., :2] - edge[:2]) @ out[:2]
    floor = ANKLE_HEIGHT + (surface + 0.08 - ANKLE_HEIGHT) * (1.0 - ease((outside - 0.05) / 0.12))
    ank[..., 2] = np.maximum(ank[..., 2], floor)
    w = np.broadcast_to(ease(t)[:, None], (n, 2))
    feet = slerp(np.broadcast_to(a_feet, (n, 2, 3, 3)), np.broadcast_to(b_feet, (n, 2, 3, 3)), w)
    return ank, feet


def _onto_surface(seated: Pose, seated_feet: tuple[np.ndarray, np.ndarray, np.ndarray], anchor: np.ndarray,
                  head_yaw: float, surface: float, rng: np.random.Generator,
                  room: float | None = None) -> tuple[_Track, int]:
    """From sitting on the edge: swing the legs up into a long sit, lie back onto the anchor, hold
    (the legs within ``room``, :func:`_lying`). Returns the track (without the seated frame) and the
    first lying frame within it."""
    ankles0, feet0, poles0 = seated_feet
    mid = seated.root[0] + 0.4 * (anchor - seated.root[0])
    mid[2] = surface + SIT_ABOVE + 0.02
    ls, ls_ank, ls_feet = _long_sit(seated, mid, head_yaw, surface, rng, _room_from(room, anchor, mid, head_yaw))
    lie, lie_ank, lie_feet = _lying(seated, anchor, head_yaw, surface, rng, room)
    n_a = _frames(1.3 * _jitter(rng))
    out = _forward(float(sk.heading(seated.joints()[0])))
    swing_pose = transition(seated, ls, n_a)
    a_ank, a_feet = _swing(ankles0, feet0, ls_ank, ls_feet, np.concatenate([seated.root, swing_pose.root[1:]]),
                           surface, seated.root[0], out)
    w = ease(np.arange(1, n_a + 1) / _frames(0.3))[:, None, None]
    swing = _feet_follow_shins(_Track(swing_pose, a_ank, a_feet,
                                      normalize(poles0 + (_pelvis_knee_poles(swing_pose) - poles0) * w)))
    n_b = _frames(1.2 * _jitter(rng))
    w = ease(np.arange(1, n_b + 1) / n_b)[:, None, None]
    b_ank = ls_ank + (lie_ank - ls_ank) * w
    b_feet = slerp(np.broadcast_to(ls_feet, (n_b, 2, 3, 3)), np.broadcast_to(lie_feet, (n_b, 2, 3, 3)),
                   np.broadcast_to(w[..., 0], (n_b, 2)))
    back_pose = transition(ls, lie, n_b)
    back = _Track(back_pose, b_ank, b_feet, _pelvis_knee_poles(back_pose))
    hold = _Track.planted(lie.repeat(_frames(rng.uniform(1.0, 1.5))), lie_ank, lie_feet, _pelvis_knee_poles(lie)[0])
    return _Track.cat([swing, back, hold]), n_a + n_b - 1


def _room_from(room: float | None, anchor: np.ndarray, at: np.ndarray, head_yaw: float) -> float | None:
    """``room`` (m toward the feet from ``anchor``) measured from ``at`` instead (both (3,))."""
    return None if room is None else room + float((np.asarray(at) - anchor)[:2] @ _forward(head_yaw)[:2])


def _edge_side(anchor: np.ndarray, head_yaw: float, toward: np.ndarray) -> float:
    """Yaw of the horizontal direction, perpendicular to the lying body, on the side of ``toward``."""
    left = head_yaw + np.pi / 2
    return left if float((toward - anchor)[:2] @ _forward(left)[:2]) >= 0 else left + np.pi


def _edge_offset(anchor: np.ndarray, side_yaw: float, standing: np.ndarray) -> float:
    """Distance (m) from a lie anchor to the sitting spot on the edge for a character standing at
    ``standing`` beside the surface: its distance along ``side_yaw`` less the 0.35 m the seated feet
    reach out, within EDGE_OFFSET_RANGE."""
    d = float((standing - anchor)[:2] @ _forward(side_yaw)[:2])
    return float(np.clip(d - 0.35, *EDGE_OFFSET_RANGE))


def lie_down(start_pose: np.ndarray, lie_anchor_pos: np.ndarray, head_yaw: float, surface_height: float,
             rng: np.random.Generator, edge_offset: float | None = None, room: float | None = None) -> MotionPiece:
    """Sit on the edge ``edge_offset`` m beside the anchor on the start's side (None: from where the
    start stands, see :func:`_edge_offset`), swing the legs up, lie back with the pelvis on
    ``lie_anchor_pos`` and the head toward ``head_yaw``; the legs straight, or knees up where they do
    not fit in ``room`` (m from the anchor toward the feet to the furniture: ``seating.lie_room``;
    None: open). Events: "lying"."""
    start = fit_pose(start_pose)
    anchor = np.asarray(lie_anchor_pos, dtype=np.float64)
    side = _edge_side(anchor, head_yaw, start.root[0])
    if edge_offset is None:
        edge_offset = _edge_offset(anchor, side, start.root[0])
    seat = anchor + edge_offset * _forward(side)
    seat[2] = surface_height + SIT_ABOVE
    sit, _ = _sit_track(start, seat, side, rng, rng.uniform(0.3, 0.6))
    seated = sit.solve()[-1]
    feet = (sit.ankles[-1], sit.feet[-1], sit.poles[-1])
    onto, lying = _onto_surface(seated, feet, anchor, head_yaw, surface_height, rng, room)
    pose = breathe(_Track.cat([sit, onto]).solve(), rng)
    return MotionPiece(pose.joints(), "lie_down", {"lying": len(sit) + lying}, source="cmu/113_15+procedural")


def get_up(lying_pose: np.ndarray, surface_height: float, rng: np.random.Generator,
           toward: np.ndarray | None = None, edge_offset: float | None = None, room: float | None = None) -> MotionPiece:
    """From lying on the back: sit up into a long sit (its legs within ``room``, m from the lying
    pelvis toward the feet to the furniture, as in :func:`lie_down`), swing the legs off the side
    facing ``toward`` (a floor point (2,) or (3,), e.g. where the character stood before lying down;
    None: the body's right), sit on the edge ``edge_offset`` m from the pelvis (None: from ``toward``
    as in :func:`lie_down`, else 0.35 m) and stand up (113_15 rise). Events: "stand"."""
    lying = fit_pose(lying_pose)
    j = lying.joints()[0]
    spine = j[J["neck"]] - j[0]
    head_yaw = math.atan2(spine[1], spine[0])
    anchor = lying.root[0]
    body_right = -lying.local[0, 0][:, 1]
    if toward is None:
        edge_yaw = math.atan2(body_right[1], body_right[0])
    else:
        toward = np.array([toward[0], toward[1], 0.0])
        edge_yaw = _edge_side(anchor, head_yaw, toward)
    if edge_offset is None:
        edge_offset = 0.35 if toward is None else _edge_offset(anchor, edge_yaw, toward)
    seat_pos = anchor + edge_offset * _forward(edge_yaw)
    seat_pos[2] = surface_height + SIT_ABOVE
    seat = _seat(seat_pos, edge_yaw, rng)
    ph = _sit_phases()
    seated = seat.clip[(ph.s0 + ph.s1) // 2]  # upright, mid-seated
    seated.root[0] = seat_pos + (seated.root[0] - seat.clip.root[ph.s0])
    seated = _hands_on_thighs(seated, seat.ankles, seat.feet, rng)
    # the reverse of lying down: lying -> long sit -> legs swung off the edge -> seated
    lie_ank, lie_feet, lie_poles = _feet_of(lying)
    mid = anchor + 0.6 * (seat_pos - anchor)
    mid[2] = surface_height + SIT_ABOVE + 0.02
    ls, ls_ank, ls_feet = _long_sit(seated, mid, head_yaw, surface_height, rng, _room_from(room, anchor, mid, head_yaw))
    n_b = _frames(1.2 * _jitter(rng))
    w = ease(np.arange(1, n_b + 1) / n_b)[:, None, None]
    b_ank = lie_ank + (ls_ank - lie_ank) * w
    b_feet = slerp(np.broadcast_to(lie_feet, (n_b, 2, 3, 3)), np.broadcast_to(ls_feet, (n_b, 2, 3, 3)),
                   np.broadcast_to(w[..., 0], (n_b, 2)))
    up_pose = transition(lying, ls, n_b)
    w = ease(np.arange(1, n_b + 1) / _frames(0.3))[:, None, None]
    sit_up = _Track(up_pose, b_ank, b_feet, normalize(lie_poles + (_pelvis_knee_poles(up_pose) - lie_poles) * w))
    n_a = _frames(1.3 * _jitter(rng))
    seated_pose = transition(ls, seated, n_a)
    path = np.concatenate([seated_pose.root[::-1], ls.root])[1:]  # the seated -> long sit pelvis path
    a_ank, a_feet = _swing(seat.ankles, seat.feet, ls_ank, ls_feet, path, surface_height, seat_pos,
                           _forward(edge_yaw))
    a_ank = np.concatenate([seat.ankles[None], a_ank])[::-1][1:]  # played backwards, ending on the floor
    a_feet = np.concatenate([seat.feet[None], a_feet])[::-1][1:]
    w = ease((np.arange(1, n_a + 1) - (n_a - _frames(0.3))) / _frames(0.3))[:, None, None]
    knees = _pelvis_knee_poles(seated_pose)
    knees = normalize(knees + (_foot_pole(seat.feet) - knees) * w)
    off = _feet_follow_shins(_Track(seated_pose, a_ank, a_feet, knees))
    first = _Track.cat([_Track.planted(lying, lie_ank, lie_feet, lie_poles), sit_up, off])
    solved = first.solve()
    stand, stand_at = _stand_track(solved[-1], rng, rng.uniform(0.3, 0.6))
    pose = breathe(Pose.cat([solved, stand.solve()[1:]]), rng)
    return MotionPiece(pose.joints(), "get_up", {"stand": len(solved) + stand_at - 1},
                       source="cmu/113_15+procedural")


# -- reach, pick up, put down -------------------------------------------------------------------

#: the body bends until the shoulder is within this fraction of the arm's length of the target
BEND_REACH = 0.85
#: comfortable hand position in front of the feet when reaching upright (m, body frame)
REACH_FORWARD, REACH_SIDE = 0.42, 0.16
#: largest mean speed (m/s) of the index finger from the standing pose to the contact
REACH_SPEED = 0.8
#: with a scene SDF: extra stance distances (m) tried behind the usual one, and the contact skin
#: depth (depth sum over the skin points, m) a stance may have and be taken at once
STANCE_BACK = (0.0, 0.07, 0.14, 0.21)
STANCE_OK = 0.3
#: elbow swivels (degrees about the shoulder-target axis) and extra downward hand tilts (degrees)
#: tried at a contact, and their costs (depth-sum m at 90 degrees of swivel, at 50 degrees of tilt)
SWIVELS = (0.0, -25.0, 25.0, -50.0, 50.0, -80.0, 80.0)
TILTS = (0.0, 30.0)
SWIVEL_COST, TILT_COST = 0.3, 0.2
#: vertical arcs (m) tried for a hand's path to and from a contact when the arm would pass through
#: furniture, and their cost (mean depth-sum m per 0.1 m of arc)
LIFTS = (0.06, 0.12, 0.2, 0.3)
LIFT_COST = 0.1
#: weight of a path's deepest frame against its mean in that choice
PEAK_SHARE = 0.1
#: cost (mean depth-sum m) of letting the free arm hang instead of the clip's
HANG_COST = 0.1
#: where a picked-up object is carried (index1 target, m, body frame: forward, out to the hand's
#: side, up), tried in order with a scene SDF
CARRY_AT = ((0.30, 0.19, 0.95), (0.24, 0.23, 1.0), (0.17, 0.27, 1.02), (0.30, 0.19, 1.12))


@dataclass
class _Reach:
    """A reach whose last frame is the contact: steps (maybe none), then the bend-and-reach part."""

    steps: _Track | None
    body: _Track  # from the standing pose on the final stance to the contact
    bent: bool  # whether the 111_18 bend was used

    def track(self) -> _Track:
        return self.body if self.steps is None else _Track.cat([self.steps, self.body.sub(1)])


def _grasp_rotation(side: str, shoulder: np.ndarray, target: np.ndarray, extra_tilt: float = 0.0) -> np.ndarray:
    """Hand rotation (3, 3) for a side grasp: fingers toward the target from the shoulder, tilted down
    up to 60 degrees for low targets (plus ``extra_tilt`` degrees, at most 80 in all), thumb up."""
    d = target - shoulder
    horiz = normalize(np.array([d[0], d[1], 0.0]))
    tilt = math.radians(min(float(np.clip((1.0 - target[2]) * 70.0, 0.0, 60.0)) + extra_tilt, 80.0))
    along = math.cos(tilt) * horiz - math.sin(tilt) * _UP
    return hand_rotation(side, along, _UP)


def _elbow_pole(side: str, yaw: float, target_height: float, shoulder_height: float) -> np.ndarray:
    """Elbow direction (3,): down, out and back for targets below the shoulder, out for ones above."""
    fwd, left = _forward(yaw), _forward(yaw + np.pi / 2)
    out = left if side == "left" else -left
    high = float(np.clip((target_height - shoulder_height + 0.2) / 0.4, 0.0, 1.0))
    low_pole = 0.5 * out - 0.3 * fwd - 0.8 * _UP
    high_pole = 0.9 * out - 0.3 * fwd - 0.2 * _UP
    return normalize(low_pole + (high_pole - low_pole) * high)


def _lean_to(pose: Pose, side: str, target: np.ndarray, hand: np.ndarray) -> np.ndarray:
    """Local rotations (3, 3, 3) of spine1..3 bending the chest of the one-frame ``pose`` toward
    ``target`` (each body turns a third of the angle gap / shoulder radius about its own joint, up to
    6 rounds) until the wrist target is within 97 % of the arm's reach."""
    sh, el, wr, ix = ARM[side]
    reach = 0.97 * (np.linalg.norm(OFFSETS[el]) + np.linalg.norm(OFFSETS[wr]))
    wrist_target = target - hand @ OFFSETS[ix]
    spine = [J["spine1"], J["spine2"], J["spine3"]]
    work = pose[:1].copy()
    for _ in range(6):
        world, joints = work.fk()
        gap = np.linalg.norm(wrist_target - joints[0, sh]) - reach
        if gap <= 0.0:
            break
        base = joints[0, J["spine1"]]
        a, b = joints[0, sh] - base, wrist_target - base
        axis = normalize(np.cross(a, b))
        angle = min(gap / max(np.linalg.norm(a), 1e-6), math.radians(15.0))
        step = rotvec_deg(np.degrees(axis * angle / 3.0))
        for b_ in spine:
            parent = world[0, sk.PARENTS[b_]]
            work.local[0, b_] = parent.T @ step @ parent @ work.local[0, b_]
            world, joints = work.fk()
    return work.local[0, spine]


def _stances(start: Pose, target: np.ndarray, side: str, sdf: SDF | None) -> list[_Stance]:
    """Stances to reach ``target`` from: the start's own when the target is in front of it, then
    (with a scene SDF, or when the target is not in front) facing the target with the feet's centre
    REACH_FORWARD (less 6 cm for low targets) + b behind it, b in STANCE_BACK (only b = 0 without
    an SDF)."""
    sign = 1.0 if side == "left" else -1.0
    ankles0, feet0, poles0 = _feet_of(start)
    c0 = ankles0.mean(axis=0)
    yaw0 = float(sk.heading(start.joints()[0]))
    local = sk.yaw_matrix(-yaw0) @ (target - c0)
    far = 0.75 if target[2] < 1.0 else 0.55
    out = []
    if 0.2 <= local[0] <= far and abs(local[1] - sign * REACH_SIDE) <= 0.35:
        out.append(_Stance(yaw0, ankles0, feet0, start[:1].copy(), poles0, moved=False))
        if sdf is None:
            return out
    d = target - c0
    yaw1 = math.atan2(d[1], d[0])
    ahead = REACH_FORWARD - 0.06 * float(np.clip((0.8 - target[2]) / 0.7, 0.0, 1.0))
    for back in (STANCE_BACK if sdf is not None else STANCE_BACK[:1]):
        c1 = target - sk.yaw_matrix(yaw1) @ np.array([ahead + back, sign * REACH_SIDE, target[2]])
        ankles1 = c1 + (ankles0 - c0) @ sk.yaw_matrix(yaw1 - yaw0).T
        ankles1[:, 2] = ANKLE_HEIGHT
        feet1 = sk.yaw_matrix(_yaw_of(feet0) + _wrap(yaw1 - yaw0))
        out.append(_Stance(yaw1, ankles1, feet1, _reframe(start[:1], c0, yaw0, c1, yaw1), None, moved=True))
    return out


@dataclass
class _Stance:
    """Where a reach is made from: heading (rad), ankles (2, 3), foot rotations (2, 3, 3), the
    one-frame standing pose, knee poles (None: from the steps), whether the feet move there."""

    yaw: float
    ankles: np.ndarray
    feet: np.ndarray
    standing: Pose
    poles: np.ndarray | None
    moved: bool


def _arm_to(pose: Pose, side: str, target: np.ndarray, yaw: float, hand: np.ndarray | None,
            sdf: SDF | None) -> tuple[Pose, float, float]:
    """The one-frame ``pose`` with the ``side`` arm solved so index1 is on ``target``, the arm
    (elbow swivel about the shoulder-wrist axis, SWIVELS; with no given ``hand`` rotation, the
    side grasp tilted down by TILTS more) chosen to minimise skin depth + SWIVEL_COST (a / 90)^2 +
    TILT_COST (t / 50)^2 + 100 max(0, miss - 5 mm) (m; miss: index1 to target). Returns the pose,
    its skin depth P (m, :mod:`hsi_sim.corpus.clearance`) and its miss (m); without an SDF the
    default arm (no swivel, no extra tilt) and P = 0."""
    sh, _, _, ix = ARM[side]
    shoulder = pose.joints()[0, sh]
    pole = _elbow_pole(side, yaw, float(target[2]), float(shoulder[2]))
    tilts = TILTS if (sdf is not None and hand is None) else TILTS[:1]
    swivels = np.array(SWIVELS if sdf is not None else SWIVELS[:1])
    rots = [hand if hand is not None else _grasp_rotation(side, shoulder, target, t) for t in tilts]
    k = len(swivels) * len(rots)
    goal = pose.repeat(k)
    poles = np.tile(_cl.swivel(pole, shoulder, target, swivels), (len(rots), 1))
    hands = np.repeat(np.stack(rots), len(swivels), axis=0)
    solve_arm(goal, side, np.broadcast_to(target, (k, 3)), poles, hand=hands)
    joints = goal.joints()
    miss = np.linalg.norm(joints[:, ix] - target, axis=1)
    if sdf is None:
        return goal[:1], 0.0, float(miss[0])
    depth = _cl.skin_depth(joints, sdf)
    cost = (depth + SWIVEL_COST * (np.tile(swivels, len(rots)) / 90.0) ** 2
            + TILT_COST * (np.repeat(np.array(tilts), len(swivels)) / 50.0) ** 2 + 100.0 * np.maximum(miss - 0.005, 0.0))
    i = int(np.argmin(cost))
    return goal[i: i + 1], float(depth[i]), float(miss[i])


def _clear_arm_path(pose: Pose, side: str, w: np.ndarray, sdf: SDF | None) -> Pose:
    """``pose`` (n frames), whose ``side`` arm moves with progress ``w`` (n,) between two ends, with
    that hand's path raised where the arm would pass through the scene: the index1 path q(t) becomes
    q(t) + h sin(pi w(t)) z (ends kept), h the one of 0 and LIFTS with the least mean + PEAK_SHARE x max arm skin depth + LIFT_COST h / 0.1 (m),
    the arm re-solved by IK with each frame's hand rotation."""
    if sdf is None:
        return pose
    arm = _cl.arm_bodies(side)

    def cost(p: Pose) -> float:  # on every other frame
        d = _cl.skin_depth(p.joints()[::2], sdf, arm)
        return float(d.mean() + PEAK_SHARE * d.max())

    best = cost(pose)
    if best <= 0.01:
        return pose
    world, joints = pose.fk()
    sh, el, wr, ix = ARM[side]
    # elbow side: its offset from the shoulder-wrist line, the default pole taking over where the
    # arm is straight (that offset vanishes), smoothed so the elbow cannot flip between frames
    yaw = sk.heading(joints)
    default = np.stack([_elbow_pole(side, float(y), float(q[2]), float(b[2]))
                        for y, q, b in zip(yaw, joints[:, ix], joints[:, sh])])
    pole = gaussian_filter1d(joints[:, el] - 0.5 * (joints[:, sh] + joints[:, wr]) + 0.03 * default, 2.0,
                             axis=0, mode="nearest")
    env = np.sin(np.pi * np.clip(w, 0.0, 1.0))[:, None]
    out = pose
    for h in LIFTS:
        trial = pose.copy()
        solve_arm(trial, side, joints[:, ix] + h * env * _UP, pole, hand=world[:, wr])
        depth = cost(trial)
        if depth + LIFT_COST * h / 0.1 < best:
            out, best = trial, depth + LIFT_COST * h / 0.1
        if depth <= 0.01:  # higher arcs cost more and cannot do better
            break
    return out


def _free_arm(body: Pose, side: str, sdf: SDF | None) -> Pose:
    """``body`` (n frames) with the arm that does not reach (the other one than ``side``) let hang
    straight down (index1 at 0.95 of the arm's length below the shoulder, a little out and back),
    eased in over 0.4 s, where the clip's arm is inside the scene and hanging is less deep by more
    than HANG_COST (mean depth-sum, m)."""
    other = "right" if side == "left" else "left"
    if sdf is None:
        return body
    arm = _cl.arm_bodies(other)
    base = float(_cl.skin_depth(body.joints(), sdf, arm).mean())
    if base <= 0.01:
        return body
    sign = 1.0 if other == "left" else -1.0
    joints = body.joints()
    sh, el, wr, ix = ARM[other]
    length = 0.95 * (np.linalg.norm(OFFSETS[el]) + np.linalg.norm(OFFSETS[wr]) + np.linalg.norm(OFFSETS[ix]))
    yaw = sk.heading(joints)
    fwd = np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], axis=1)
    out_dir = sign * np.stack([-np.sin(yaw), np.cos(yaw), np.zeros_like(yaw)], axis=1)
    down = normalize(-_UP + 0.12 * out_dir - 0.08 * fwd)
    hang = body.copy()
    solve_arm(hang, other, joints[:, sh] + length * down, normalize(out_dir - fwd),
              hand=hand_rotation(other, down, fwd))
    n = len(body)
    w = ease(np.arange(n) / _frames(0.4))
    bodies = list(ARM_BODIES[other])
    hang.local[:, bodies] = slerp(body.local[:, bodies], hang.local[:, bodies], w[:, None])
    if float(_cl.skin_depth(hang.joints(), sdf, arm).mean()) + HANG_COST < base:
        return hang
    return body


def _bend_reach(stance: _Stance, target: np.ndarray, side: str, jitter: float, hand: np.ndarray | None,
                sdf: SDF | None) -> tuple[Pose, np.ndarray, int, float]:
    """From ``stance``'s standing pose to the contact: the 111_18 bend as deep as needed, the
    spine's lean, the arm (:func:`_arm_to`); returns the body (n frames), the arm's progress (n,),
    the bend depth k and a score: the contact's skin depth plus the mean skin depth of every third
    frame plus 100 x the miss beyond 5 mm (m; 0 without an SDF).

    Bend depth: the first frame of the clip's descent (down to its usable bottom) whose shoulder,
    placed on the stance, is within BEND_REACH of the arm's length of the target, else the frame
    nearest to it; none if that is not 2 cm nearer than standing. The spine leans the rest."""
    sh, el, wr, ix = ARM[side]
    standing, yaw1 = stance.standing, stance.yaw
    c1 = stance.ankles.mean(axis=0)
    d0, bottom = _bend_phases()
    bend = _on_floor(_clip(PICK_CLIP), d0)[d0: bottom + 1]
    cj = bend[0].joints()[0]
    clip = _reframe(bend, cj[list(sk.ANKLES)].mean(axis=0), float(sk.heading(cj)), c1, yaw1)
    shoulders = clip.joints()[:, sh]
    shoulders += standing.joints()[0, sh] - shoulders[0]  # the bend's shoulder path from the start's
    arm = BEND_REACH * (np.linalg.norm(OFFSETS[el]) + np.linalg.norm(OFFSETS[wr]) + np.linalg.norm(OFFSETS[ix]))
    dist = np.linalg.norm(shoulders - target, axis=1)
    near = np.flatnonzero(dist <= arm)
    k = int(near[0]) if len(near) else int(np.argmin(dist))
    if dist[0] - dist[k] < 0.02:  # bending does not bring the shoulder closer (targets up high)
        k = 0
    n = _frames(np.clip(0.7 + 0.6 * k / max(bottom - d0, 1), 0.7, 1.3) * jitter)
    # a farther hand takes longer: index1's mean speed at most REACH_SPEED (m/s)
    travel = float(np.linalg.norm(target - standing.joints()[0, ix]))
    n = max(n, _frames(travel / REACH_SPEED * jitter))
    if k > 0:
        body = resample(clip[: k + 1], n)
        body = blend(body, standing.repeat(n), 1.0 - ease(np.arange(n) / _frames(0.4)))
    else:
        body = standing.repeat(n)
    contact = body[-1]
    rot = hand if hand is not None else _grasp_rotation(side, contact.joints()[0, sh], target)
    spine = [J["spine1"], J["spine2"], J["spine3"]]
    lean = _lean_to(contact, side, target, rot)
    w = ease(np.arange(n) / max(n - 1, 1))
    eye = np.broadcast_to(np.eye(3), (n, 3, 3))
    for i, b in enumerate(spine):
        delta = np.broadcast_to(contact.local[0, b].T @ lean[i], (n, 3, 3))
        body.local[:, b] = body.local[:, b] @ slerp(eye, delta, w)
    arm_goal, depth, miss = _arm_to(body[-1], side, target, yaw1, hand, sdf)
    bodies = list(ARM_BODIES[side])
    lag = min(4, n // 4)
    wa = ease((np.arange(n) - lag) / max(n - 1 - lag, 1))
    body.local[:, bodies] = slerp(np.broadcast_to(standing.local[0, bodies], (n, 3, 3, 3)),
                                  np.broadcast_to(arm_goal.local[0, bodies], (n, 3, 3, 3)), wa[:, None])
    if sdf is not None:  # the way there counts as much as the contact
        depth += float(_cl.skin_depth(body.joints()[::3], sdf).mean())
    return body, wa, k, depth + 100.0 * max(miss - 0.005, 0.0)


def _reach(start: Pose, target: np.ndarray, side: str, rng: np.random.Generator,
           hand: np.ndarray | None = None, sdf: SDF | None = None) -> _Reach:
    """Steps (when the target is not in front, or the body would be inside the furniture there),
    the 111_18 bend as deep as needed, and the arm to the target with the hand rotation ``hand``
    (default: a side grasp); index1 is on ``target`` at the last frame.

    With a scene ``sdf`` the stances of :func:`_stances` are tried in order and the first whose
    score (:func:`_bend_reach`: contact plus mean skin depth, m) is at most STANCE_OK is taken,
    else the least one; the arm at the contact is chosen against the SDF (:func:`_arm_to`), the free
    arm hangs where the clip's would be inside (:func:`_free_arm`) and the hand's path is raised
    over what it would pass through (:func:`_clear_arm_path`)."""
    jitter = _jitter(rng)
    best: tuple[float, _Stance, Pose, np.ndarray, int] | None = None
    for stance in _stances(start, target, side, sdf):
        body, wa, k, depth = _bend_reach(stance, target, side, jitter, hand, sdf)
        if best is None or depth < best[0] - 1e-9:
            best = (depth, stance, body, wa, k)
        if depth <= STANCE_OK:
            break
    assert best is not None
    _, stance, body, wa, k = best
    body = _clear_arm_path(_free_arm(body, side, sdf), side, wa, sdf)
    steps, poles = None, stance.poles
    if stance.moved:
        steps = _step_track(start, stance.standing, stance.ankles, stance.feet, rng)
        poles = steps.poles[-1]
    return _Reach(steps, _Track.planted(body, stance.ankles, stance.feet, poles), k > 0)


def _back_up(reach: _Reach, side: str, arm_goal: Pose, rng: np.random.Generator, sdf: SDF | None = None) -> _Track:
    """After a contact: a short hold, then the reach's body motion played backwards (ending on the
    standing pose) while the ``side`` arm moves to its locals in the one-frame ``arm_goal`` (its
    hand's path raised over the scene, :func:`_clear_arm_path`); then a standing hold."""
    body = reach.body
    hold = body.sub(len(body) - 1).pose.repeat(_frames(rng.uniform(0.25, 0.45)))
    n = _frames(len(body) / FPS * _jitter(rng))
    back = resample(Pose(body.pose.root[::-1].copy(), body.pose.local[::-1].copy()), n)
    arm = list(ARM_BODIES[side])
    w = ease(np.arange(1, n + 1) / n)
    back.local[:, arm] = slerp(np.broadcast_to(body.pose.local[-1, arm], (n, 3, 3, 3)),
                               np.broadcast_to(arm_goal.local[0, arm], (n, 3, 3, 3)), w[:, None])
    back = _clear_arm_path(back, side, w, sdf)
    rest = back[-1].repeat(_frames(rng.uniform(0.3, 0.5)))
    ankles, feet, poles = body.ankles[-1], body.feet[-1], body.poles[-1]
    return _Track.planted(Pose.cat([hold, back, rest]), ankles, feet, poles)


def _quiet(n: int, around: int, seconds: float = 0.4) -> np.ndarray:
    """Breathing envelope (n,): ramps in over 0.5 s, fades out at the end, and is 0 within ``seconds``
    of the frame ``around`` (a hand in contact stays on its target)."""
    t = np.arange(n)
    env = ease(t / _frames(0.5)) * ease((n - 1 - t) / _frames(0.5))
    return env * ease((np.abs(t - around) - _frames(seconds * 0.5)) / _frames(seconds))


def _hand_frames(pose: Pose, side: str) -> tuple[np.ndarray, np.ndarray]:
    """World rotations (N, 3, 3) and positions (N, 3) of the ``side`` hand body (the wrist joint)."""
    world, joints = pose.fk()
    wr = ARM[side][2]
    return world[:, wr], joints[:, wr]


def _follow(pose: Pose, side: str, object_pose: np.ndarray, attach: int, release: int | None = None) -> np.ndarray:
    """Object poses (N, 7) (position, quaternion w x y z): static before ``attach``, rigid to the hand
    from ``attach`` (T_obj(t) = T_hand(t) T_hand(attach)^-1 T_obj), static again after ``release``."""
    rot_h, pos_h = _hand_frames(pose, side)
    obj_rot = quat_to_matrix(np.asarray(object_pose[3:], dtype=np.float64))
    rel_rot = rot_h[attach].T @ obj_rot
    rel_pos = rot_h[attach].T @ (np.asarray(object_pose[:3]) - pos_h[attach])
    rot = rot_h @ rel_rot
    pos = pos_h + rot_h @ rel_pos
    n = len(pose)
    end = n if release is None else release + 1
    out = np.repeat(np.asarray(object_pose, dtype=np.float64)[None], n, 0)
    out[attach:end, :3] = pos[attach:end]
    out[attach:end, 3:] = matrix_to_quat(rot[attach:end])
    if release is not None:
        out[end:] = out[release]
    return out


def reach(start_pose: np.ndarray, target: np.ndarray, hand: str, rng: np.random.Generator,
          sdf: SDF | None = None) -> MotionPiece:
    """Reach the ``hand`` ("right"/"left") index finger to ``target`` (3,) (0.05-1.6 m high), hold,
    and come back to standing; stance and arm chosen against the scene's ``sdf`` if given
    (:func:`_reach`). Events: "contact_<hand>"."""
    start = fit_pose(start_pose)
    target = np.asarray(target, dtype=np.float64)
    r = _reach(start, target, hand, rng, sdf=sdf)
    track = r.track()
    contact = len(track) - 1
    standing = r.body.pose[:1]
    back = _back_up(r, hand, standing, rng, sdf)
    pose = _Track.cat([track, back]).solve()
    pose = breathe(pose, rng, _quiet(len(pose), contact))
    source = "cmu/111_18" if r.bent else "procedural"
    return MotionPiece(pose.joints(), "reach", {f"contact_{hand}": contact}, source=source)


def pick_up(start_pose: np.ndarray, object_pose: np.ndarray, grasp_point: np.ndarray | None, hand: str,
            rng: np.random.Generator, object_name: str = "object", sdf: SDF | None = None) -> MotionPiece:
    """Reach the ``hand`` index finger to ``grasp_point`` (3,) (default: the object's position), grasp,
    and stand up carrying the object in front at waist height; ``object_pose`` (7,) follows the hand
    rigidly from the contact frame. With the scene's ``sdf`` the stance, the arm at the grasp and
    the carry position (CARRY_AT, the first whose arm is out of the scene, else the least deep)
    are chosen against it. Events: "contact_<hand>"."""
    start = fit_pose(start_pose)
    object_pose = np.asarray(object_pose, dtype=np.float64)
    target = object_pose[:3] if grasp_point is None else np.asarray(grasp_point, dtype=np.float64)
    r = _reach(start, target, hand, rng, sdf=sdf)
    track = r.track()
    contact = len(track) - 1
    standing = r.body.pose[:1]
    origin, yaw = body_frame(standing)
    sign = 1.0 if hand == "left" else -1.0
    noise = rng.normal(0.0, 0.015, 3)
    world, _ = r.body.pose[-1].fk()
    pole = _elbow_pole(hand, float(sk.heading(standing.joints()[0])), 0.95, 1.4)
    carry, best_depth = standing, math.inf
    for fwd, side, up in (CARRY_AT if sdf is not None else CARRY_AT[:1]):
        trial = standing.copy()
        at = origin + yaw @ np.array([fwd, sign * side, up]) + noise
        solve_arm(trial, hand, at[None], pole[None], hand=world[:, ARM[hand][2]])
        depth = float(_cl.skin_depth(trial.joints(), sdf, _cl.arm_bodies(hand))[0]) if sdf is not None else 0.0
        if depth < best_depth - 1e-9:
            carry, best_depth = trial, depth
        if depth <= 0.05:
            break
    back = _back_up(r, hand, carry, rng, sdf)
    pose = _Track.cat([track, back]).solve()
    pose = breathe(pose, rng, _quiet(len(pose), contact))
    source = "cmu/111_18" if r.bent else "procedural"
    return MotionPiece(pose.joints(), "pick_up", {f"contact_{hand}": contact}, object_name,
                       _follow(pose, hand, object_pose, contact), source)


def put_down(start_pose: np.ndarray, object_pose: np.ndarray, place_target: np.ndarray, hand: str,
             rng: np.random.Generator, object_name: str = "object", sdf: SDF | None = None) -> MotionPiece:
    """Set the object held in ``hand`` (pose (7,) at the start) down so its position lands on
    ``place_target`` (3,), upright (its z axis turned onto world z), release, and stand with the arm
    relaxed; stance and elbow chosen against the scene's ``sdf`` if given. Events: "release_<hand>"."""
    start = fit_pose(start_pose)
    object_pose = np.asarray(object_pose, dtype=np.float64)
    rot_h, pos_h = _hand_frames(start, hand)
    obj_rot = quat_to_matrix(object_pose[3:])
    rel_pos = rot_h[0].T @ (object_pose[:3] - pos_h[0])
    release_rot = rotation_between(obj_rot[:, 2], _UP) @ rot_h[0]
    wrist = np.asarray(place_target, dtype=np.float64) - release_rot @ rel_pos
    target = wrist + release_rot @ OFFSETS[ARM[hand][3]]
    r = _reach(start, target, hand, rng, hand=release_rot, sdf=sdf)
    track = r.track()
    release = len(track) - 1
    relaxed = r.body.pose[:1].copy()
    arm = list(ARM_BODIES[hand])
    relaxed.local[0, arm] = _relaxed_arms()[arm]
    back = _back_up(r, hand, relaxed, rng, sdf)
    pose = _Track.cat([track, back]).solve()
    pose = breathe(pose, rng, _quiet(len(pose), release))
    source = "cmu/111_18" if r.bent else "procedural"
    return MotionPiece(pose.joints(), "put_down", {f"release_{hand}": release}, object_name,
                       _follow(pose, hand, object_pose, 0, release), source)


# -- in-place actions ---------------------------------------------------------------------------

@dataclass(frozen=True)
class HeldObject:
    """An object in a hand at the start of an action: name, world pose (7,) (position, quaternion
    w x y z), and the hand holding it."""

    name: str
    pose: np.ndarray
    hand: str = "right"


def _finish(pose: Pose, motion_type: str, source: str, held: HeldObject | None,
            rng: np.random.Generator) -> MotionPiece:
    """Breathe (faded in and out, so the action starts and ends on the start pose), legs already
    solved; the held object rides its hand."""
    n = len(pose)
    t = np.arange(n)
    env = ease(t / _frames(0.5)) * ease((n - 1 - t) / _frames(0.5))
    pose = breathe(pose, rng, env)
    if held is None:
        return MotionPiece(pose.joints(), motion_type, source=source)
    follow = _follow(pose, held.hand, np.asarray(held.pose, dtype=np.float64), 0)
    return MotionPiece(pose.joints(), motion_type, object_name=held.name, object_pose=follow, source=source)


Script = Callable[[np.random.Generator], list[tuple[str, float, float]]]


def _procedural(script: Script, motion_type: str, hand: str | None, start_pose: np.ndarray,
                rng: np.random.Generator, held_object: HeldObject | None = None) -> MotionPiece:
    """Key poses of ``script`` (key name, transition s, hold s; times jittered, scaled down to fit
    MAX_ACTION_SECONDS) from the start pose and back to it; mirrored when the held object is in the
    other hand than ``hand``."""
    start = fit_pose(start_pose)
    mirror = held_object is not None and hand is not None and held_object.hand != hand
    neutral = _neutral(start)
    steps = script(rng) + [("", rng.uniform(0.8, 1.1), 0.2)]
    times = np.array([(seconds * _jitter(rng), hold * _jitter(rng)) for _, seconds, hold in steps])
    times *= min(1.0, (MAX_ACTION_SECONDS - 0.1) / times.sum())
    keys = []
    for (name, _, hold), (seconds, held) in zip(steps, times):
        key = start[:1] if not name else key_pose(neutral, KEYS[name].mirrored() if mirror else KEYS[name], rng)
        keys.append((key, _frames(seconds), _frames(held) if hold > 0 else 0))
    pose = _Track.planted(animate(start, keys), *_feet_of(start)).solve()
    return _finish(pose, motion_type, "procedural", held_object, rng)


def _fit_length(clip: Pose, lo: int, hi: int, rng: np.random.Generator) -> Pose:
    """Clip cut to at most ``hi`` frames (a middle block removed, 10-frame cross-fade) or held at its
    highest-hands frame to at least ``lo`` frames."""
    n = len(clip)
    if n > hi:
        cut, fade = n - hi, 10
        a = (n - cut) // 2
        w = ease(np.arange(fade) / (fade - 1))
        mid = blend(clip[a - fade: a], clip[a + cut - fade: a + cut], w)
        return Pose.cat([clip[: a - fade], mid, clip[a + cut:]])
    if n < lo:
        hands = clip.joints()[:, list(sk.INDEX_FINGERS), 2].sum(axis=1)
        k = int(np.argmax(hands))
        extra = lo - n + _frames(rng.uniform(0.0, 0.5))
        return Pose.cat([clip[: k + 1], clip[k].repeat(extra), clip[k + 1:]])
    return clip


def _clip_action(takes: Callable[[], list[str]], motion_type: str, hand: str | None, start_pose: np.ndarray,
                 rng: np.random.Generator, held_object: HeldObject | None = None) -> MotionPiece:
    """A take (chosen by ``rng``) re-headed onto the start stance, time-scaled by U(0.9, 1.1), length
    fitted to 2.2-5.8 s, blended in from and out to the start pose over 0.5 s, feet planted."""
    start = fit_pose(start_pose)
    options = takes()
    rel = options[int(rng.integers(len(options)))]
    mirror = held_object is not None and hand is not None and held_object.hand != hand
    clip = _clip(rel, mirror)
    clip = resample(clip, int(round(len(clip) * _jitter(rng, 0.9, 1.1))))
    clip = _fit_length(clip, _frames(2.2), _frames(MAX_ACTION_SECONDS - 0.2), rng)
    cj = clip.joints()
    ankles, feet, poles = _feet_of(start)
    clip = _reframe(clip, cj[0, list(sk.ANKLES)].mean(axis=0), float(sk.heading(cj[0])), ankles.mean(axis=0),
                    float(sk.heading(start.joints()[0])))
    clip.root[:, 2] += start.root[0, 2] - clip.root[0, 2]
    n, t, edge = len(clip), np.arange(len(clip)), _frames(0.5)
    w = np.maximum(1.0 - ease(t / edge), ease((t - (n - 1 - edge)) / edge))
    pose = _Track.planted(blend(clip, start.repeat(n), w), ankles, feet, poles).solve()
    return _finish(pose, motion_type, _source(rel) + (" (mirrored)" if mirror else ""), held_object, rng)


def _scripted(*steps: tuple[str, float, float]) -> Script:
    return lambda rng: list(steps)


def _repeat(head: list[tuple[str, float, float]], cycle: list[tuple[str, float, float]], lo: int, hi: int) -> Script:
    """A script: ``head`` then ``cycle`` repeated lo..hi times (drawn from the rng)."""
    return lambda rng: head + cycle * int(rng.integers(lo, hi + 1))


def _one_of(*scripts: Script) -> Script:
    return lambda rng: scripts[int(rng.integers(len(scripts)))](rng)


_SCRIPTS: dict[str, tuple[Script, str | None]] = {
    "eat": (_repeat([("bowl", 0.9, 0.3)], [("spoon_to_mouth", 0.6, 0.4), ("bowl", 0.6, 0.2)], 1, 2), "right"),
    "read_book": (_scripted(("book", 1.0, 1.2), ("page_turn", 0.5, 0.2), ("book", 0.5, 0.8)), "right"),
    "phone_call": (_scripted(("phone_at_ear", 1.0, 2.2)), "right"),
    "play_gamepad": (_repeat([("gamepad", 0.9, 0.3)],
                             [("gamepad_press", 0.2, 0.1), ("gamepad", 0.2, 0.2)], 3, 5), "right"),
    "type_laptop": (_repeat([("type", 1.0, 0.2)], [("type_other", 0.2, 0.0), ("type", 0.2, 0.0)], 4, 6), None),
    "use_remote": (_repeat([("remote", 0.8, 0.4)],
                           [("remote_press", 0.25, 0.2), ("remote", 0.25, 0.3)], 1, 3), "right"),
    "wipe": (_repeat([("wipe", 1.0, 0.1)], [("wipe_stroke", 0.4, 0.0), ("wipe", 0.4, 0.0)], 2, 4), "right"),
    "pour": (_scripted(("pour_hold", 0.9, 0.3), ("pour_tilt", 0.8, 1.0), ("pour_hold", 0.7, 0.3)), "right"),
    "point": (_scripted(("point", 0.7, 1.3)), None),
    "stretch": (_one_of(_scripted(("stretch_up", 1.2, 1.0)),
                        _scripted(("stretch_up", 1.2, 0.5), ("stretch_side", 0.8, 0.5), ("stretch_up", 0.7, 0.2))),
                None),
    "look_around": (_one_of(_scripted(("look_left", 0.8, 0.7), ("look_right", 1.2, 0.7)),
                            _scripted(("look_right", 0.8, 0.7), ("look_left", 1.2, 0.7))), None),
    "squat": (_scripted(("squat", 1.2, 1.0)), None),
}


def _bn(pattern: str) -> Callable[[], list[str]]:
    return lambda: _takes(pattern)


_CLIPS: dict[str, tuple[Callable[[], list[str]], str | None]] = {
    "drink": (lambda: [DRINK_CLIP], "right"),
    "wave_right_hand": (_bn("dataset-2_wave-right-hand_normal_*.bvh"), None),
    "wave_left_hand": (_bn("dataset-2_wave-left-hand_normal_*.bvh"), None),
    "wave_both_hands": (_bn("dataset-2_wave-both-hands_normal_*.bvh"), None),
    "raise_right_hand": (_bn("dataset-2_raise-up-right-hand_normal_*.bvh"), None),
    "raise_left_hand": (_bn("dataset-2_raise-up-left-hand_normal_*.bvh"), None),
    "raise_both_hands": (_bn("dataset-2_raise-up-both-hands_normal_*.bvh"), None),
    "bow": (_bn("dataset-1_bow_normal_*.bvh"), None),
}

#: in-place actions: ``ACTIONS[name](start_pose, rng, held_object=None) -> MotionPiece`` (2-6 s)
ACTIONS: dict[str, Callable[..., MotionPiece]] = {
    **{name: partial(_clip_action, takes, name, hand) for name, (takes, hand) in _CLIPS.items()},
    **{name: partial(_procedural, script, name, hand) for name, (script, hand) in _SCRIPTS.items()},
}


def turn(start_pose: np.ndarray, yaw: float, rng: np.random.Generator) -> MotionPiece:
    """Turn on the spot to face ``yaw`` (rad) by stepping (strides of at most 80 degrees), arms
    settling to hanging; the feet turn about their centroid. Events: "turned" (last frame)."""
    start = fit_pose(start_pose)
    ankles0, feet0, _ = _feet_of(start)
    c0 = ankles0.mean(axis=0)
    yaw0 = float(sk.heading(start.joints()[0]))
    delta = _wrap(float(yaw) - yaw0)
    ankles1 = c0 + (ankles0 - c0) @ sk.yaw_matrix(delta).T
    ankles1[:, 2] = ANKLE_HEIGHT
    feet1 = sk.yaw_matrix(_yaw_of(feet0) + delta)
    standing = _reframe(_neutral(start), c0, yaw0, c0, yaw0 + delta)
    pose = breathe(_step_track(start, standing, ankles1, feet1, rng).solve(), rng)
    return MotionPiece(pose.joints(), "turn", {"turned": len(pose) - 1}, source="procedural")
