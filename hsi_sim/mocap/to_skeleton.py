"""Map BVH motion (Bandai-Namco or CMU) to the project's 28 joints: metres, z up, 30 fps.

Conventions of the mapping:

- Axes: both datasets are y up and face +z at rest, their left is +x. The proper rotation
  :data:`BVH_TO_WORLD`, ``(x, y, z)_bvh -> (z, x, y)``, makes them z up, facing +x, left +y, so a
  character facing the BVH's +z has heading 0 (``hsi_sim.skeleton.heading``).
- Units: Bandai-Namco is in cm (x 0.01). CMU is in the database's own unit, 1/0.45 inch
  = 0.056444 m (a fixed factor; CMU 113_15 then stands with the pelvis at about 0.9 m).
- Joints: hips, knees, ankles, feet (toe base), neck, head, shoulders, elbows and wrists are BVH
  joints. Pelvis: the BVH roots sit 2 cm above (Bandai-Namco) or 9 cm above and 6 cm behind (CMU
  rest offsets) the hip joints' midpoint; both are replaced by an SMPL-X-like pelvis (SMPL-X's is
  about 9 cm above its hips), the hips' midpoint plus 0.09 m along the pelvis segment's up axis
  (rigid to that segment).
  Spine: spine3 is the joint the collars hang from (BN ``Chest``, CMU ``Spine1``), spine1 the
  spine joint below it (``Spine`` in both), spine2 their midpoint (rigid to the spine1 segment).
  Collars: BN ``Shoulder_L/R``; CMU's ``LeftShoulder`` sits on the spine midline, so the collar is
  placed 40 % of the way from it to ``LeftArm`` (about 7 cm off the midline, as in SMPL-X).
- CMU files start with an added T-pose: frame 0 is dropped before resampling.
- Eyes: head joint + ``R_head @ (0.085 f + 0.07 u +- 0.032 l)`` m, with f, u the head's local
  forward and up axes and ``l = u x f`` its left. Index1 / ring1: wrist + ``R_hand @ (0.09 a +
  0.02 t)`` / ``(0.085 a - 0.02 t)`` m, with a the hand's local axis towards the fingers and t
  the local axis towards the thumb.
- Local axes (per rig, in the joint's own BVH frame; see ``_Rig``). CMU: the rest pose is a
  T-pose with every joint frame aligned to the BVH axes, so head forward +z, up +y; pelvis up +y;
  hand along +x (left) / -x (right), as the ``Hand -> HandIndex1`` offsets; thumb side +z, the
  part of the ``Thumb`` end-site offsets across the hand. Bandai-Namco: the rest pose is not a
  body pose (rotations carry the joint orients), so the axes come from the data, each snapped to
  the nearest signed coordinate axis: in upright frames, the hips' facing seen in the Head frame
  is +y and world up is +x (pelvis up: +x); the forearm seen in the hand frame is +x (left) / -x
  (right); in frames with a hanging forearm the body's forward, where a relaxed thumb points, is
  +z (left) / -z (right). Each holds for 93-99 % of the 639 clips taken one by one (averaged over
  a clip's frames), so the rig's constant axes are safe where one clip alone may not be (a head
  turned for a whole clip). The thumb rule run on CMU gives its rest-pose thumb side for 7 of
  its 8 hands. Tests check eyes and fingers on real clips.
- Floor: per frame take the lowest of the four foot joints (ankles, toe bases); the clip is
  shifted in z so that the 5th percentile of that over the clip sits at 0.02 m (the toe-base joint
  height over the floor for a flat foot). Horizontal position is kept as in the file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hsi_sim.errors import InputError
from hsi_sim.mocap.bvh import BvhMotion, read_bvh, resample
from hsi_sim.paths import mocap_root  # noqa: F401  (re-exported: where the clips are)
from hsi_sim.skeleton import (
    EYES, FEET, INDEX, INDEX_FINGERS, LEFT_HIP, NUM_JOINTS, PELVIS, RIGHT_HIP, RING_FINGERS, check_joints,
)

#: proper rotation from BVH axes (y up, facing +z, left +x) to the world (z up, facing +x, left +y)
BVH_TO_WORLD = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])

PELVIS_ABOVE_HIPS = 0.09  # m, along the pelvis segment's up axis
EYE_FORWARD, EYE_UP, EYE_SIDE = 0.085, 0.07, 0.032  # m, in the head frame
INDEX_ALONG, RING_ALONG, FINGER_SIDE = 0.09, 0.085, 0.02  # m, in the hand frame
FLOOR_PERCENTILE, FLOOR_TOE_HEIGHT = 5.0, 0.02  # percentile over frames; metres

Terms = tuple[tuple[str, float], ...]  # a point as a weighted sum of BVH joint positions


@dataclass(frozen=True)
class _Rig:
    """How one BVH skeleton type maps to the 28 joints (see the module docstring)."""

    name: str
    metres_per_unit: float
    drop_first_frame: bool
    body: dict[str, Terms]  # our body joint name (all but the pelvis) -> BVH joints
    root: str  # the BVH pelvis segment
    root_up: tuple[float, float, float]  # its local up axis (BVH joint frame)
    head: str
    head_forward: tuple[float, float, float]  # head-local axes (BVH joint frame)
    head_up: tuple[float, float, float]
    hands: tuple[str, str]  # left, right BVH hand joints
    hand_along: tuple[tuple[float, float, float], tuple[float, float, float]]  # left, right
    hand_thumb: tuple[tuple[float, float, float], tuple[float, float, float]]


def _body_map(left: dict[str, Terms | str], to_right: tuple[str, str]) -> dict[str, Terms]:
    """Expand a map given for the midline and left joints to both sides; str means weight 1."""
    out: dict[str, Terms] = {}
    for ours, terms in left.items():
        full: Terms = ((terms, 1.0),) if isinstance(terms, str) else terms
        out[ours] = full
        if ours.startswith("left_"):
            out["right_" + ours[5:]] = tuple((n.replace(*to_right), w) for n, w in full)
    return out


_BANDAI_NAMCO = _Rig(
    name="bandai-namco",
    metres_per_unit=0.01,
    drop_first_frame=False,
    body=_body_map({
        "spine1": "Spine", "spine2": (("Spine", 0.5), ("Chest", 0.5)),
        "spine3": "Chest", "neck": "Neck", "head": "Head",
        "left_hip": "UpperLeg_L", "left_knee": "LowerLeg_L", "left_ankle": "Foot_L",
        "left_foot": "Toes_L", "left_collar": "Shoulder_L", "left_shoulder": "UpperArm_L",
        "left_elbow": "LowerArm_L", "left_wrist": "Hand_L",
    }, ("_L", "_R")),
    root="Hips",
    root_up=(1.0, 0.0, 0.0),
    head="Head",
    head_forward=(0.0, 1.0, 0.0),
    head_up=(1.0, 0.0, 0.0),
    hands=("Hand_L", "Hand_R"),
    hand_along=((1.0, 0.0, 0.0), (-1.0, 0.0, 0.0)),
    hand_thumb=((0.0, 0.0, 1.0), (0.0, 0.0, -1.0)),
)

_CMU = _Rig(
    name="cmu",
    metres_per_unit=0.0254 / 0.45,
    drop_first_frame=True,
    body=_body_map({
        "spine1": "Spine", "spine2": (("Spine", 0.5), ("Spine1", 0.5)),
        "spine3": "Spine1", "neck": "Neck1", "head": "Head",
        "left_hip": "LeftUpLeg", "left_knee": "LeftLeg", "left_ankle": "LeftFoot",
        "left_foot": "LeftToeBase", "left_collar": (("LeftShoulder", 0.6), ("LeftArm", 0.4)),
        "left_shoulder": "LeftArm", "left_elbow": "LeftForeArm", "left_wrist": "LeftHand",
    }, ("Left", "Right")),
    root="Hips",
    root_up=(0.0, 1.0, 0.0),
    head="Head",
    head_forward=(0.0, 0.0, 1.0),
    head_up=(0.0, 1.0, 0.0),
    hands=("LeftHand", "RightHand"),
    hand_along=((1.0, 0.0, 0.0), (-1.0, 0.0, 0.0)),
    hand_thumb=((0.0, 0.0, 1.0), (0.0, 0.0, 1.0)),
)

_RIGS = (_BANDAI_NAMCO, _CMU)


def _rig_names(rig: _Rig) -> set[str]:
    """BVH joint names a rig needs."""
    return {n for terms in rig.body.values() for n, _ in terms} | {rig.root, rig.head, *rig.hands}


def detect_rig(motion: BvhMotion) -> str:
    """Name of the skeleton type of ``motion`` ("bandai-namco" or "cmu"); ValueError if neither."""
    return _detect(motion).name


def _detect(motion: BvhMotion) -> _Rig:
    names = set(motion.names)
    for rig in _RIGS:
        if _rig_names(rig) <= names:
            return rig
    raise ValueError(
        "unknown BVH skeleton (neither Bandai-Namco nor CMU); its joints are: "
        + ", ".join(n for n in motion.names if not n.endswith("_end"))
    )


def bvh_to_joints(motion: BvhMotion, fps: float = 30.0) -> np.ndarray:
    """The 28 project joints (N, 28, 3) float64, metres, z up, at ``fps``, feet on the floor."""
    rig = _detect(motion)
    pos, rot = motion.forward_kinematics()
    if rig.drop_first_frame:
        pos, rot = pos[1:], rot[1:]
    if pos.shape[0] == 0:
        raise ValueError(f"{rig.name} BVH has no motion frames to convert")
    pos = rig.metres_per_unit * pos @ BVH_TO_WORLD.T
    rot = BVH_TO_WORLD @ rot  # joint frame -> world; local axes are unchanged
    col = {n: i for i, n in enumerate(motion.names)}

    out = np.zeros((pos.shape[0], NUM_JOINTS, 3))
    for ours, terms in rig.body.items():
        out[:, INDEX[ours]] = sum(w * pos[:, col[n]] for n, w in terms)
    mid_hips = 0.5 * (out[:, LEFT_HIP] + out[:, RIGHT_HIP])
    out[:, PELVIS] = mid_hips + PELVIS_ABOVE_HIPS * rot[:, col[rig.root]] @ np.array(rig.root_up)

    fwd, up = np.array(rig.head_forward), np.array(rig.head_up)
    head_rot, head_pos = rot[:, col[rig.head]], pos[:, col[rig.head]]
    for eye, sign in zip(EYES, (1.0, -1.0)):
        local = EYE_FORWARD * fwd + EYE_UP * up + sign * EYE_SIDE * np.cross(up, fwd)
        out[:, eye] = head_pos + head_rot @ local

    for k, hand in enumerate(rig.hands):
        along, thumb = np.array(rig.hand_along[k]), np.array(rig.hand_thumb[k])
        hand_rot, wrist = rot[:, col[hand]], pos[:, col[hand]]
        out[:, INDEX_FINGERS[k]] = wrist + hand_rot @ (INDEX_ALONG * along + FINGER_SIDE * thumb)
        out[:, RING_FINGERS[k]] = wrist + hand_rot @ (RING_ALONG * along - FINGER_SIDE * thumb)

    out = resample(out, motion.fps, fps)
    lowest = out[:, list(FEET), 2].min(axis=1)
    out[..., 2] += FLOOR_TOE_HEIGHT - np.percentile(lowest, FLOOR_PERCENTILE)
    return check_joints(out, f"{rig.name} joints")


def load_clip(path: str | Path, fps: float = 30.0) -> np.ndarray:
    """Read a BVH file and return its 28 joints (N, 28, 3) in metres, z up, at ``fps``."""
    try:
        return bvh_to_joints(read_bvh(path), fps)
    except ValueError as err:  # the reader's and the converter's faults name the file: the user's input
        raise InputError(str(err) if str(path) in str(err) else f"{path}: {err}") from None
