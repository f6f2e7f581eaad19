"""Retargeting benchmarks: speed on 2000 frames and accuracy on forward-kinematics poses.

- ``ik_frames_per_s``: frames per second of :class:`Retargeter.solve` (analytic init + 2
  refinement iterations) on 2000 frames of :func:`random_motion`, median of 5 runs.
- ``ik_mean_error_mm``: mean joint error on those poses (made by the humanoid's own FK).
- ``ik_noisy_mean_error_mm``: the same poses scaled by 1.03 (3 % larger body) plus Gaussian
  noise of 1 cm per axis; :func:`retarget` with the scale fit; mean distance of the fitted
  joints to the clean scaled poses. ``ik_noisy_residual_mm``: mean distance to the noisy input.
"""

from __future__ import annotations

import numpy as np

from benchmarks import Result, median_seconds
from hsi_sim.humanoid.model import Humanoid
from hsi_sim.humanoid.retarget import Retargeter, retarget
from hsi_sim.humanoid.sampling import random_motion

METRICS = ("ik_frames_per_s", "ik_mean_error_mm", "ik_noisy_mean_error_mm", "ik_noisy_residual_mm")
FRAMES = 2000


def run() -> list[Result]:
    humanoid = Humanoid()
    joints = humanoid.joints_from_qpos(random_motion(humanoid, FRAMES, seed=0))
    solver = Retargeter(humanoid)
    seconds = median_seconds(lambda: solver.solve(joints))
    clean = solver.solve(joints)
    rng = np.random.default_rng(1)
    truth = joints * 1.03
    noisy = truth + rng.normal(0.0, 0.01, size=joints.shape)
    fit = retarget(noisy)
    return [
        Result("ik_frames_per_s", FRAMES / seconds, "frames/s", "higher", 1000.0),
        Result("ik_mean_error_mm", clean.mean_error_mm, "mm", "lower", 1.0),
        Result("ik_noisy_mean_error_mm", float(np.linalg.norm(fit.joints - truth, axis=-1).mean() * 1000), "mm", "lower", 15.0),
        Result("ik_noisy_residual_mm", fit.mean_error_mm, "mm", "lower"),
    ]
