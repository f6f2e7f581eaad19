"""A composed interaction of real human motion in a library scene (no learned model): the corpus
builder's output played on the humanoid, to compare the model's episodes with.

Composes one corpus sequence (``hsi_sim.corpus.build``: motion-matched walking on real clips,
sitting, picking up, carrying and putting down objects, in-place actions) in ``--scene``
(``living_room_01`` by default), fits the MuJoCo humanoid to it, and writes into ``--out``:
``demo.mp4`` (captioned with each stage's instruction), ``demo.png`` (key frames of the first
stages), ``voxels.png`` (the dual voxel grid the model would see at the first reach: current
grid blue, predictive grid orange), ``trajectory.npz`` and ``report.json`` (the physical checks
of ``hsi-sim check``, with a drop test of every object that was moved).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from hsi_sim.errors import UserError
from hsi_sim.paths import writable_folder

NAME = "compose"
HELP = "a corpus-style interaction composed from real clips (needs the motion data): video, pictures, checks"
DEFAULT_SCENE = "living_room_01"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("out/compose"), help="output folder (default out/compose)")
    p.add_argument("--scene", default=DEFAULT_SCENE, help=f"library scene name or MJCF path (default {DEFAULT_SCENE})")
    p.add_argument("--seconds", type=float, default=45.0, help="length of the interaction, seconds (default 45)")
    p.add_argument("--seed", type=int, default=10, help="which interaction (default 10: lie, sit, pick up, drink, carry, put down)")
    p.add_argument("--shadows", action="store_true", help="render shadows")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)


def run(args: argparse.Namespace) -> int:
    import mujoco
    from tqdm import tqdm

    from hsi_sim.checks.trajectory import Trajectory, run_checks, save_trajectory
    from hsi_sim.conditions.voxels import DynamicStamp, LocalVoxelizer, predictive_centre
    from hsi_sim.corpus.build import build_one
    from hsi_sim.corpus.playback import sequence_qpos
    from hsi_sim.paths import mocap_root
    from hsi_sim.render.video import FollowCamera, TrajectoryRenderer, caption, write_mp4, write_png
    from hsi_sim.render.voxels import PREDICTIVE_RGBA, add_grid, add_outline
    from hsi_sim.scene import load_scene
    from hsi_sim.skeleton import heading

    if args.seconds <= 0 or args.width < 16 or args.height < 16:
        raise UserError("--seconds must be positive and --width/--height at least 16 pixels")
    out = writable_folder(args.out)
    if mocap_root() is None:
        raise UserError("no motion data found; set HSI_SIM_MOCAP to the mocap folder (README, 'Motion data')")
    load_scene(args.scene)  # a bad scene name or file fails here, before any work
    t0 = time.perf_counter()
    corpus = build_one(args.seed, args.scene, args.seed, "train", seconds=(args.seconds, args.seconds + 1.0))
    seq, segments = corpus.sequences[0], corpus.segments
    t_build = time.perf_counter() - t0
    scene, qpos, fit = sequence_qpos(seq)
    data = scene.make_data()
    label = np.full(seq.frames, "", dtype=object)
    for s in segments:
        label[s.start: s.end] = f"{s.stage}: {s.texts[0]}"

    with TrajectoryRenderer(scene.model, args.width, args.height, shadows=args.shadows, camera=FollowCamera(),
                            track_body="humanoid/pelvis", max_geom=40000, bounds=scene.index.bounds) as renderer:
        frames = (caption(img, label[i]) for i, img in
                  enumerate(tqdm(renderer.frames(qpos), total=seq.frames, desc="render", unit="frame")))
        video, count = write_mp4(frames, out / "demo.mp4")
        keys = [s for s in segments if s.stage != "locomotion"][:6] or segments[:6]
        tiles = [caption(renderer.frame(qpos[k], snap=True), label[k]) for k in
                 [min(s.key_frame if s.key_frame is not None else (s.start + s.end) // 2, seq.frames - 1) for s in keys]]
        # the dual voxel grid at the first reach (else at the middle of the first stage)
        reach = next((s for s in segments if s.stage == "reach"), segments[0])
        f = reach.start
        pelvis, yaw = fit.joints[f, 0, :2], float(heading(fit.joints[f]))
        goal = np.array(reach.hand_goal[:2] if reach.hand_goal else reach.pelvis_goal or pelvis)
        data.qpos[:] = qpos[f]
        mujoco.mj_kinematics(scene.model, data)
        voxelizer = LocalVoxelizer(scene.grid(), dynamic=DynamicStamp(scene.model))
        dual = voxelizer.dual(pelvis, yaw, reach.stage, goal, data, outside_occupied=False)
        ahead = predictive_centre(pelvis, reach.stage, goal)
        ahead = pelvis if ahead is None else ahead

        def overlay(mjv_scene) -> None:
            add_grid(mjv_scene, dual[0], pelvis, yaw)
            add_outline(mjv_scene, pelvis, yaw)
            add_grid(mjv_scene, dual[1], ahead, yaw, rgba=PREDICTIVE_RGBA)
            add_outline(mjv_scene, ahead, yaw, rgba=(0.6, 0.3, 0.0, 1.0))

        renderer.camera_cfg.distance, renderer.camera_cfg.elevation = 3.0, -35.0
        voxels = write_png(caption(renderer.frame(qpos[f], snap=True, overlay=overlay), f"dual voxel grid: {label[f]}"),
                           out / "voxels.png")
    while len(tiles) % 3:
        tiles.append(np.full_like(tiles[0], 255))
    sheet = np.concatenate([np.concatenate(tiles[i: i + 3], axis=1) for i in range(0, len(tiles), 3)], axis=0)
    png = write_png(sheet, out / "demo.png")

    traj_path = save_trajectory(out / "trajectory.npz", Trajectory(
        scene=str(scene.path or args.scene), qpos=fit.qpos, rest=fit.humanoid.shape.rest,
        object_names=tuple(seq.object_names), object_qpos=seq.object_pose if seq.object_names else None))
    report = run_checks(traj_path)
    tmp = out / ".report.partial.json"
    tmp.write_text(json.dumps(report, indent=2))
    os.replace(tmp, out / "report.json")

    print(f"scene     {scene.name} ({scene.index.room_type}): {seq.frames / 30:.1f} s, {len(segments)} stages, "
          f"composed in {t_build:.1f} s")
    for s in segments:
        if s.stage != "locomotion" or s.motion_type == "carry":
            print(f"  {s.start / 30:6.1f} s  {s.stage:<17} {s.texts[0]}")
    print(f"retarget  mean joint error {fit.mean_error_mm:.2f} mm")
    pen, slide = report["penetration"], report["foot_sliding"]
    print(f"checks    Pene%scene {100 * pen['pene_scene']:.3f} %, Pene_mean {pen['pene_mean_m']:.3f} m, "
          f"Pene_max {pen['pene_max_m']:.3f} m, foot sliding {slide['foot_sliding_cm']:.3f} cm/frame")
    for o in report.get("objects", []):
        print(f"          {o['object']} released: at rest {o['came_to_rest']} on {o['support']}")
    print(f"video     {video} ({count} frames)")
    print(f"pictures  {png}, {voxels}")
    print(f"report    {out / 'report.json'}")
    return 0
