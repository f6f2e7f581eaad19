"""Rendering benchmark: ``render_fps``, frames per second of :class:`TrajectoryRenderer` at
640x480 without shadows (simple room + humanoid, mj_forward + update_scene + render + read
back), median of 5 runs of 60 frames of a random motion."""

from __future__ import annotations

from benchmarks import Result, median_seconds
from hsi_sim.humanoid.model import Humanoid
from hsi_sim.humanoid.placement import scene_qpos_index
from hsi_sim.humanoid.sampling import random_motion
from hsi_sim.render.video import TrajectoryRenderer
from hsi_sim.scene.room import HUMANOID_PREFIX, room_with_humanoid

METRICS = ("render_fps",)
FRAMES = 60


def run() -> list[Result]:
    model, _ = room_with_humanoid()
    humanoid = Humanoid()
    qpos = model.qpos0[None].repeat(FRAMES, axis=0)
    qpos[:, scene_qpos_index(model, humanoid, HUMANOID_PREFIX)] = random_motion(humanoid, FRAMES, seed=2)
    with TrajectoryRenderer(model, 640, 480, shadows=False, track_body=HUMANOID_PREFIX + "pelvis") as renderer:
        seconds = median_seconds(lambda: [renderer.frame(q) for q in qpos])
    return [Result("render_fps", FRAMES / seconds, "frames/s", "higher", 30.0)]
