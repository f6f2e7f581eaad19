"""Render a contact sheet of every interaction synthesizer (hsi_sim.corpus.interactions).

    .venv/bin/python scripts/render_interactions.py [--out /tmp/interactions] [--sheet docs/img/interactions.png]
        [--only sit_down,reach_low] [--frames 6] [--seed 0]

One row per motion: evenly spaced frames plus the event frames (marked), rendered in a room with
boxes standing in for a chair (seat 0.45 m), a bar stool (0.72 m), a bed (0.55 m), a table
(0.75 m) and a shelf (1.4 m); a held or picked object is a small red box. Each row is also written
to ``--out`` at full size for inspection; the sheet is palette-quantised to stay small.
"""

from __future__ import annotations

import argparse
import math
from functools import cache, partial
from pathlib import Path
from typing import Callable

import hsi_sim  # noqa: F401  (GL backend before mujoco)
import mujoco
import numpy as np
from PIL import Image, ImageDraw

from hsi_sim import skeleton as sk
from hsi_sim.corpus import interactions as ia
from hsi_sim.corpus.clip import MotionPiece
from hsi_sim.humanoid.mjcf import attach_humanoid
from hsi_sim.humanoid.model import Humanoid
from hsi_sim.humanoid.placement import scene_qpos_index
from hsi_sim.humanoid.retarget import Retargeter
from hsi_sim.render.video import FollowCamera, TrajectoryRenderer
from hsi_sim.scene.room import HUMANOID_PREFIX, build_room

W, H = 400, 400
WOOD, CLOTH, RED = (0.55, 0.38, 0.22, 1.0), (0.45, 0.55, 0.7, 1.0), (0.85, 0.15, 0.1, 1.0)
CHAIR = np.array([2.0, 1.5])   # seat centre, faces -x
STOOL = np.array([2.3, -0.3])  # faces -x
BED = np.array([-1.8, 1.4])    # 2.0 x 1.4 m, head toward +y... along x: head at -x
TABLE = np.array([-1.6, -1.6])
SHELF = np.array([0.6, -2.9])


def _box(body, center, half, rgba) -> None:
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, pos=list(center), size=list(half), rgba=list(rgba), group=0)


def build_scene() -> mujoco.MjModel:
    spec = build_room(size=(7.0, 7.0), furnished=False)
    wb = spec.worldbody
    for name, (x, y), h in (("chair", CHAIR, 0.45), ("stool", STOOL, 0.72)):
        b = wb.add_body(name=name, pos=[x, y, 0.0])
        _box(b, (0, 0, h - 0.02), (0.22, 0.22, 0.02), WOOD)
        _box(b, (0, 0, (h - 0.04) / 2), (0.05, 0.05, (h - 0.04) / 2), WOOD)
        if name == "chair":
            _box(b, (0.21, 0, h + 0.25), (0.02, 0.22, 0.25), WOOD)
    bed = wb.add_body(name="bed", pos=[BED[0], BED[1], 0.0])
    _box(bed, (0, 0, 0.275), (1.0, 0.7, 0.275), CLOTH)
    _box(bed, (-0.85, 0, 0.6), (0.12, 0.3, 0.05), (0.95, 0.95, 0.95, 1.0))
    table = wb.add_body(name="table", pos=[TABLE[0], TABLE[1], 0.0])
    _box(table, (0, 0, 0.73), (0.4, 0.4, 0.02), WOOD)
    _box(table, (0, 0, 0.355), (0.05, 0.05, 0.355), WOOD)
    shelf = wb.add_body(name="shelf", pos=[SHELF[0], SHELF[1], 0.0])
    _box(shelf, (0, 0, 0.7), (0.4, 0.15, 0.7), WOOD)
    obj = wb.add_body(name="obj", pos=[0, 0, -1.0])
    obj.add_freejoint(name="obj_free")
    obj.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.035, 0.035, 0.05], rgba=list(RED), group=1,
                 contype=0, conaffinity=0)
    attach_humanoid(spec, None, prefix=HUMANOID_PREFIX)
    return spec.compile()


def standing(x: float, y: float, yaw: float) -> np.ndarray:
    return ia.rest_pose((x, y), yaw)


