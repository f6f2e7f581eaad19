"""Random smooth pose sequences of the humanoid, for tests and benchmarks of the retargeting.

Each of the 66 rotation-vector components of the 22 bodies follows its own sinusoid of random
frequency (0.2-1.0 rad/s over t in [0, 8] s) and phase; joint j's amplitude is ``amplitude``
times its cone limit over sqrt(3) (the pelvis: 3x that, up to a full turn), except knees and
elbows, which flex like hinges (0-110 degrees) with off-axis parts within 8 degrees. The
pelvis wanders on a circle of 1 m at 0.85-0.95 m height. Poses stay inside the joint limits.
"""

from __future__ import annotations

import numpy as np

from hsi_sim import skeleton as sk
from hsi_sim.humanoid.model import Humanoid
from hsi_sim.rotations import exp_map

#: flexion axis (local frame, T-pose) of the knee and elbow bodies: the shin swings back, the
#: forearm forward
HINGES = {
    sk.INDEX["left_knee"]: (0.0, 1.0, 0.0), sk.INDEX["right_knee"]: (0.0, 1.0, 0.0),
    sk.INDEX["left_elbow"]: (0.0, 0.0, -1.0), sk.INDEX["right_elbow"]: (0.0, 0.0, 1.0),
}


def random_motion(humanoid: Humanoid, frames: int = 2000, seed: int = 0, amplitude: float = 0.4) -> np.ndarray:
    """qpos (frames, nq) of a smooth random motion within the humanoid's joint limits."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 8.0, frames)
    freq = rng.uniform(0.2, 1.0, size=(22, 3))
    phase = rng.uniform(0.0, 2.0 * np.pi, size=(22, 3))
    rotvec = np.sin(freq[None] * t[:, None, None] + phase[None])
    scale = amplitude * humanoid.limits / np.sqrt(3.0)
    scale[0] = min(3.0 * scale[0], np.pi / np.sqrt(3.0))
    rotvec *= scale[None, :, None]
    # knees and elbows bend like hinges: flexion 0..110 degrees, off-axis parts within 8 degrees
    for body, axis in HINGES.items():
        flex = np.deg2rad(55.0) * (1.0 + np.sin(freq[body, 0] * t + phase[body, 0]))
        rotvec[:, body] = np.clip(rotvec[:, body], -np.deg2rad(8.0), np.deg2rad(8.0))
        rotvec[:, body] += flex[:, None] * np.asarray(axis)
    root = np.stack([np.sin(t), np.cos(t), 0.9 + 0.05 * np.sin(3.0 * t)], axis=-1)
    return humanoid.pose_to_qpos(root, exp_map(rotvec))
