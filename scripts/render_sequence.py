"""Render a corpus sequence in its scene to a contact sheet (and optionally an MP4), to look at.

    python scripts/render_sequence.py CORPUS_DIR INDEX OUT.png [--video OUT.mp4] [--after MOTION | --approach MOTION]

One tile per segment (its key frame); ``--after MOTION``: for each segment of that motion type
instead, its key frame, 1 s and 2 s after it and its last frame (e.g. ``sit_down``: whether a
seated hold stays seated); ``--approach MOTION``: its first frame, a third and two thirds of the way
to its key frame, and the key frame (e.g. ``sit_down``: where a sit starts and how it turns in).
"""

from __future__ import annotations

import argparse

import numpy as np

import hsi_sim  # noqa: F401
from hsi_sim.corpus.format import Corpus
from hsi_sim.corpus.playback import sequence_qpos
from hsi_sim.render.video import FollowCamera, TrajectoryRenderer, write_mp4, write_png


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("corpus")
    p.add_argument("index", type=int)
    p.add_argument("out")
    p.add_argument("--video")
    p.add_argument("--tiles", type=int, default=12)
    which = p.add_mutually_exclusive_group()
    which.add_argument("--after", metavar="MOTION", help="key frame, +1 s, +2 s and last frame of each MOTION segment")
    which.add_argument("--approach", metavar="MOTION", help="first frame, 1/3, 2/3 of the way to the key frame, and the "
                   "key frame of each MOTION segment")
    args = p.parse_args()
    corpus = Corpus.load(args.corpus)
    scene, qpos, fit = sequence_qpos(corpus.sequences[args.index])
    segs = [s for s in corpus.segments if s.sequence == args.index]
    with TrajectoryRenderer(scene.model, 480, 360, camera=FollowCamera(distance=3.2, elevation=-25), track_body="humanoid/pelvis",
                            bounds=scene.index.bounds) as r:
        if args.after or args.approach:
            segs = [s for s in segs if s.motion_type == (args.after or args.approach) and s.key_frame is not None]
            segs = segs[: max(1, args.tiles // 4)]
            picks = [min(f, s.end - 1, len(qpos) - 1) for s in segs
                     for f in ((s.key_frame, s.key_frame + 30, s.key_frame + 60, s.end - 1) if args.after else
                               (s.start + (s.key_frame - s.start) * k // 3 for k in range(4)))]
            segs = [s for s in segs for _ in range(4)]  # one per tile, for the listing below
        else:
            picks = [min(s.key_frame if s.key_frame is not None else (s.start + s.end) // 2, len(qpos) - 1)
                     for s in segs][: args.tiles]
        tiles = [r.frame(qpos[f], snap=True) for f in picks]
        if args.video:
            write_mp4(r.frames(qpos), args.video)
    while len(tiles) % 4:
        tiles.append(np.zeros_like(tiles[0]))
    rows = [np.concatenate(tiles[i: i + 4], axis=1) for i in range(0, len(tiles), 4)]
    write_png(np.concatenate(rows, axis=0), args.out)
    for s, f in zip(segs, picks):
        print(f, s.stage, s.motion_type, s.texts[0])
    print("retarget error mm", round(fit.mean_error_mm, 2))


if __name__ == "__main__":
    main()
