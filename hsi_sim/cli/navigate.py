"""Plan a walk in a scene: the shortest collision-free path of the pelvis between two points
(walkable map with 0.25 m clearance), printed as corner points in metres."""

from __future__ import annotations

import argparse
import json

import numpy as np

NAME = "navigate"
HELP = "shortest walkable path between two points of a scene"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scene", required=True, help="library scene name or MJCF path")
    p.add_argument("--start", nargs=2, type=float, required=True, metavar=("X", "Y"))
    p.add_argument("--goal", nargs=2, type=float, required=True, metavar=("X", "Y"))
    p.add_argument("--snap", type=float, default=0.0, help="move a blocked goal up to this far (m) onto free floor")
    p.add_argument("--json", action="store_true")


def run(args: argparse.Namespace) -> int:
    from hsi_sim.scene import load_scene

    scene = load_scene(args.scene)
    nav = scene.walkable()
    path = nav.shortest_path(np.array(args.start), np.array(args.goal), snap=args.snap)
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    out = {"scene": scene.name, "path": np.round(path, 3).tolist(), "length_m": round(length, 3),
           "straight_line_walkable": nav.line_walkable(path[0], path[-1])}
    if args.json:
        print(json.dumps(out))
    else:
        print(f"{scene.name}: {len(path)} points, {length:.2f} m")
        for x, y in path:
            print(f"  {x:7.3f} {y:7.3f}")
    return 0
