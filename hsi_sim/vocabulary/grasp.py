"""The grasp frame: where a held object is attached to the hand (the corpus records grips in it,
the rollout carries objects in it)."""

from __future__ import annotations

import numpy as np

from hsi_sim import skeleton as sk
from hsi_sim.rotations import normalize


def hand_transform(joints: np.ndarray, hand: str) -> np.ndarray:
    """4x4 frames (N, 4, 4) of a hand from its wrist, index1 and ring1 joints (N, 28, 3), m: origin at
    the wrist, x towards the knuckles' midpoint, z = x cross (index1 - ring1) (the palm's normal)."""
    side = "left" if hand == "left" else "right"
    w, i, r = (joints[:, sk.INDEX[f"{side}_{n}"]] for n in ("wrist", "index1", "ring1"))
    x = normalize(0.5 * (i + r) - w)
    z = normalize(np.cross(x, i - r))
    y = np.cross(z, x)
    t = np.zeros((len(joints), 4, 4))
    t[:, :3, 0], t[:, :3, 1], t[:, :3, 2], t[:, :3, 3], t[:, 3, 3] = x, y, z, w, 1.0
    return t
