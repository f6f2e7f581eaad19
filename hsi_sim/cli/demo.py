"""The main job: a scripted episode rolled out by the trained default policy, with its video,
key frames and physical checks. Reads examples/demo.yaml (scene + instructions) unless --episode
names another file; writes OUT/episode.npz / episode.json, OUT/report.json (the checks report of
`hsi-sim check`), the exports OUT/demo.bvh (+ demo.objects.csv; cm, z up) and OUT/demo.glb
(animated room, glTF), OUT/demo.mp4 and OUT/demo.png (the last frame of each stage).

The same outcome as `hsi-sim rollout` / `run` (:func:`hsi_sim.cli.rollout.episode_outcome`):
exit 0 when the episode succeeds; 1 when it ran but failed (the reason is printed), after writing
all of the files above all the same, since a failed demo is the one to look at; 130 on Ctrl-C,
saying what is on disk: nothing during setup (an earlier demo in OUT is left alone), else the
partial episode; a Ctrl-C while the demo's own files are written marks episode.json
(``"interrupted_during": "demo files"``, ``"demo": {"files": [...], "complete": false}``) and
keeps the files done so far (each written atomically; demo.mp4 holds the frames encoded).

OUT is always replaced (`make demo` runs again): as soon as a new episode record is written, the
earlier demo's files are removed, so that none of them passes for this run's."""

from __future__ import annotations

import argparse
import json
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


DEMO_FILES = ("report.json", "demo.bvh", "demo.objects.csv", "demo.glb", "demo.mp4", "demo.png")


def _record_stamp(out: Path):
    """Which episode record ``out`` holds now (its episode.json's inode, time and size), or None."""
    try:
        st = (out / "episode.json").stat()
    except OSError:
        return None
    return st.st_ino, st.st_mtime_ns, st.st_size


def key_frames(scene, ep, path: Path, width: int, height: int) -> Path:
    """The last frame of each stage, captioned, three to a row, as a PNG."""
    import numpy as np

    from hsi_sim.episode.record import scene_qpos
    from hsi_sim.render.video import FollowCamera, TrajectoryRenderer, caption, write_png

    qpos = scene_qpos(scene, ep)
    stages = ep.meta["stages"] or [{"end_frame": ep.frames, "kind": "start", "text": ""}]
    with TrajectoryRenderer(scene.model, width, height, camera=FollowCamera(),
                            track_body="humanoid/pelvis", max_geom=40000, bounds=scene.index.bounds) as r:
        tiles = [caption(r.frame(qpos[max(1, min(s["end_frame"], ep.frames)) - 1], snap=True),
                         f"{s['kind']}: {s['text']}"[:48]) for s in stages]
    while len(tiles) % 3:
        tiles.append(np.full_like(tiles[0], 255))
    return write_png(np.concatenate([np.concatenate(tiles[i: i + 3], axis=1) for i in range(0, len(tiles), 3)]), path)


def demo_files(scene_ref: str, ep, out: Path, width: int, height: int) -> list[str]:
    """report.json, the exports, demo.mp4 and demo.png of a saved episode (failed or not); the
    lines that say where they are. Ctrl-C: the record is marked and :class:`Interrupted` raised."""
    from hsi_sim.episode.record import atomic_write, save_meta
    from hsi_sim.export import export_motion, played_motion
    from hsi_sim.rollout.session import Interrupted, deferred_interrupt, render_episode
    from hsi_sim.scene import load_scene

    written: list[Path] = []
    counted: list[int] = []
    try:
        report = out / "report.json"
        atomic_write(report, lambda tmp: Path(tmp).write_text(json.dumps(ep.meta.get("checks", {}), indent=2)))
        written.append(report)
        exported = export_motion(played_motion(out), out, "demo", ("bvh", "glb"))
        written += exported.values()
        scene = load_scene(scene_ref)
        written.append(render_episode(scene, ep, out / "demo.mp4", width, height, frames_written=counted))
        written.append(key_frames(scene, ep, out / "demo.png", width // 2, height // 2))
    except KeyboardInterrupt:
        if counted and counted[0] and (out / "demo.mp4") not in written:
            written.append(out / "demo.mp4")  # the frames encoded before the Ctrl-C
        ep.meta.update(interrupted=True, interrupted_during="demo files",
                       demo={"files": [p.name for p in written], "complete": False})
        with deferred_interrupt():
            save_meta(out, ep.meta)
        print(f"hsi-sim: the demo's files written before the interrupt: "
              f"{', '.join(p.name for p in written) or 'none'}", file=sys.stderr)
        raise Interrupted("demo files", out) from None
    return [f"video     {out / 'demo.mp4'}", f"pictures  {out / 'demo.png'}", f"report    {report}",
            f"exports   {', '.join(str(p) for p in exported.values())}"]


def run(args: argparse.Namespace) -> int:
    from hsi_sim.cli.rollout import episode_outcome, stage_printer
    from hsi_sim.cli.run import read_episode_file
    from hsi_sim.rollout.session import run_episode

    spec = read_episode_file(args.episode)
    out = Path(args.out)  # created by run_episode after setup: a Ctrl-C before it writes nothing
    for k, s in enumerate(spec["steps"]):
        print(f"step {k + 1}: {s.text}")
    before = _record_stamp(out)

    def episode():
        try:  # overwrite: `make demo` replaces the demo it wrote last time
            return run_episode(spec["scene"], spec["steps"], out, args.policy or spec["policy"],
                               tuple(spec["start"]) if spec["start"] else None, spec["seed"],
                               on_stage=stage_printer(), overwrite=True)
        finally:
            if _record_stamp(out) != before:  # a new record: the earlier demo's files are not its own
                for name in DEMO_FILES:
                    (out / name).unlink(missing_ok=True)

    return episode_outcome(episode, out, False,
                           then=lambda ep: demo_files(spec["scene"], ep, out, args.width, args.height))
