"""Render a motion-matched walk along an L-shaped path, to look at it.

    .venv/bin/python scripts/render_walk.py [--out /tmp/render_walk] [--seed 0] [--speed 1.1]

Writes ``walk.mp4`` (follow camera), ``sheet.png`` (8 frames, 2 x 4, of ``--sheet A:B``) and ``top.png`` (top-down
view of the last frame with the path in blue, the pelvis trace in orange and the toe positions in
contact frames as green dots) into ``--out``, and prints the walk's figures (arrival error, path
deviation, foot sliding).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import hsi_sim  # noqa: F401, I001  (picks the GL backend before mujoco is imported)
import mujoco
import numpy as np
from hsi_sim import skeleton as sk
from hsi_sim.checks.metrics import foot_sliding
from hsi_sim.corpus.locomotion import LocomotionDatabase, foot_contacts, synthesize_walk
from hsi_sim.humanoid.model import Humanoid
from hsi_sim.humanoid.placement import scene_qpos_index
from hsi_sim.humanoid.retarget import retarget
from hsi_sim.humanoid.shape import BodyShape
from hsi_sim.render.video import FollowCamera, TrajectoryRenderer, write_mp4, write_png
from hsi_sim.scene.room import HUMANOID_PREFIX, room_with_humanoid

PATH = np.array([[-1.8, -1.4], [1.2, -1.4], [1.2, 0.6]])


def _marks(scene: mujoco.MjvScene, points: np.ndarray, rgba, width: float, line: bool) -> None:
    """Capsules along ``points`` (K, 3) (a polyline) or small spheres at them, drawn into ``scene``."""
    for k in range(len(points) - 1 if line else len(points)):
        if scene.ngeom >= scene.maxgeom:
            return
        g = scene.geoms[scene.ngeom]
        if line:
            mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                                np.asarray(rgba, dtype=np.float32))
            mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_CAPSULE, width, points[k], points[k + 1])
        else:
            mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_SPHERE, np.full(3, width), points[k], np.eye(3).ravel(),
                                np.asarray(rgba, dtype=np.float32))
        scene.ngeom += 1


def _distance_to_path(xy: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Distance (N,) of points (N, 2) to the polyline ``path`` (K, 2)."""
    a, b = path[:-1], path[1:]
    ab = b - a
    t = np.clip(np.einsum("nkj,kj->nk", xy[:, None] - a, ab) / np.sum(ab * ab, axis=1), 0.0, 1.0)
    closest = a + t[..., None] * ab
    return np.linalg.norm(xy[:, None] - closest, axis=-1).min(axis=1)


def _top_view(renderer: TrajectoryRenderer, qpos: np.ndarray, overlay) -> np.ndarray:
    """Straight-down still of ``qpos`` centred on the path (+x to the right, +y up)."""
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    lo, hi = PATH.min(axis=0), PATH.max(axis=0)
    cam.lookat[:] = (0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), 0.0)
    cam.distance, cam.elevation, cam.azimuth = 1.6 * float(np.max(hi - lo)) + 1.0, -90.0, 90.0
    renderer.data.qpos[:] = qpos
    mujoco.mj_forward(renderer.model, renderer.data)
    renderer.renderer.update_scene(renderer.data, camera=cam)
    overlay(renderer.renderer.scene)
    return renderer.renderer.render()


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=Path("/tmp/render_walk"))
    p.add_argument("--seed", type=int, default=None, help="rng seed (default: deterministic best matches)")
    p.add_argument("--speed", type=float, default=1.1)
    p.add_argument("--width", type=int, default=480)
    p.add_argument("--height", type=int, default=360)
    p.add_argument("--azimuth", type=float, default=-120.0, help="camera azimuth, degrees (default -120)")
    p.add_argument("--sheet", default=None, help="frame range A:B of the contact sheet (default the whole walk)")
    args = p.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    t0 = time.perf_counter()
    db = LocomotionDatabase.build()
    t1 = time.perf_counter()
    rng = None if args.seed is None else np.random.default_rng(args.seed)
    piece = synthesize_walk(db, PATH, speed=args.speed, rng=rng)
    t2 = time.perf_counter()
    joints = piece.joints
    pelvis = joints[:, sk.PELVIS, :2]
    mid = slice(piece.events["start_walk"] + 30, piece.events["arrive"] - 30)
    speed = np.linalg.norm(np.diff(pelvis, axis=0), axis=1) * 30.0
    print(f"database   {len(db.quats)} frames of {len(db.names)} clips, {t1 - t0:.2f} s (cached after the first build)")
    print(f"walk       {piece.frames} frames ({piece.frames / 30:.1f} s) in {t2 - t1:.2f} s; events {piece.events}")
    print(f"arrival    {np.linalg.norm(pelvis[-1] - PATH[-1]):.3f} m from the goal; "
          f"path deviation max {_distance_to_path(pelvis, PATH).max():.3f} m")
    print(f"speed      mid-walk {speed[mid].min():.2f}..{speed[mid].max():.2f} m/s (mean {speed[mid].mean():.2f})")
    print(f"sliding    {foot_sliding(joints)['foot_sliding_cm']:.4f} cm/frame; lowest foot joint "
          f"{joints[:, list(sk.FEET), 2].min():.3f} m")
    print(f"source     {piece.source}")

    fit = retarget(joints, fit_scale=False)
    model, _ = room_with_humanoid(BodyShape.default(), size=(6.0, 5.0), furnished=False)
    index = scene_qpos_index(model, Humanoid(), HUMANOID_PREFIX)
    qpos = np.repeat(mujoco.MjData(model).qpos[None], piece.frames, axis=0)
    qpos[:, index] = fit.qpos
    path3 = np.concatenate([PATH, np.full((len(PATH), 1), 0.005)], axis=1)
    contacts = foot_contacts(joints)
    toes = joints[:, list(sk.TOES)][contacts[:, 2:]]

    def overlay(scene: mujoco.MjvScene) -> None:
        _marks(scene, path3, (0.1, 0.3, 0.9, 1.0), 0.01, line=True)

    def overlay_top(scene: mujoco.MjvScene) -> None:
        overlay(scene)
        _marks(scene, np.concatenate([pelvis, np.full((len(pelvis), 1), 0.01)], axis=1)[::2], (0.95, 0.5, 0.1, 1.0),
               0.008, line=True)
        _marks(scene, np.concatenate([toes[:, :2], np.full((len(toes), 1), 0.01)], axis=1), (0.1, 0.7, 0.2, 1.0),
               0.015, line=False)

    camera = FollowCamera(distance=3.4, azimuth=args.azimuth, elevation=-15.0)
    with TrajectoryRenderer(model, args.width, args.height, camera=camera, track_body="humanoid/pelvis",
                            max_geom=20000) as renderer:
        frames = (renderer.frame(q, overlay=overlay) for q in qpos)
        video, count = write_mp4(frames, args.out / "walk.mp4")
        a, b = (int(v) for v in args.sheet.split(":")) if args.sheet else (0, piece.frames)
        picks = np.linspace(max(a, 0), min(b, piece.frames) - 1, 8).astype(int)
        tiles = [renderer.frame(qpos[i], snap=True, overlay=overlay) for i in picks]
        sheet = np.concatenate([np.concatenate(tiles[:4], axis=1), np.concatenate(tiles[4:], axis=1)], axis=0)
        write_png(sheet, args.out / "sheet.png")
        write_png(_top_view(renderer, qpos[-1], overlay_top), args.out / "top.png")
    print(f"wrote      {video} ({count} frames), {args.out / 'sheet.png'}, {args.out / 'top.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
