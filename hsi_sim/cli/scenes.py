"""List the scene library (scenes_mjcf/manifest.json), generate procedural scenes into a folder,
or check a user's MJCF scene.

``list`` prints one line per scene, or with ``--json`` one JSON object {"name", "room_type",
"split", "path", "objects"} per line; ``generate --count N --seed S --out DIR`` writes N valid,
annotated rooms and their manifest.json (the same seed gives the same files; N at most
MAX_SCENES; a Ctrl-C leaves the manifest of the scenes written so far); ``check FILE.xml
[--json]`` prints what the loader reads from the file (room type, bounds, categories, anchors,
dynamic objects and their masses, walkable area) and a warning for each thing that will go
wrong (no floor, anchors outside the bounds or inside geometry, objects without a mass, anchors
drawn by other viewers, anchors with no free floor near them). Exit code of ``check``: 0 no
warning, 1 warnings, 2 the file does not load.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from hsi_sim.errors import UserError

NAME = "scenes"
HELP = "list the scene library, generate procedural scenes, check a scene file"
MAX_SCENES = 1000  # about 75 kB each; more is a typo (generate in batches with other seeds)
REACH_M = 1.0  # an anchor with no walkable floor this close (horizontally) cannot be used
LIGHT_KG = 0.01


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
    chk = sub.add_parser("check", help="what hsi-sim reads from an MJCF scene, and what will go wrong",
                         description="Check a scene file: what the loader reads and warnings.")
    chk.add_argument("file", help="MJCF scene (.xml) or a library scene name")
    chk.add_argument("--json", action="store_true", help="one JSON object")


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
    from hsi_sim import validate
    from hsi_sim.scene.generate import generate_scenes

    if args.count <= 0:
        raise UserError(f"--count must be a positive number of scenes, got {args.count}; e.g. --count 10")
    validate.integer(args.count, "--count", 1, MAX_SCENES, "generate more in batches with another --seed")
    validate.integer(args.seed, "--seed", 0, 2 ** 63 - 1, "e.g. --seed 0")
    _writable(args.out)
    manifest = generate_scenes(args.count, args.seed, args.out, split=args.split, progress=True)
    print(f"wrote {len(manifest)} scenes and manifest.json to {args.out}")
    return 0


def inspect_scene(ref: str) -> dict:
    """What the loader reads from a scene and the warnings of what will go wrong (see the docstring)."""
    import mujoco
    import numpy as np

    from hsi_sim.scene import format as fmt
    from hsi_sim.scene.loader import anchors_outside, floor_problem, load_scene, resolve_scene

    scene = load_scene(ref, strict=False)
    idx, model, data = scene.index, scene.model, scene.make_data()
    warnings = [w for w in [floor_problem(model, data, idx.bounds, scene.name)] if w] + anchors_outside(idx)
    walk, grid = scene.walkable(0.25), scene.grid()
    area = float(walk.walkable.sum()) * walk.cell ** 2
    if area == 0:
        warnings.append("no walkable floor: the character has nowhere to stand (0.25 m clearance)")
    raw = mujoco.MjSpec.from_file(str(resolve_scene(ref)))
    visible = [site.name for site in raw.sites if fmt.parse_anchor(site.name) and site.group < fmt.ANCHOR_GROUP]
    if visible:
        warnings.append(f"{len(visible)} anchor site(s) in a drawn site group (0-2), e.g. {visible[0]}: hsi-sim hides "
                        f'them, other viewers draw them; set group="{fmt.ANCHOR_GROUP}"')
    objects = []
    for o in idx.objects.values():
        entry = {"name": o.name, "category": o.category, "dynamic": o.dynamic, "anchors": [a.name for a in o.anchors]}
        if o.dynamic:
            entry["mass_kg"] = round(float(model.body_subtreemass[o.body_id]), 4)
            body = raw.body(o.name)
            if not body.explicitinertial and all(np.isnan(g.mass) and g.density == 1000 for g in body.geoms):
                warnings.append(f"{o.name} has no mass given: MuJoCo's default density of water makes it "
                                f"{entry['mass_kg']:.2f} kg; give its geoms mass= (kg)")
            elif entry["mass_kg"] < LIGHT_KG:
                warnings.append(f"{o.name} weighs {entry['mass_kg'] * 1000:.1f} g: it will fly away at release; "
                                "give its geoms a real mass= (kg)")
        objects.append(entry)
    anchors = []
    for a in idx.anchors:
        anchors.append({"name": a.name, "kind": a.kind, "body": a.body, "pos": np.round(a.pos, 3).tolist()})
        probe = a.pos + (0.0, 0.0, 0.03) if a.kind == "place" else a.pos
        if a.kind != "grasp" and bool(grid.lookup(probe[None], outside=False)[0]):
            where = "the space just above the surface" if a.kind == "place" else "the pelvis goal"
            warnings.append(f"anchor {a.name} is inside geometry ({where} at {np.round(probe, 2).tolist()} is "
                            "occupied); move it into free space")
        box = idx.objects[a.body].aabb[:, :2]  # reach from the footprint's edge (a bed's lie anchor is mid-bed)
        depth = max(0.0, float(np.min(np.concatenate([a.pos[:2] - box[0], box[1] - a.pos[:2]]))))
        if idx.inside(a.pos[:2]) and walk.nearest_walkable(a.pos[:2], REACH_M + depth) is None:
            warnings.append(f"anchor {a.name} is unreachable: no walkable floor within {REACH_M:g} m of "
                            f"{a.body}'s footprint")
    return {"scene": scene.name, "path": str(scene.path), "room_type": idx.room_type,
            "bounds": np.round(idx.bounds, 3).tolist(), "categories": idx.categories, "objects": objects,
            "anchors": anchors, "walkable_m2": round(area, 2), "warnings": warnings}


def _check(args: argparse.Namespace) -> int:
    report = inspect_scene(args.file)
    if args.json:
        print(json.dumps(report))
    else:
        b = report["bounds"]
        print(f"scene      {report['scene']} ({report['room_type']}), bounds x {b[0]}..{b[2]} m, y {b[1]}..{b[3]} m, "
              f"walkable {report['walkable_m2']} m^2")
        for cat, names in sorted(report["categories"].items()):
            print(f"category   {cat}: {', '.join(names)}")
        for o in report["objects"]:
            if o["dynamic"]:
                print(f"dynamic    {o['name']} ({o['category']}), {o['mass_kg']} kg")
        for a in report["anchors"]:
            print(f"anchor     {a['name']} ({a['kind']}) at {a['pos']}")
        for w in report["warnings"]:
            print(f"warning    {w}")
        if not report["warnings"]:
            print("ok         no warnings")
    return 1 if report["warnings"] else 0


def run(args: argparse.Namespace) -> int:
    return {"list": _list, "generate": _generate, "check": _check}[args.scenes_command](args)
