"""Random smooth pose sequences of the humanoid, for tests and benchmarks of the retargeting.

Each of the 66 rotation-vector components of the 22 bodies follows its own sinusoid of random
frequency (0.2-1.0 rad/s over t in [0, 8] s) and phase; joint j's amplitude is ``amplitude``
times its cone limit over sqrt(3) (the pelvis: 3x that, up to a full turn). The pelvis wanders
on a circle of 1 m at 0.85-0.95 m height. Poses stay inside the joint limits.
"""

from __future__ import annotations

import numpy as np

from hsi_sim.humanoid.model import Humanoid
from hsi_sim.rotations import exp_map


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
    root = np.stack([np.sin(t), np.cos(t), 0.9 + 0.05 * np.sin(3.0 * t)], axis=-1)
    return humanoid.pose_to_qpos(root, exp_map(rotvec))
