"""The main job at this stage: real human motion retargeted onto the humanoid in a library scene.

Loads a scene (``living_room_01`` by default) and a clip from the motion data (a Bandai-Namco
walk), finds the longest straight walkable line of the room, lays the walk along it, fits the
humanoid's bone lengths and qpos to it, and writes into ``--out``:
``demo.mp4`` (the walk), ``demo.png`` (a 2x2 sheet of frames), ``voxels.png`` (the dual voxel
grid the model would see where the walk passes closest to furniture, current grid blue,
predictive grid orange),
``trajectory.npz`` and ``report.json`` (the physical checks of ``hsi-sim check``).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from hsi_sim.errors import UserError

NAME = "demo"
HELP = "a mocap walk through a library scene: video, voxel picture, checks report"
DEFAULT_CLIP = "bandai-namco/dataset-2/data/dataset-2_walk_normal_001.bvh"
DEFAULT_SCENE = "living_room_01"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder (default out/demo)")
    p.add_argument("--scene", default=DEFAULT_SCENE, help=f"library scene name or MJCF path (default {DEFAULT_SCENE})")
    p.add_argument("--clip", type=Path, help=f"BVH file (default: <mocap>/{DEFAULT_CLIP})")
    p.add_argument("--seconds", type=float, default=8.0, help="longest stretch to play, seconds (default 8)")
    p.add_argument("--shadows", action="store_true", help="render shadows")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)


def _output_dir(path: Path) -> Path:
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / ".write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise UserError(f"cannot write to output folder {path} ({exc.strerror}); choose another with --out") from exc
    return path


def _clip_path(arg: Path | None) -> Path:
    from hsi_sim.paths import mocap_root

    if arg is not None:
        if not arg.is_file():
            raise UserError(f"clip {arg} not found; give an existing .bvh file")
        return arg
    root = mocap_root()
    if root is None or not (root / DEFAULT_CLIP).is_file():
        raise UserError("no motion data found; set HSI_SIM_MOCAP to the mocap folder (README, 'Motion data') or pass --clip FILE.bvh")
    return root / DEFAULT_CLIP


def longest_straight_walk(nav, rng: np.random.Generator, tries: int = 3000) -> tuple[np.ndarray, np.ndarray]:
    """The longest of ``tries`` random walkable segments whose straight line is walkable."""
    cells = np.argwhere(nav.walkable)
    if len(cells) < 2:
        raise UserError("the scene has no walkable floor for the demo walk")
    best, best_len = None, 0.0
    for _ in range(tries):
        a, b = nav.to_xy(cells[rng.integers(len(cells), size=2)])
        length = float(np.linalg.norm(b - a))
        if length > best_len and nav.line_walkable(a, b):
            best, best_len = (a, b), length
    if best is None:
        raise UserError("the scene has no straight walkable stretch for the demo walk")
    return best


def lay_along(joints: np.ndarray, start: np.ndarray, end: np.ndarray, margin: float = 0.3) -> np.ndarray:
    """A clip (N, 28, 3) turned so its pelvis travels from ``start`` towards ``end`` (by its own
    overall direction of travel, not its first frame's facing), cut ``margin`` m before ``end``."""
    from hsi_sim import skeleton as sk

    start, end = np.asarray(start, dtype=np.float64), np.asarray(end, dtype=np.float64)
    length = float(np.linalg.norm(end - start))
    pelvis = joints[:, 0, :2] - joints[0, 0, :2]
    far = int(np.argmax(np.linalg.norm(pelvis, axis=1) >= length)) or len(joints) - 1
    travel = np.arctan2(pelvis[far, 1], pelvis[far, 0])
    want = np.arctan2(*(end - start)[::-1])
    rot = sk.yaw_matrix(want - travel)
    placed = (joints - np.array([joints[0, 0, 0], joints[0, 0, 1], 0.0])) @ rot.T + np.array([start[0], start[1], 0.0])
    direction = (end - start) / max(length, 1e-9)
    progress = (placed[:, 0, :2] - start) @ direction
    done = np.flatnonzero(progress >= length - margin)
    return placed[: max(int(done[0]) if len(done) else len(placed), 2)]


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from hsi_sim.checks.trajectory import Trajectory, run_checks, save_trajectory
    from hsi_sim.conditions.voxels import LOCOMOTION, DynamicStamp, LocalVoxelizer, predictive_centre
    from hsi_sim.humanoid.retarget import retarget
    from hsi_sim.mocap import load_clip
    from hsi_sim.render.video import FollowCamera, TrajectoryRenderer, write_mp4, write_png
    from hsi_sim.render.voxels import PREDICTIVE_RGBA, add_grid, add_outline
    from hsi_sim.scene import load_scene
    from hsi_sim.skeleton import heading

    if args.seconds <= 0 or args.width < 16 or args.height < 16:
        raise UserError("--seconds must be positive and --width/--height at least 16 pixels")
    out = _output_dir(args.out)
    clip = _clip_path(args.clip)
    t0 = time.perf_counter()
    layout = load_scene(args.scene)
    start, end = longest_straight_walk(layout.walkable(), np.random.default_rng(0))
    joints = lay_along(load_clip(clip)[: int(round(args.seconds * 30))], start, end)
    fit = retarget(joints)
    scene = load_scene(args.scene, shape=fit.humanoid.shape)
    t_fit = time.perf_counter() - t0

    data = scene.make_data()
    qpos = np.repeat(data.qpos[None], len(fit.qpos), axis=0)
    qpos[:, scene.qpos_index] = fit.qpos
    d = end - start
    camera = FollowCamera(azimuth=float(np.degrees(np.arctan2(d[1], d[0]))) - 100.0)
    with TrajectoryRenderer(scene.model, args.width, args.height, shadows=args.shadows, camera=camera,
                            track_body="humanoid/pelvis", max_geom=40000, bounds=scene.index.bounds) as renderer:
        frames = tqdm(renderer.frames(qpos), total=len(qpos), desc="render", unit="frame")
        video, count = write_mp4(frames, out / "demo.mp4")
        picks = np.linspace(0, len(qpos) - 1, 4).astype(int)
        tiles = [renderer.frame(qpos[i], snap=True) for i in picks]
        voxelizer = LocalVoxelizer(scene.grid(), dynamic=DynamicStamp(scene.model))

        def grids_at(f: int):
            p, h = fit.joints[f, 0, :2], float(heading(fit.joints[f]))
            return p, h, voxelizer.dual(p, h, LOCOMOTION, end, data, outside_occupied=False)

        # the still shows the walk where the character sees the most furniture (walls left out)
        mid = max(range(0, len(qpos), 5), key=lambda f: int(grids_at(f)[2].sum()))
        pelvis, yaw, dual = grids_at(mid)
        ahead = predictive_centre(pelvis, LOCOMOTION, end)

        def overlay(mjv_scene) -> None:
            add_grid(mjv_scene, dual[0], pelvis, yaw)
            add_outline(mjv_scene, pelvis, yaw)
            add_grid(mjv_scene, dual[1], ahead, yaw, rgba=PREDICTIVE_RGBA)
            add_outline(mjv_scene, ahead, yaw, rgba=(0.6, 0.3, 0.0, 1.0))

        renderer.camera_cfg.distance, renderer.camera_cfg.elevation = 3.0, -35.0
        voxels = write_png(renderer.frame(qpos[mid], snap=True, overlay=overlay), out / "voxels.png")
    sheet = np.concatenate([np.concatenate(tiles[:2], axis=1), np.concatenate(tiles[2:], axis=1)], axis=0)
    png = write_png(sheet, out / "demo.png")

    traj_path = save_trajectory(out / "trajectory.npz", Trajectory(
        scene=str(scene.path or args.scene), qpos=fit.qpos, rest=fit.humanoid.shape.rest))
    report = run_checks(traj_path)
    tmp = out / ".report.partial.json"
    tmp.write_text(json.dumps(report, indent=2))
    os.replace(tmp, out / "report.json")

    print(f"scene     {scene.name} ({scene.index.room_type}), walk {np.linalg.norm(end - start):.2f} m "
          f"from ({start[0]:.2f}, {start[1]:.2f}) to ({end[0]:.2f}, {end[1]:.2f})")
    print(f"clip      {clip} ({len(joints)} frames at 30 fps)")
    print(f"retarget  mean joint error {fit.mean_error_mm:.2f} mm, max {fit.error.max() * 1000:.1f} mm, "
          f"humanoid about {fit.humanoid.shape.height:.2f} m, {t_fit:.1f} s")
    pen = report.get("penetration", {})
    slide = report.get("foot_sliding", {})
    print(f"checks    Pene%scene {100 * pen['pene_scene']:.3f} %, Pene_mean {pen['pene_mean_m']:.3f} m, "
          f"Pene_max {pen['pene_max_m']:.3f} m, foot sliding {slide['foot_sliding_cm']:.3f} cm/frame")
    print(f"video     {video} ({count} frames)")
    print(f"pictures  {png}, {voxels}")
    print(f"report    {out / 'report.json'}")
    return 0
