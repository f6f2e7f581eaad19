"""Anthropometry of the project's humanoid: the rest pose of the 28 joints and bone lengths.

The humanoid's own proportions (about 1.70 m standing, not taken from any SMPL file), written as
rest joint positions in metres: T-pose, facing +x, left = +y, z up, feet on the floor. Every
body frame is world-aligned in the rest pose, so a bone's rest offset ``rest[j] - rest[parent]``
is its offset in the parent's frame. A shape is made for given bone lengths by scaling each rest
offset to the wanted length along its rest direction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hsi_sim import skeleton as sk

# Left-side and midline rest positions (x forward, y left, z up), metres; right = mirror in y.
_LEFT_AND_MID: dict[str, tuple[float, float, float]] = {
    "pelvis": (0.0, 0.0, 0.95),
    "left_hip": (-0.005, 0.085, 0.875),
    "spine1": (-0.012, 0.0, 1.055),
    "left_knee": (0.006, 0.092, 0.49),
    "spine2": (-0.006, 0.0, 1.17),
    "left_ankle": (-0.022, 0.092, 0.08),
    "spine3": (-0.01, 0.0, 1.24),
    "left_foot": (0.115, 0.105, 0.022),
    "neck": (-0.025, 0.0, 1.465),
    "left_collar": (-0.012, 0.07, 1.385),
    "head": (-0.005, 0.0, 1.55),
    "left_shoulder": (-0.02, 0.175, 1.405),
    "left_elbow": (-0.025, 0.465, 1.405),
    "left_wrist": (-0.02, 0.71, 1.405),
    "left_eye": (0.082, 0.032, 1.615),
    "left_index1": (0.005, 0.8, 1.398),
    "left_ring1": (-0.04, 0.79, 1.398),
}


def _default_rest() -> np.ndarray:
    rest = np.zeros((sk.NUM_JOINTS, 3))
    for i, name in enumerate(sk.NAMES):
        key = name.replace("right_", "left_")
        x, y, z = _LEFT_AND_MID[key]
        rest[i] = (x, -y if name.startswith("right_") else y, z)
    return rest


#: standing height of the default humanoid (top of the head), metres
DEFAULT_HEIGHT = 1.70
#: joints 0..21 that start a bone measured by a child, i.e. bones are (parent[j], j) for j >= 1
BONES: tuple[int, ...] = tuple(range(1, sk.NUM_JOINTS))


@dataclass(frozen=True)
class BodyShape:
    """Rest joint positions (28, 3) of a humanoid, metres, world-aligned T-pose."""

    rest: np.ndarray

    def __post_init__(self) -> None:
        rest = np.asarray(self.rest, dtype=np.float64)
        if rest.shape != (sk.NUM_JOINTS, 3) or not np.all(np.isfinite(rest)):
            raise ValueError(f"rest joints must be finite with shape (28, 3), got {rest.shape}")
        object.__setattr__(self, "rest", rest)

    @classmethod
    def default(cls) -> "BodyShape":
        """The project's humanoid, 1.70 m."""
        return cls(_default_rest())

    @property
    def offsets(self) -> np.ndarray:
        """Rest offset of each joint from its parent (28, 3); row 0 is the pelvis position."""
        off = self.rest.copy()
        parents = np.array(sk.PARENTS[1:])
        off[1:] = self.rest[1:] - self.rest[parents]
        return off

    def bone_lengths(self) -> np.ndarray:
        """Length of the bone ending at each joint (28,), metres; entry 0 (pelvis) is 0."""
        lengths = np.linalg.norm(self.offsets, axis=1)
        lengths[0] = 0.0
        return lengths

    @property
    def scale(self) -> float:
        """Overall size relative to the default humanoid (ratio of summed bone lengths)."""
        return float(self.bone_lengths().sum() / BodyShape.default().bone_lengths().sum())

    @property
    def height(self) -> float:
        """Standing height (top of the head), metres: head-top offset scaled with the skull bones."""
        head = self.rest[sk.INDEX["head"]]
        return float(head[2] + (DEFAULT_HEIGHT - _LEFT_AND_MID["head"][2]) * self.scale)

    def with_bone_lengths(self, lengths: np.ndarray) -> "BodyShape":
        """This shape with each bone (28,) rescaled to ``lengths`` along its rest direction.

        The feet keep their rest height above the floor (toe joint height scaled with size)."""
        lengths = np.asarray(lengths, dtype=np.float64)
        if lengths.shape != (sk.NUM_JOINTS,) or np.any(lengths[1:] <= 0) or not np.all(np.isfinite(lengths)):
            raise ValueError("bone lengths must be 28 finite values, positive for joints 1..27")
        off = self.offsets
        cur = np.linalg.norm(off[1:], axis=1)
        off[1:] *= (lengths[1:] / cur)[:, None]
        rest = np.zeros_like(off)
        rest[0] = off[0]
        for j in range(1, sk.NUM_JOINTS):
            rest[j] = rest[sk.PARENTS[j]] + off[j]
        shape = BodyShape(rest)
        toes = list(sk.TOES)
        rest[:, 2] += self.rest[toes, 2].mean() * shape.scale - rest[toes, 2].mean()
        return BodyShape(rest)

    def with_offsets(self, offsets: np.ndarray) -> "BodyShape":
        """Shape with the given parent offsets (28, 3) (row 0 ignored), feet kept on the floor."""
        off = np.asarray(offsets, dtype=np.float64)
        rest = np.zeros((sk.NUM_JOINTS, 3))
        rest[0] = self.rest[0]
        for j in range(1, sk.NUM_JOINTS):
            rest[j] = rest[sk.PARENTS[j]] + off[j]
        toes = list(sk.TOES)
        rest[:, 2] += self.rest[toes, 2].mean() - rest[toes, 2].mean()
        return BodyShape(rest)

    def scaled(self, factor: float) -> "BodyShape":
        """Uniformly scaled copy (all bones times ``factor``)."""
        return self.with_bone_lengths(self.bone_lengths() * float(factor))
