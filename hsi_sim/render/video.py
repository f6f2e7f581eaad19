"""Offscreen rendering of a scene + humanoid trajectory to PNG and MP4 with ``mujoco.Renderer``.

The camera follows a body (the pelvis by default): its look-at point is the body's position
smoothed by a first-order filter with time constant ``smoothing_s`` seconds, at a fixed
azimuth and elevation (degrees) and distance (m). When a wall or piece of furniture would stand
between camera and body (``mj_ray`` from the look-at point backwards over the scene's geom
groups), the camera swings (at most ``turn_rate`` degrees/s; stills jump) to the nearest
azimuth, in 15-degree steps, with a clear view; if there is none it takes the clearest one and
moves in to 0.25 m in front of the obstacle. Files are written atomically (temporary file,
then rename); an interrupted video keeps the frames rendered so far.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Iterator

import mujoco
import numpy as np

from hsi_sim.gl import NoGLBackend, ensure_context_class, no_backend_message, revive_egl_display


@dataclass
class FollowCamera:
    """A free camera that tracks a body; angles in degrees, distances in metres."""

    distance: float = 3.6
    azimuth: float = 140.0
    elevation: float = -18.0
    height: float = 0.9  # look-at height above the floor (z of the look-at point)
    smoothing_s: float = 0.4
    avoid_walls: bool = True  # turn, then shorten, so no scene geom stands between camera and body
    min_distance: float = 0.8
    turn_rate: float = 90.0  # degrees per second the camera may swing round to find a clear view
    scene_groups: tuple[int, ...] = (0, 1)  # geom groups that can block the view (not the humanoid)

    def make(self) -> mujoco.MjvCamera:
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.distance, cam.azimuth, cam.elevation = self.distance, self.azimuth, self.elevation
        return cam


def open_renderer(model: mujoco.MjModel, width: int, height: int, max_geom: int = 10000) -> mujoco.Renderer:
    """A ``mujoco.Renderer``, or :class:`NoGLBackend` with a one-line fix when no GL works."""
    if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
        model.vis.global_.offwidth = max(width, model.vis.global_.offwidth)
        model.vis.global_.offheight = max(height, model.vis.global_.offheight)
    try:
        ensure_context_class()
        revive_egl_display()
        return mujoco.Renderer(model, height=height, width=width, max_geom=max_geom)
    except Exception as exc:  # MuJoCo raises RuntimeError, ImportError or OSError by backend
        raise NoGLBackend(no_backend_message(str(exc).splitlines()[0] if str(exc) else type(exc).__name__)) from exc


class TrajectoryRenderer:
    """Renders frames of qpos trajectories of one model with a following camera."""

    def __init__(self, model: mujoco.MjModel, width: int = 640, height: int = 480, shadows: bool = False,
                 camera: FollowCamera | None = None, track_body: str | int = 0, fps: float = 30.0,
                 max_geom: int = 10000, bounds: np.ndarray | None = None) -> None:
        """``bounds`` (xmin, ymin, xmax, ymax): keep the camera above the room's floor area, so it
        cannot look in over the top of a wall."""
        self.model = model
        self.bounds = None if bounds is None else np.asarray(bounds, dtype=np.float64)
        self.data = mujoco.MjData(model)
        self.renderer = open_renderer(model, width, height, max_geom)
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = bool(shadows)
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        self.camera_cfg = camera or FollowCamera()
        self.camera = self.camera_cfg.make()
        self.body = model.body(track_body).id if isinstance(track_body, str) else int(track_body)
        self.fps = float(fps)
        self._lookat: np.ndarray | None = None
        self._azimuth: float | None = None

    def close(self) -> None:
        self.renderer.close()

    def __enter__(self) -> "TrajectoryRenderer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def frame(self, qpos: np.ndarray, snap: bool = False,
              overlay: Callable[[mujoco.MjvScene], None] | None = None) -> np.ndarray:
        """Render one frame (H, W, 3) uint8 of full-model ``qpos``; advances the camera filter
        (``snap``: jump the camera onto the body instead, for stills). ``overlay`` may append
        extra geoms to the scene before it is drawn (e.g. voxel grids)."""
        self.data.qpos[:] = qpos
        mujoco.mj_forward(self.model, self.data)
        target = self.data.xpos[self.body].copy()
        target[2] = self.camera_cfg.height
        if self._lookat is None or snap:
            self._lookat = target
        else:
            alpha = 1.0 - np.exp(-1.0 / (self.fps * max(self.camera_cfg.smoothing_s, 1e-6)))
            self._lookat = self._lookat + alpha * (target - self._lookat)
        self.camera.lookat[:] = self._lookat
        self._aim(self._lookat, snap or self._azimuth is None)
        self.renderer.update_scene(self.data, camera=self.camera)
        if overlay is not None:
            overlay(self.renderer.scene)
        return self.renderer.render()

    def _clearance(self, lookat: np.ndarray, azimuth: float) -> float:
        """Free distance (m) from ``lookat`` back towards a camera at ``azimuth`` (inf when clear)."""
        cfg = self.camera_cfg
        az, el = np.deg2rad(azimuth), np.deg2rad(cfg.elevation)
        forward = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        groups = np.zeros(6, dtype=np.uint8)
        groups[list(cfg.scene_groups)] = 1
        geomid = np.array([-1], dtype=np.int32)
        hit = mujoco.mj_ray(self.model, self.data, lookat, -forward, groups, 1, -1, geomid)
        clear = np.inf if hit < 0 else float(hit)
        if self.bounds is not None:  # where the backward ray leaves the room's floor area
            for axis in (0, 1):
                step = -forward[axis]
                if abs(step) > 1e-9:
                    wall = self.bounds[axis + 2] if step > 0 else self.bounds[axis]
                    clear = min(clear, max(0.0, (wall - lookat[axis]) / step))
        return clear

    def _aim(self, lookat: np.ndarray, snap: bool) -> None:
        """Set the camera's azimuth and distance for a clear view of ``lookat``."""
        cfg = self.camera_cfg
        current = cfg.azimuth if self._azimuth is None else self._azimuth
        if not cfg.avoid_walls:
            self._azimuth, self.camera.azimuth, self.camera.distance = current, current, cfg.distance
            return
        need = cfg.distance + 0.25
        best, best_clear = current, self._clearance(lookat, current)
        if best_clear < need:
            for step in range(15, 181, 15):
                for sign in (1, -1):
                    clear = self._clearance(lookat, current + sign * step)
                    if clear > best_clear + 1e-6:
                        best, best_clear = current + sign * step, clear
                if best_clear >= need:
                    break
        if not snap:
            limit = cfg.turn_rate / self.fps
            best = current + float(np.clip((best - current + 180.0) % 360.0 - 180.0, -limit, limit))
            best_clear = self._clearance(lookat, best)
        self._azimuth = best
        self.camera.azimuth = best
        self.camera.distance = cfg.distance if best_clear >= need else max(cfg.min_distance, best_clear - 0.25)

    def frames(self, qpos: np.ndarray) -> Iterator[np.ndarray]:
        """Frames of a trajectory (T, nq)."""
        self._lookat = None
        self._azimuth = None
        for q in np.atleast_2d(qpos):
            yield self.frame(q)


