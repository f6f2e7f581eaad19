"""A sheet of saved episodes at one frame each: the end of a chosen stage (default: the last frame).

    .venv/bin/python scripts/render_episode_ends.py OUT.png EPISODE_DIR [EPISODE_DIR ...]
        [--stage lie_down] [--offset -1] [--labels "before" "after" ...] [--columns 3]

Each EPISODE_DIR holds ``episode.npz`` + ``episode.json`` (``hsi-sim eval`` writes them under
OUT/episodes). With ``--stage MOTION`` the frame is that motion type's last stage's end frame plus
``--offset`` (-1: its last frame); the tile is captioned with its scene, the stage's text and the
strict rule's verdict (``reason``). The camera follows the pelvis, as the eval's worst-run sheets do.
"""

from __future__ import annotations

import argparse
import json
import textwrap
from pathlib import Path

import hsi_sim  # noqa: F401  (GL backend before mujoco)
import numpy as np

from hsi_sim.episode.record import load_episode, scene_qpos
from hsi_sim.render.video import FollowCamera, TrajectoryRenderer, caption_lines, write_png
from hsi_sim.scene import load_scene


def tile(folder: Path, stage: str | None, offset: int, label: str | None) -> np.ndarray:
    """One captioned 480 x 360 picture of the episode in ``folder``."""
    ep = load_episode(folder)
    meta = json.loads((folder / "episode.json").read_text())
    with np.load(folder / "episode.npz") as z:
        scene = load_scene(str(z["scene"]))
    q = scene_qpos(scene, ep)
    frame, text = ep.frames - 1, " / ".join(meta.get("instructions", []))
    verdict = "success" if meta.get("success") else "failed"
    mine = [s for s in meta.get("stages", []) if stage is None or s["motion_type"] == stage]
    if mine:
        s = mine[-1]
        frame = int(np.clip(s["end_frame"] + offset, 0, ep.frames - 1))
        text = s.get("text") or text
        verdict = ("passes: " if s.get("success") else "fails: ") + (s.get("reason") or "").split(" (rule")[0]
    with TrajectoryRenderer(scene.model, 480, 360, camera=FollowCamera(), track_body="humanoid/pelvis",
                            max_geom=40000, bounds=scene.index.bounds) as ren:
        img = ren.frame(q[frame], snap=True)
    return caption_lines(img, [f"{label + ': ' if label else ''}{scene.name}: {text}"[:80]] + textwrap.wrap(verdict, 80)[:2])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("out")
    p.add_argument("episodes", nargs="+", type=Path)
    p.add_argument("--stage", help="motion type whose last stage's end is drawn (default: the episode's last frame)")
    p.add_argument("--offset", type=int, default=-1, help="frames after that stage's end frame (-1: its last)")
    p.add_argument("--labels", nargs="*", default=[], help="one caption prefix per episode")
    p.add_argument("--columns", type=int, default=3)
    args = p.parse_args()
    labels = list(args.labels) + [None] * (len(args.episodes) - len(args.labels))
    tiles = [tile(f, args.stage, args.offset, lab) for f, lab in zip(args.episodes, labels)]
    h = max(t.shape[0] for t in tiles)
    tiles = [np.concatenate([t, np.full((h - t.shape[0],) + t.shape[1:], 255, t.dtype)]) for t in tiles]
    while len(tiles) % args.columns:
        tiles.append(np.full_like(tiles[0], 255))
    rows = [np.concatenate(tiles[i: i + args.columns], axis=1) for i in range(0, len(tiles), args.columns)]
    print(write_png(np.concatenate(rows, axis=0), args.out))


if __name__ == "__main__":
    main()
