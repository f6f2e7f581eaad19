"""Render every scene of a folder to PNG (top-down orthographic + perspective) and a contact sheet.

    .venv/bin/python scripts/render_scenes.py [--scenes scenes_mjcf] [--out /tmp/scene_pngs]
        [--sheet docs/img/scene_library.png]

The perspective view hides the two walls nearest the camera (alpha 0) so the room is seen
from above a corner. The sheet is palette-quantised to stay small.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import hsi_sim  # noqa: F401  (GL backend before mujoco)
import mujoco
import numpy as np
from PIL import Image, ImageDraw

from hsi_sim.render.video import open_renderer, write_png

W, H = 640, 480


def _bounds(model: mujoco.MjModel) -> np.ndarray:
    return np.asarray(model.numeric("hsi:bounds").data, float)


def render_views(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(top, perspective) RGB images of the scene file ``path``; shadows only in the perspective view."""
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    x0, y0, x1, y1 = _bounds(model)
    renderer = open_renderer(model, W, H)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = ((x0 + x1) / 2, (y0 + y1) / 2, 0.0)

    cam.orthographic, cam.elevation, cam.azimuth, cam.distance = 1, -90.0, 90.0, 8.0
    model.vis.global_.fovy = max(y1 - y0, (x1 - x0) * H / W) + 0.5
    renderer.update_scene(data, camera=cam)
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
    top = renderer.render().copy()

    model.vis.global_.fovy = 50.0
    cam.orthographic, cam.elevation, cam.azimuth = 0, -38.0, 235.0
    cam.distance = 0.95 * math.hypot(x1 - x0, y1 - y0) + 1.0
    cam.lookat[2] = 0.5
    az = math.radians(cam.azimuth)
    view = np.array([math.cos(az), math.sin(az)])  # horizontal direction the camera looks
    for wall, normal in (("wall_x-", (1, 0)), ("wall_x+", (-1, 0)), ("wall_y-", (0, 1)), ("wall_y+", (0, -1))):
        if np.dot(view, normal) > 0:  # the camera looks through this wall from outside: hide it
            model.geom_rgba[model.geom(wall).id, 3] = 0.0
    renderer.update_scene(data, camera=cam)
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = True
    persp = renderer.render().copy()
    renderer.close()
    return top, persp


def contact_sheet(items: list[tuple[str, np.ndarray, np.ndarray]], columns: int = 3, cell: int = 360) -> Image.Image:
    """A grid of (label, top, perspective) pairs, each view scaled to ``cell`` × 3/4 ``cell``."""
    ch = cell * 3 // 4
    rows = math.ceil(len(items) / columns)
    pad, label_h = 8, 18
    sheet = Image.new("RGB", (columns * (2 * cell + 3 * pad), rows * (ch + label_h + pad) + pad), (250, 250, 248))
    draw = ImageDraw.Draw(sheet)
    for k, (label, top, persp) in enumerate(items):
        r, c = divmod(k, columns)
        x, y = c * (2 * cell + 3 * pad) + pad, r * (ch + label_h + pad) + pad
        draw.text((x, y), label, fill=(30, 30, 30))
        for j, img in enumerate((top, persp)):
            sheet.paste(Image.fromarray(img).resize((cell, ch), Image.LANCZOS), (x + j * (cell + pad), y + label_h))
    return sheet


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=Path, default=Path(__file__).resolve().parents[1] / "scenes_mjcf")
    ap.add_argument("--out", type=Path, default=Path("/tmp/scene_pngs"))
    ap.add_argument("--sheet", type=Path, default=None, help="contact sheet PNG (e.g. docs/img/scene_library.png)")
    args = ap.parse_args()
    manifest = json.loads((args.scenes / "manifest.json").read_text())
    args.out.mkdir(parents=True, exist_ok=True)
    items = []
    for entry in manifest:
        top, persp = render_views(args.scenes / entry["path"])
        write_png(top, args.out / f"{entry['name']}_top.png")
        write_png(persp, args.out / f"{entry['name']}_persp.png")
        items.append((f"{entry['name']} ({entry['split']}, {len(entry['objects'])} objects)", top, persp))
        print(entry["name"])
    if args.sheet:
        args.sheet.parent.mkdir(parents=True, exist_ok=True)
        contact_sheet(items).quantize(colors=192, method=Image.Quantize.MEDIANCUT).save(args.sheet, optimize=True)
        print(args.sheet, f"{args.sheet.stat().st_size / 1e6:.2f} MB")


if __name__ == "__main__":
    main()
