"""Fit the humanoid to joint positions (a .npy of shape (N, 28, 3), metres, z up, 30 fps) or to
a BVH clip, and save qpos, fitted joints, per-joint errors and the fitted rest shape as .npz."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np

from hsi_sim.errors import UserError

NAME = "retarget"
HELP = "joints (.npy N x 28 x 3) or a BVH clip -> humanoid qpos (.npz)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", type=Path, help="joints .npy (N, 28, 3) or .bvh clip")
    p.add_argument("--out", type=Path, required=True, help="output .npz")
    p.add_argument("--no-scale-fit", action="store_true", help="keep the default 1.70 m humanoid")
    p.add_argument("--video", action="store_true", help="also render <out>.mp4 in a simple room")


def load_joints(path: Path) -> np.ndarray:
    """Joint positions (N, 28, 3) from a .npy or .bvh file, validated."""
    from hsi_sim import skeleton as sk

    if not path.is_file():
        raise UserError(f"input {path} not found; give a .npy (N, 28, 3) or a .bvh file")
    if path.suffix.lower() == ".bvh":
        from hsi_sim.mocap import load_clip

        return load_clip(path)
    if path.suffix.lower() != ".npy":
        raise UserError(f"input {path} must be .npy (N, 28, 3) or .bvh")
    try:
        arr = np.load(path, allow_pickle=False)
    except ValueError as exc:
        raise UserError(f"{path} is not a plain numeric .npy array ({exc}); save it with numpy.save") from exc
    try:
        return sk.check_joints(arr, f"joints in {path}").reshape(-1, sk.NUM_JOINTS, 3)
    except ValueError as exc:
        raise UserError(str(exc)) from exc


def run(args: argparse.Namespace) -> int:
    from hsi_sim.humanoid.retarget import retarget

    joints = load_joints(args.input)
    out: Path = args.out if args.out.suffix == ".npz" else args.out.with_suffix(".npz")
    if not out.parent.exists() or not os.access(out.parent, os.W_OK):
        raise UserError(f"cannot write {out}: folder {out.parent} is missing or not writable")
    fit = retarget(joints, fit_scale=not args.no_scale_fit)
    tmp = out.with_name(f".{out.stem}.partial.npz")
    np.savez_compressed(tmp, qpos=fit.qpos, joints=fit.joints, targets=joints, error=fit.error,
                        rest=fit.humanoid.shape.rest, fps=np.float64(30.0))
    os.replace(tmp, out)
    summary = {"frames": int(len(joints)), "mean_error_mm": round(fit.mean_error_mm, 3),
               "max_error_mm": round(float(fit.error.max() * 1000), 3), "height_m": round(fit.humanoid.shape.height, 3),
               "out": str(out)}
    if args.video:
        from hsi_sim.cli.demo import render_in_room

        summary["video"] = str(render_in_room(fit, out.with_suffix(".mp4"))[0])
    print(json.dumps(summary))
    return 0
