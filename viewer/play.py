"""Play a retargeted trajectory or an episode in MuJoCo's viewer.

    python -m viewer FILE.npz|EPISODE_DIR [--speed 1.0] [--loop]

``FILE.npz`` from ``hsi-sim retarget`` plays in a plain room; an episode (``hsi-sim rollout`` /
``run`` / ``demo`` output folder, or its ``episode.npz``) plays in its scene with the objects it moved.

Needs a display (the interactive viewer opens a window); ``--check`` only builds the scene and
reports, for headless machines and tests. Space pauses (MuJoCo's viewer keys apply).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import hsi_sim  # noqa: F401  (GL backend choice before mujoco)
from hsi_sim.humanoid.model import Humanoid
from hsi_sim.humanoid.placement import scene_qpos_index
from hsi_sim.humanoid.shape import BodyShape
from hsi_sim.scene.room import HUMANOID_PREFIX, room_with_humanoid


def load_trajectory(path: Path):
    """(model, scene qpos (T, nq), fps) for a saved retargeting result or episode."""
    if path.is_dir():
        path = path / "episode.npz"
    if not path.is_file():
        raise SystemExit(f"viewer: error: {path} not found; make one with hsi-sim retarget ... --out {path}")
    with np.load(path, allow_pickle=False) as data:
        missing = {"qpos", "rest"} - set(data.files)
        if missing:
            raise SystemExit(f"viewer: error: {path} lacks {', '.join(sorted(missing))}; is it from hsi-sim retarget?")
        own_qpos, rest = data["qpos"], data["rest"]
        fps = float(data["fps"]) if "fps" in data.files else 30.0
        scene_ref = str(data["scene"]) if "scene" in data.files else None
        names = [str(n) for n in data["object_names"]] if "object_names" in data.files else []
        objects = data["object_qpos"] if names else None
    if scene_ref is not None:  # an episode: its own scene and the objects it moved
        from hsi_sim.errors import UserError
        from hsi_sim.scene import load_scene
        try:
            scene = load_scene(scene_ref, shape=BodyShape(rest))
        except UserError as e:
            raise SystemExit(f"viewer: error: {e}") from None
        qpos = np.repeat(scene.make_data().qpos[None], len(own_qpos), axis=0)
        qpos[:, scene.qpos_index] = own_qpos
        if names:
            qpos[:, scene.object_qpos_index(names)] = objects
        return scene.model, qpos, fps
    humanoid = Humanoid(BodyShape(rest))
    reach = np.abs(own_qpos[:, :2]).max(axis=0)
    model, _ = room_with_humanoid(humanoid.shape, size=(max(6.0, 2 * reach[0] + 2), max(5.0, 2 * reach[1] + 2)))
    qpos = np.repeat(model.qpos0[None], len(own_qpos), axis=0)
    qpos[:, scene_qpos_index(model, humanoid, HUMANOID_PREFIX)] = own_qpos
    return model, qpos, fps


def play(model, qpos: np.ndarray, fps: float, speed: float = 1.0, loop: bool = True) -> None:
    import mujoco
    import mujoco.viewer

    data = mujoco.MjData(model)
    with mujoco.viewer.launch_passive(model, data) as v:
        frame = 0
        while v.is_running():
            t0 = time.perf_counter()
            data.qpos[:] = qpos[frame]
            mujoco.mj_forward(model, data)
            v.sync()
            frame += 1
            if frame == len(qpos):
                if not loop:
                    break
                frame = 0
            time.sleep(max(0.0, 1.0 / (fps * speed) - (time.perf_counter() - t0)))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m viewer", description=__doc__.splitlines()[0])
    p.add_argument("file", type=Path)
    p.add_argument("--speed", type=float, default=1.0)
    p.add_argument("--loop", action="store_true")
    p.add_argument("--check", action="store_true", help="build the scene and exit (no window)")
    args = p.parse_args(argv)
    model, qpos, fps = load_trajectory(args.file)
    if args.check:
        print(f"{args.file}: {len(qpos)} frames at {fps:g} fps, model with {model.nbody} bodies")
        return 0
    play(model, qpos, fps, args.speed, args.loop)
    return 0


if __name__ == "__main__":
    sys.exit(main())
