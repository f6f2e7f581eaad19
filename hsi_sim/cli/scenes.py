"""List the scene library (scenes_mjcf/manifest.json), or generate procedural scenes into a folder.

``list`` prints one line per scene, or with ``--json`` one JSON object {"name", "room_type",
"split", "path", "objects"} per line; ``generate --count N --seed S --out DIR`` writes N valid,
annotated rooms and their manifest.json (the same seed gives the same files).
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from hsi_sim.errors import UserError

NAME = "scenes"
HELP = "list the scene library, generate procedural scenes"


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="scenes_command", required=True, metavar="ACTION")
    ls = sub.add_parser("list", help="the scenes of scenes_mjcf/manifest.json", description="List the scene library.")
    ls.add_argument("--json", action="store_true", help="one JSON object per line")
    gen = sub.add_parser("generate", help="write procedural scenes and a manifest",
                         description="Generate procedural scenes (deterministic by seed).")
    gen.add_argument("--count", type=int, required=True, help="number of scenes (> 0)")
    gen.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    gen.add_argument("--out", type=Path, required=True, help="output folder (created)")
    gen.add_argument("--split", choices=("train", "eval"), default="train", help="split written in the manifest")


def _manifest() -> list[dict]:
    from hsi_sim.paths import scenes_dir

    path = scenes_dir() / "manifest.json"
    if not path.is_file():
        raise UserError(f"no scene manifest at {path}; build it with `python -m hsi_sim.scene.library` or set HSI_SIM_ROOT")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise UserError(f"{path} is not valid JSON ({exc.msg}, line {exc.lineno}); rebuild it with "
                        "`python -m hsi_sim.scene.library`") from exc


def _list(args: argparse.Namespace) -> int:
    manifest = _manifest()
    keys = ("name", "room_type", "split", "path", "objects")
    if args.json:
        for e in manifest:
            print(json.dumps({k: e[k] for k in keys}))
        return 0
    width = max((len(e["name"]) for e in manifest), default=4)
    for e in manifest:
        print(f"{e['name']:<{width}}  {e['room_type']:<12} {e['split']:<6} {len(e['objects']):>3} objects  {e['path']}")
    return 0


def _writable(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot create --out folder {out} ({exc.strerror}); choose a writable folder") from exc
    if not out.is_dir() or not os.access(out, os.W_OK | os.X_OK):
        raise UserError(f"--out folder {out} is not writable; choose a writable folder")


def _generate(args: argparse.Namespace) -> int:
    from hsi_sim.scene.generate import generate_scenes

    if args.count <= 0:
        raise UserError(f"--count must be a positive number of scenes, got {args.count}; e.g. --count 10")
    _writable(args.out)
    manifest = generate_scenes(args.count, args.seed, args.out, split=args.split, progress=True)
    print(f"wrote {len(manifest)} scenes and manifest.json to {args.out}")
    return 0


def run(args: argparse.Namespace) -> int:
    return _list(args) if args.scenes_command == "list" else _generate(args)