def caption(image: np.ndarray, text: str, height: int = 18) -> np.ndarray:
    """The image with ``text`` on a white strip along its top (drawn with PIL, which imageio brings)."""
    from PIL import Image, ImageDraw

    pil = Image.fromarray(image)
    draw = ImageDraw.Draw(pil)
    draw.rectangle([0, 0, image.shape[1], height], fill=(255, 255, 255))
    draw.text((5, 3), text, fill=(0, 0, 0))
    return np.asarray(pil)


def caption_lines(image: np.ndarray, lines: list[str], height: int = 18) -> np.ndarray:
    """The image with one white strip per line stacked above it, the first line on top."""
    for text in reversed(lines):
        strip = np.full((height,) + image.shape[1:], 255, image.dtype)
        image = caption(np.concatenate([strip, image]), text, height)
    return image


def _tmp_path(path: Path) -> Path:
    return path.with_name(f".{path.stem}.partial{path.suffix}")


def write_png(image: np.ndarray, path: str | os.PathLike) -> Path:
    """Write an (H, W, 3) uint8 image to ``path`` atomically."""
    import imageio.v3 as iio

    path = Path(path)
    tmp = _tmp_path(path)
    iio.imwrite(tmp, image, extension=".png")
    os.replace(tmp, path)
    return path


def write_mp4(frames: Iterable[np.ndarray], path: str | os.PathLike, fps: float = 30.0) -> tuple[Path, int]:
    """Encode frames to an H.264 MP4 at ``path`` (atomically). Returns (path, frames written).

    On KeyboardInterrupt the frames so far are kept in ``path`` and the interrupt re-raised."""
    import imageio.v2 as iio2

    path = Path(path)
    tmp = _tmp_path(path)
    count = 0
    writer = iio2.get_writer(tmp, format="FFMPEG", fps=fps, codec="libx264", quality=7,
                             macro_block_size=8, ffmpeg_log_level="error")
    try:
        for img in frames:
            writer.append_data(img)
            count += 1
    except KeyboardInterrupt:
        writer.close()
        if count:
            os.replace(tmp, path)
        else:
            tmp.unlink(missing_ok=True)  # no frame: no video, and no half-written file left behind
        raise
    except BaseException:
        writer.close()
        tmp.unlink(missing_ok=True)
        raise
    writer.close()
    os.replace(tmp, path)
    return path, count
