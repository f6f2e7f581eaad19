"""The main job: a scripted episode rolled out by the trained default policy, with its video,
key frames and physical checks. Reads examples/demo.yaml (scene + instructions) unless --episode
names another file; writes OUT/demo.mp4, OUT/demo.png (the last frame of each stage),
OUT/report.json (the checks report of `hsi-sim check`), OUT/episode.npz / episode.json, and the
exports OUT/demo.glb (animated room, glTF) and OUT/demo.bvh (+ demo.objects.csv; cm, z up)."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from hsi_sim import paths

NAME = "demo"
HELP = "the trained policy's scripted episode: video, key frames, checks report"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder (default out/demo)")
    p.add_argument("--episode", type=Path, default=paths.project_root() / "examples" / "demo.yaml",
                   help="episode YAML (default examples/demo.yaml)")
    p.add_argument("--policy", default=None, help="policy folder (default policies/default)")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from hsi_sim.cli.rollout import stage_printer, summary
    from hsi_sim.cli.run import read_episode_file
    from hsi_sim.export import export_motion, played_motion
    from hsi_sim.render.video import FollowCamera, TrajectoryRenderer, caption, write_png
    from hsi_sim.rollout.session import render_episode, run_episode
    from hsi_sim.scene import load_scene

    spec = read_episode_file(args.episode)
    out = paths.writable_folder(args.out)
    for k, s in enumerate(spec["steps"]):
        print(f"step {k + 1}: {s.text}")
    try:
        ep = run_episode(spec["scene"], spec["steps"], out, args.policy or spec["policy"],
                         tuple(spec["start"]) if spec["start"] else None, spec["seed"], on_stage=stage_printer())
    except KeyboardInterrupt:
        print(f"hsi-sim: interrupted; what was generated is saved in {out}", file=sys.stderr)
        return 130
    exported = export_motion(played_motion(out), out, "demo", ("bvh", "glb"))
    scene = load_scene(spec["scene"])
    video = render_episode(scene, ep, out / "demo.mp4", args.width, args.height)
    data = scene.make_data()
    qpos = np.repeat(data.qpos[None], ep.frames, axis=0)
    qpos[:, scene.qpos_index] = ep.qpos
    if ep.object_names:
        qpos[:, scene.object_qpos_index(ep.object_names)] = ep.object_qpos
    stages = ep.meta["stages"]
    with TrajectoryRenderer(scene.model, args.width // 2, args.height // 2, camera=FollowCamera(),
                            track_body="humanoid/pelvis", max_geom=40000, bounds=scene.index.bounds) as r:
        tiles = [caption(r.frame(qpos[min(s["end_frame"], ep.frames) - 1], snap=True),
                         f"{s['kind']}: {s['text']}"[:48]) for s in stages]
    while len(tiles) % 3:
        tiles.append(np.full_like(tiles[0], 255))
    png = write_png(np.concatenate([np.concatenate(tiles[i: i + 3], axis=1) for i in range(0, len(tiles), 3)]),
                    out / "demo.png")
    tmp = out / ".report.partial.json"
    tmp.write_text(json.dumps(ep.meta.get("checks", {}), indent=2))
    os.replace(tmp, out / "report.json")
    print(summary(ep, out))
    print(f"video     {video}")
    print(f"pictures  {png}")
    print(f"report    {out / 'report.json'}")
    print(f"exports   {', '.join(str(p) for p in exported.values())}")
    return 0