def demos(rng: np.random.Generator) -> list[tuple[str, Callable[[], MotionPiece], float]]:
    """(label, piece maker, camera azimuth from the character's facing, degrees; 90 = its left side)."""
    once = cache

    @once
    def sit() -> MotionPiece:
        s = standing(CHAIR[0] - 1.1, CHAIR[1] - 0.4, 0.3)
        return ia.sit_down(s, np.array([*(CHAIR + [-0.03, 0.0]), 0.55]), math.pi, 0.45, rng)

    @once
    def stool() -> MotionPiece:
        s = standing(STOOL[0] - 0.8, STOOL[1] + 0.5, -1.2)
        return ia.sit_down(s, np.array([*(STOOL + [-0.03, 0.0]), 0.82]), math.pi, 0.72, rng)

    @once
    def lie() -> MotionPiece:
        s = standing(BED[0] + 0.2, BED[1] - 1.3, 1.6)
        return ia.lie_down(s, np.array([BED[0] + 0.1, BED[1], 0.65]), math.pi, 0.55, rng)

    @once
    def lie_short() -> MotionPiece:  # the legs' room of a two-seat sofa, whose arm is 0.8 m from the anchor
        s = standing(BED[0] + 0.2, BED[1] - 1.3, 1.6)
        return ia.lie_down(s, np.array([BED[0] + 0.1, BED[1], 0.65]), math.pi, 0.55, rng, room=0.8)

    @once
    def pick() -> MotionPiece:
        cup = np.array([0.5, 0.9, 0.05, 1.0, 0.0, 0.0, 0.0])
        return ia.pick_up(standing(0.0, 0.3, 0.6), cup, cup[:3] + [0.0, 0.0, 0.02], "right", rng, "cup")

    def put() -> MotionPiece:
        """The pick-up's last frame moved (with its object) to 0.75 m in front of the shelf."""
        p = pick()
        j, obj = p.joints[-1], p.object_pose[-1]
        turn = sk.yaw_matrix(math.pi / 2 - float(sk.heading(j)))
        at = np.array([SHELF[0] + 0.15, SHELF[1] + 0.75, 0.0])
        origin = np.array([j[0, 0], j[0, 1], 0.0])
        joints = (j - origin) @ turn.T + at
        quat = ia.matrix_to_quat(turn @ ia.quat_to_matrix(obj[3:]))
        held = np.concatenate([(obj[:3] - origin) @ turn.T + at, quat])
        place = np.array([SHELF[0], SHELF[1] + 0.05, 1.45])
        return ia.put_down(joints, held, place, "right", rng, "cup")

    def action(name: str) -> MotionPiece:
        s = standing(0.0, 0.0, 0.3)
        if name not in HAND_HELD:
            return ia.ACTIONS[name](s, rng)
        rot, pos = ia._hand_frames(ia.fit_pose(s), "right")
        pose = np.concatenate([pos[0] + rot[0] @ [0.0, -0.1, 0.0], [1.0, 0, 0, 0]])
        return ia.ACTIONS[name](s, rng, ia.HeldObject("object", pose, "right"))

    out = [("sit_down chair 0.45", sit, 90.0), ("stand_up chair", lambda: ia.stand_up(sit().joints[-1], rng), 90.0),
           ("sit_down stool 0.72", stool, 90.0), ("stand_up stool", lambda: ia.stand_up(stool().joints[-1], rng), 90.0),
           ("lie_down bed 0.55", lie, 60.0),
           ("get_up bed", lambda: ia.get_up(lie().joints[-1], 0.55, rng, toward=BED + [0.2, -1.3]), 60.0),
           ("lie_down 0.8 m of room", lie_short, 60.0),
           ("get_up 0.8 m of room", lambda: ia.get_up(lie_short().joints[-1], 0.55, rng, toward=BED + [0.2, -1.3],
                                                      room=0.8), 60.0)]
    for h in (0.1, 0.75, 1.4):
        out.append((f"reach {h} m", partial(ia.reach, standing(0.0, 0.0, 0.0), np.array([0.45, -0.2, h]), "right",
                                            rng), 80.0))
    out += [("pick_up floor", pick, 80.0), ("put_down shelf 1.45", put, 80.0)]
    out += [(name, partial(action, name), 50.0) for name in ia.ACTIONS]
    return out


