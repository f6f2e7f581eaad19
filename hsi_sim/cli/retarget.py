"""Fit the humanoid to joint positions (a .npy of shape (N, 28, 3), metres, z up, 30 fps) or to
a BVH clip, and save qpos, fitted joints, per-joint errors and the fitted rest shape as .npz.

A SMPL-X-style .npz (`hsi-sim export --format smplx`, AMASS key names trans / root_orient /
pose_body, see hsi_sim.export.smplx) is imported instead of fitted: its rotations drive the
humanoid of its ``rest`` shape (the default one without it) directly, resampled to 30 fps; the
error is then the distance to the file's ``joints`` (none without them)."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from hsi_sim.errors import UserError

if TYPE_CHECKING:
    from hsi_sim.humanoid.retarget import RetargetResult

NAME = "retarget"
HELP = "joints (.npy N x 28 x 3), a BVH clip or a SMPL-X-style .npz -> humanoid qpos (.npz)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", type=Path, help="joints .npy (N, 28, 3), .bvh clip or SMPL-X-style .npz")
    p.add_argument("--out", type=Path, required=True, help="output .npz")
    p.add_argument("--no-scale-fit", action="store_true", help="keep the default 1.70 m humanoid")
    p.add_argument("--video", action="store_true", help="also render <out>.mp4 in a simple room")


def load_joints(path: Path) -> np.ndarray:
    """Joint positions (N, 28, 3) from a .npy or .bvh file, validated."""
    from hsi_sim import skeleton as sk

    if not path.is_file():
        raise UserError(f"input {path} not found; give a .npy (N, 28, 3), a .bvh or a SMPL-X-style .npz file")
    if path.suffix.lower() == ".bvh":
        from hsi_sim.mocap import load_clip

        return load_clip(path)
    if path.suffix.lower() != ".npy":
        raise UserError(f"input {path} must be .npy (N, 28, 3), .bvh or a SMPL-X-style .npz")
    try:
        arr = np.load(path, allow_pickle=False)
    except ValueError as exc:
        raise UserError(f"{path} is not a plain numeric .npy array ({exc}); save it with numpy.save") from exc
    try:
        return sk.check_joints(arr, f"joints in {path}").reshape(-1, sk.NUM_JOINTS, 3)
    except ValueError as exc:
        raise UserError(str(exc)) from exc


def import_smplx(path: Path) -> tuple[RetargetResult, np.ndarray]:
    """A SMPL-X-style .npz as a RetargetResult at 30 fps (no fitting) and its target joints (the
    file's ``joints``, else the imported ones)."""
    from hsi_sim.export.smplx import from_smplx, load_smplx, resample_pose, unit_joints
    from hsi_sim.humanoid.model import Humanoid
    from hsi_sim.humanoid.retarget import RetargetResult
    from hsi_sim.humanoid.shape import BodyShape
    from hsi_sim.mocap.bvh import resample

    data = load_smplx(path)
    root, local, fps = from_smplx(data)
    root, local = resample_pose(root, local, fps, 30.0)
    humanoid = Humanoid(BodyShape(data["rest"]) if "rest" in data else BodyShape.default())
    qpos = humanoid.pose_to_qpos(root, local)
    joints = humanoid.joints_from_qpos(qpos)
    given = unit_joints(data)
    targets = joints if given is None else resample(given, fps, 30.0)[: len(joints)]
    return RetargetResult(qpos, joints, np.linalg.norm(joints - targets, axis=-1), humanoid), targets


def run(args: argparse.Namespace) -> int:
    from hsi_sim.humanoid.retarget import retarget

    out: Path = args.out if args.out.suffix == ".npz" else args.out.with_suffix(".npz")
    if args.input.suffix.lower() == ".npz" and args.input.is_file():
        fit, joints = import_smplx(args.input)
    else:
        joints = load_joints(args.input)
    if not out.parent.exists() or not os.access(out.parent, os.W_OK):
        raise UserError(f"cannot write {out}: folder {out.parent} is missing or not writable")
    if args.input.suffix.lower() != ".npz":
        fit = retarget(joints, fit_scale=not args.no_scale_fit)
    tmp = out.with_name(f".{out.stem}.partial.npz")
    np.savez_compressed(tmp, qpos=fit.qpos, joints=fit.joints, targets=joints, error=fit.error,
                        rest=fit.humanoid.shape.rest, fps=np.float64(30.0))
    os.replace(tmp, out)
    summary = {"frames": int(len(joints)), "mean_error_mm": round(fit.mean_error_mm, 3),
               "max_error_mm": round(float(fit.error.max() * 1000), 3), "height_m": round(fit.humanoid.shape.height, 3),
               "out": str(out)}
    if args.video:
        summary["video"] = str(render_in_room(fit, out.with_suffix(".mp4")))
    print(json.dumps(summary))
    return 0


def render_in_room(fit: "RetargetResult", path: Path, width: int = 640, height: int = 480) -> Path:
    """MP4 of a retargeting result in an empty room big enough for its path (side follow camera)."""
    from tqdm import tqdm

    from hsi_sim.humanoid.placement import scene_qpos_index
    from hsi_sim.render.video import FollowCamera, TrajectoryRenderer, write_mp4
    from hsi_sim.scene.room import HUMANOID_PREFIX, room_with_humanoid

    reach = np.abs(fit.joints[..., :2]).max(axis=(0, 1))
    model, _ = room_with_humanoid(fit.humanoid.shape, size=(max(6.0, 2.0 * reach[0] + 1.5), max(5.0, 2.0 * reach[1] + 1.5)))
    qpos = np.repeat(model.qpos0[None], len(fit.qpos), axis=0)
    qpos[:, scene_qpos_index(model, fit.humanoid, HUMANOID_PREFIX)] = fit.qpos
    with TrajectoryRenderer(model, width, height, camera=FollowCamera(azimuth=-105.0),
                            track_body=HUMANOID_PREFIX + "pelvis") as renderer:
        video, _ = write_mp4(tqdm(renderer.frames(qpos), total=len(qpos), desc="render", unit="frame"), path)
    return video
