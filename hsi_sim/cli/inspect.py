"""Draw an inspection picture of a scene (library name or MJCF .xml) or an episode folder, off
screen: the occupancy voxels, the walkable floor, the furniture, a path (the pelvis's for an
episode; for a scene the shortest walkable path of --path), and for an episode the moved objects'
trajectories and the skin's penetration heat map at the worst frame. .png: a picture of --size
pixels; .html: the same 3-D scene for a browser (works offline)."""

from __future__ import annotations

import argparse
import json

from hsi_sim import validate

NAME = "inspect"
HELP = "picture of a scene or an episode: voxels, walkable floor, paths, penetration heat map (.png / .html)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("target", metavar="SCENE|EPISODE_DIR",
                   help="library scene name, MJCF .xml, or an episode folder (episode.npz + episode.json)")
    p.add_argument("--out", required=True, help="picture file: FILE.png or FILE.html")
    p.add_argument("--path", nargs=4, type=float, default=None, metavar=("X0", "Y0", "X1", "Y1"),
                   help="scene only: draw the shortest walkable path from (X0, Y0) to (X1, Y1), metres")
    p.add_argument("--size", nargs=2, type=int, default=None, metavar=("W", "H"),
                   help="picture size in pixels (default 1600 800)")


def run(args: argparse.Namespace) -> int:
    from hsi_sim.render.inspect import SIZE, inspect

    path = None
    if args.path is not None:
        path = tuple(float(v) for v in validate.vector(args.path, 4, "--path", "give --path X0 Y0 X1 Y1 in metres"))
    size = SIZE
    if args.size is not None:
        size = tuple(validate.integer(v, f"--size {what}", 200, 8192, "give --size W H in pixels")
                     for v, what in zip(args.size, ("W", "H")))
    out, insp = inspect(args.target, args.out, path=path, size=size)
    print(json.dumps({"out": str(out), "title": insp.title, "frame": insp.frame, "caption": insp.caption}))
    return 0
