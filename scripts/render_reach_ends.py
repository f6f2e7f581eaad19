"""Render Table 2 reaching runs at the frame where their reach ended, beside the arm's apex from the
chest (the rule before issue 12's stop 23), to look at which one a person would call the touch.

    python scripts/render_reach_ends.py EVAL_OUT OUT.png RUN [RUN ...]

RUN is a record name under EVAL_OUT/records/reaching without ``.json`` (e.g.
``reaching-bedroom_02-6-s0.model_alone``); its played track is EVAL_OUT/tracks/RUN.npz. One row per
run: left the frame ``checks.success.reach_end`` chose (the record's key frame), right the apex.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from hsi_sim import skeleton as sk
from hsi_sim.checks.success import FINGER, HOLD_SPEED
from hsi_sim.render.video import FollowCamera, TrajectoryRenderer, caption_lines, write_png
from hsi_sim.scene import load_scene


def chest_apex(finger: np.ndarray, chest: np.ndarray, fps: float = 30.0) -> int:
    """The old reach end: the knuckle farthest from the chest among the frames where it is at rest."""
    reach = np.linalg.norm(finger - chest, axis=1)
    speed = np.r_[np.inf, np.linalg.norm(np.diff(finger, axis=0), axis=1) * fps]
    still = np.flatnonzero(speed < HOLD_SPEED)
    pool = still if len(still) else np.arange(len(finger))
    return int(pool[np.argmax(reach[pool])])


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("eval_out", type=Path)
    p.add_argument("out")
    p.add_argument("runs", nargs="+")
    args = p.parse_args()
    trials = {t["id"]: t for t in json.loads((args.eval_out / "trials.json").read_text())}
    tiles = []
    for run in args.runs:
        rec = json.loads((args.eval_out / "records" / "reaching" / f"{run}.json").read_text())
        trial = trials[rec["id"]]
        scene = load_scene(trial["scene"])
        hq = np.load(args.eval_out / "tracks" / f"{run}.npz")["qpos"].astype(np.float64)
        played = scene.humanoid.joints_from_qpos(hq)
        finger = played[:, FINGER[rec["hand"]]]
        d = np.linalg.norm(finger - np.asarray(trial["target"]), axis=1)
        start = int(round(rec["walk_s"] * 30))  # the reach's first frame: after the walk
        old = start + chest_apex(finger[start:], played[start:, sk.INDEX["spine3"]])
        q = np.repeat(scene.make_data().qpos[None], len(hq), axis=0)
        q[:, scene.qpos_index] = hq
        with TrajectoryRenderer(scene.model, 400, 300, camera=FollowCamera(distance=2.2, elevation=-20),
                                track_body="humanoid/pelvis", max_geom=40000, bounds=scene.index.bounds) as ren:
            for k, name in ((rec["key_frame"], "reach end: farthest rest in the body frame"),
                            (old, "old: the arm's apex from the chest")):
                img = ren.frame(q[min(k, len(q) - 1)], snap=True)
                tiles.append(caption_lines(img, [f"{run.removeprefix('reaching-')}: {trial['text']}",
                                                 f"{name}: frame {k}, {d[k]:.3f} m"]))
    rows = [np.concatenate(tiles[i: i + 2], axis=1) for i in range(0, len(tiles), 2)]
    write_png(np.concatenate(rows, axis=0), args.out)


if __name__ == "__main__":
    main()
