"""Export an episode (a folder from `hsi-sim rollout` / `run` / `demo`) or a trajectory .npz to
BVH (the played 28-joint humanoid; held objects in NAME.objects.csv), glTF 2.0 binary (the room,
the humanoid and the objects, animated) and a SMPL-X-style npz (AMASS key names). Conventions:
docs/export.md."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from hsi_sim.errors import UserError

NAME = "export"
HELP = "episode or trajectory -> BVH, glTF (.glb), SMPL-X-style npz"
CHOICES = ("bvh", "glb", "smplx", "all")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", type=Path, help="episode folder (with episode.npz) or trajectory .npz")
    p.add_argument("--format", default="all", help="bvh, glb, smplx, all, or a comma list (default all)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--name", default=None, help="file name stem (default: the episode folder's or file's name)")
    p.add_argument("--units", choices=("cm", "m"), default="cm", help="BVH and object-pose units (default cm)")
    p.add_argument("--y-up", action="store_true",
                   help="BVH, object poses and npz in y-up axes, (x, y, z) -> (x, z, -y); default z up (glTF is "
                        "always y up)")


def parse_formats(text: str) -> tuple[str, ...]:
    """``"all"`` or a comma list of bvh / glb / smplx -> the formats; UserError naming a bad one."""
    from hsi_sim.export import FORMATS

    asked = [f.strip().lower() for f in text.split(",") if f.strip()]
    bad = [f for f in asked if f not in CHOICES]
    if bad or not asked:
        raise UserError(f"unknown export format {', '.join(bad) or repr(text)}; use one of {', '.join(CHOICES)} "
                        f"or a comma list such as bvh,glb")
    return FORMATS if "all" in asked else tuple(f for f in FORMATS if f in asked)


def run(args: argparse.Namespace) -> int:
    from hsi_sim import paths
    from hsi_sim.export import export_motion, played_motion

    formats = parse_formats(args.format)
    motion = played_motion(args.input)
    name = args.name or (args.input.resolve().name if args.input.is_dir() else args.input.stem)
    if not name or name in (".", "..") or Path(name).name != name:
        raise UserError(f"--name {name!r} must be a plain file name without folders; put the folder in --out")
    out = paths.writable_folder(args.out)
    written = export_motion(motion, out, name, formats, units=args.units, y_up=args.y_up)
    axes = "y up" if args.y_up else "z up"
    print(json.dumps({"frames": motion.frames, "fps": motion.fps, "bvh_units": args.units, "axes": axes,
                      "glb_axes": "y up, metres", **{k: str(v) for k, v in written.items()}}))
    return 0
