"""The main job at this stage: real human motion retargeted onto the humanoid in a simple room.

Loads a clip from the motion data (a Bandai-Namco walk by default), fits the humanoid's bone
lengths and qpos to it, places it in the room, and renders ``demo.mp4`` plus ``demo.png`` (a
2x2 sheet of frames) into ``--out``. Prints the paths and the retargeting error.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from hsi_sim.errors import UserError

NAME = "demo"
HELP = "retarget a mocap clip onto the humanoid in a room and render MP4 + PNG"
DEFAULT_CLIP = "bandai-namco/dataset-2/data/dataset-2_walk_normal_001.bvh"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder (default out/demo)")
    p.add_argument("--clip", type=Path, help=f"BVH file (default: <mocap>/{DEFAULT_CLIP})")
    p.add_argument("--seconds", type=float, default=8.0, help="length to play, seconds (default 8)")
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


def place_in_room(joints: np.ndarray, start_xy: tuple[float, float] = (-4.4, -1.3)) -> np.ndarray:
    """Move a clip (N, 28, 3) so its first frame is at ``start_xy`` facing +x (heading 0)."""
    from hsi_sim import skeleton as sk

    canon, _, _ = sk.canonicalize(joints[None])
    canon = canon[0]
    canon[..., 0] += start_xy[0]
    canon[..., 1] += start_xy[1]
    return canon


def render_in_room(fit, path: Path, width: int = 640, height: int = 480, shadows: bool = False):
    """Render a retargeting result in a simple room sized to its path; returns (mp4 path, stills)."""
    from tqdm import tqdm

    from hsi_sim.humanoid.placement import scene_qpos_index
    from hsi_sim.render.video import FollowCamera, TrajectoryRenderer, write_mp4
    from hsi_sim.scene.room import HUMANOID_PREFIX, room_with_humanoid

    reach = np.abs(fit.joints[..., :2]).max(axis=(0, 1))  # room big enough for the clip's path
    size = (max(6.0, 2.0 * reach[0] + 1.5), max(5.0, 2.0 * reach[1] + 1.5))
    model, _ = room_with_humanoid(fit.humanoid.shape, size=size)
    qpos = np.repeat(model.qpos0[None], len(fit.qpos), axis=0)
    qpos[:, scene_qpos_index(model, fit.humanoid, HUMANOID_PREFIX)] = fit.qpos
    camera = FollowCamera(azimuth=-105.0)  # from the side of the walk, slightly ahead
    with TrajectoryRenderer(model, width, height, shadows=shadows, camera=camera,
                            track_body=HUMANOID_PREFIX + "pelvis") as renderer:
        frames = tqdm(renderer.frames(qpos), total=len(qpos), desc="render", unit="frame")
        video, count = write_mp4(frames, path)
        picks = np.linspace(0, len(qpos) - 1, 4).astype(int)
        stills = [renderer.frame(qpos[i], snap=True) for i in picks]
    return video, count, stills


def run(args: argparse.Namespace) -> int:
    from hsi_sim.humanoid.retarget import retarget
    from hsi_sim.mocap import load_clip
    from hsi_sim.render.video import write_png

    if args.seconds <= 0 or args.width < 16 or args.height < 16:
        raise UserError("--seconds must be positive and --width/--height at least 16 pixels")
    out = _output_dir(args.out)
    clip = _clip_path(args.clip)
    t0 = time.perf_counter()
    joints = place_in_room(load_clip(clip)[: int(round(args.seconds * 30))])
    fit = retarget(joints)
    t_fit = time.perf_counter() - t0
    video, count, tiles = render_in_room(fit, out / "demo.mp4", args.width, args.height, args.shadows)
    sheet = np.concatenate([np.concatenate(tiles[:2], axis=1), np.concatenate(tiles[2:], axis=1)], axis=0)
    png = write_png(sheet, out / "demo.png")
    print(f"clip      {clip} ({len(joints)} frames at 30 fps)")
    print(f"humanoid  estimated height {fit.humanoid.shape.height:.2f} m (bones and rigid parts fitted to the clip)")
    print(f"retarget  mean joint error {fit.mean_error_mm:.2f} mm, max {fit.error.max() * 1000:.1f} mm, {t_fit:.2f} s")
    print(f"video     {video} ({count} frames)")
    print(f"picture   {png}")
    return 0