HAND_HELD = ("drink", "eat", "phone_call", "use_remote", "pour", "read_book", "play_gamepad", "wipe")


def render_piece(model: mujoco.MjModel, retarget: Retargeter, index: np.ndarray, piece: MotionPiece,
                 azimuth: float, frames: int) -> tuple[list[np.ndarray], list[str]]:
    """Frames (evenly spaced plus events) and their captions."""
    qpos = retarget.solve(piece.joints).qpos
    picks = {int(round(x)): "" for x in np.linspace(0, piece.frames - 1, frames)}
    for name, f in piece.events.items():
        picks[f] = name
    yaw = float(np.degrees(np.median(np.unwrap(sk.heading(piece.joints)))))
    cam = FollowCamera(distance=2.8, azimuth=yaw + 180.0 + azimuth, elevation=-15.0, height=0.8)
    images, captions = [], []
    obj_adr = model.jnt_qposadr[model.joint("obj_free").id]
    with TrajectoryRenderer(model, W, H, shadows=True, camera=cam, track_body=HUMANOID_PREFIX + "pelvis") as tr:
        for f in sorted(picks):
            q = np.zeros(model.nq)
            q[obj_adr: obj_adr + 7] = [0, 0, -1.0, 1, 0, 0, 0]
            q[index] = qpos[f]
            if piece.object_pose is not None:
                q[obj_adr: obj_adr + 7] = piece.object_pose[f]
            images.append(tr.frame(q, snap=True).copy())
            captions.append(f"{f / 30:.1f}s {picks[f]}".strip())
    return images, captions


def strip(label: str, images: list[np.ndarray], captions: list[str], cell: int) -> Image.Image:
    pad, top = 4, 16
    row = Image.new("RGB", (len(images) * (cell + pad) + pad, cell + 2 * top), (250, 250, 248))
    draw = ImageDraw.Draw(row)
    draw.text((pad, 2), label, fill=(20, 20, 20))
    for k, (img, cap) in enumerate(zip(images, captions)):
        x = pad + k * (cell + pad)
        row.paste(Image.fromarray(img).resize((cell, cell), Image.LANCZOS), (x, top))
        draw.text((x + 2, top + cell + 1), cap, fill=(160, 20, 20) if not cap.endswith("s") else (60, 60, 60))
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("/tmp/interactions"))
    ap.add_argument("--sheet", type=Path, default=Path("docs/img/interactions.png"))
    ap.add_argument("--only", default="", help="comma-separated label prefixes to render")
    ap.add_argument("--frames", type=int, default=6)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    model = build_scene()
    humanoid = Humanoid()
    index = scene_qpos_index(model, humanoid, HUMANOID_PREFIX)
    retarget = Retargeter(humanoid)
    args.out.mkdir(parents=True, exist_ok=True)
    only = [o for o in args.only.split(",") if o]
    rows = []
    for label, make, az in demos(np.random.default_rng(args.seed)):
        if only and not any(label.startswith(o) for o in only):
            continue
        piece = make()
        images, captions = render_piece(model, retarget, index, piece, az, args.frames)
        strip(f"{label}  ({piece.source}, {piece.frames / 30:.1f} s)", images, captions, W).save(
            args.out / f"{label.replace(' ', '_')}.png")
        rows.append(strip(f"{label}  ({piece.source}, {piece.frames / 30:.1f} s)", images, captions, 120))
    if not only:
        width = max(r.width for r in rows)
        sheet = Image.new("RGB", (width * 2, sum(r.height for r in rows[::2])), (250, 250, 248))
        y = 0
        for k in range(0, len(rows), 2):
            sheet.paste(rows[k], (0, y))
            if k + 1 < len(rows):
                sheet.paste(rows[k + 1], (width, y))
            y += rows[k].height
        args.sheet.parent.mkdir(parents=True, exist_ok=True)
        sheet.quantize(colors=128).save(args.sheet, optimize=True)
        print(f"wrote {args.sheet} ({args.sheet.stat().st_size / 1e6:.2f} MB)")


if __name__ == "__main__":
    main()
