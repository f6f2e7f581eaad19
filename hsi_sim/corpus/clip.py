"""The unit every motion synthesizer returns: joints at 30 fps plus the frames that matter.

A ``MotionPiece`` is world-frame joint positions (N, 28, 3) in metres (z up, the project's
skeleton) at ``FPS`` frames per second, with named ``events`` (frame indices into the piece:
e.g. ``"contact_right"`` the frame the right index finger reaches a grasp point, ``"seated"``
the first fully seated frame) and, when an object moves with a hand, its pose per frame.
Pieces are concatenated into multi-stage sequences; the first frame of a piece continues the
last frame of the previous one.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hsi_sim import skeleton as sk

FPS = 30.0


@dataclass
class MotionPiece:
    joints: np.ndarray  # (N, 28, 3) m, world frame
    motion_type: str  # e.g. "walk", "sit_down", "pick_up", "drink", "wave"
    events: dict[str, int] = field(default_factory=dict)
    object_name: str | None = None
    object_pose: np.ndarray | None = None  # (N, 7) position + quaternion (w, x, y, z), or None
    source: str = "procedural"  # the clip(s) it came from, or "procedural"

    def __post_init__(self) -> None:
        self.joints = sk.check_joints(self.joints, f"{self.motion_type} joints")
        if self.joints.ndim != 3:
            raise ValueError(f"{self.motion_type}: joints must be (N, 28, 3), got {self.joints.shape}")
        n = len(self.joints)
        for name, f in self.events.items():
            if not 0 <= f < n:
                raise ValueError(f"{self.motion_type}: event {name} at frame {f} outside 0..{n - 1}")
        if self.object_pose is not None and np.shape(self.object_pose) != (n, 7):
            raise ValueError(f"{self.motion_type}: object_pose must be ({n}, 7), got {np.shape(self.object_pose)}")

    @property
    def frames(self) -> int:
        return len(self.joints)
