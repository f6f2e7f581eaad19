"""Catalogue of small dynamic objects: free bodies with a real mass, friction and a grasp site.

Each category in :data:`CATEGORIES` is a recipe returning an :class:`ObjectDesign` in the
object's local frame: origin at the centre of its base, z up, the base resting at z = 0 (flat,
so that it stands still on a flat surface). :func:`add_object` writes it as a body with a free
joint, geoms in ``format.DYNAMIC_GROUP`` with ``format.OBJECT_COLLISION`` bits, the catalogue mass split over the geoms in
proportion to their volumes, friction (1, 0.01, 0.0002) with ``condim`` 4 (sliding and
torsional friction) so objects neither slide nor spin, the category text and the site
``BODY:grasp``: where an index finger reaches to grasp it (the side of a cup at 2/3 height,
a mug's handle, the edge of a book).

Masses are of the real thing, filled where it is a container one usually finds filled (a
bottle of water, a can of soda), in kg; sizes in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from hsi_sim.scene import format as fmt
from hsi_sim.scene.geometry import (
    IDENTITY, RGBA, Part, Vec3, add_part, axis_quat, box, chamfered_box, frustum, half_ellipsoid, hull, mesh_part,
    prism, revolve, rod, rounded_slab, yaw_quat,
)

FRICTION = (1.0, 0.01, 0.0002)
CONDIM = 4
GRASP_SITE_GROUP = 3
REST_GAP = 0.0005  # m, an object's base starts this far above its support surface

WHITE: RGBA = (0.94, 0.94, 0.92, 1.0)
BLACK: RGBA = (0.08, 0.08, 0.09, 1.0)
GRAPHITE: RGBA = (0.25, 0.26, 0.28, 1.0)
STEEL: RGBA = (0.75, 0.77, 0.8, 1.0)
GLASS: RGBA = (0.75, 0.88, 0.95, 0.45)


@dataclass(frozen=True, eq=False)
class ObjectDesign:
    """An object in its local frame (base centre at the origin): parts, total mass (kg), grasp
    point, half extents (x, y) of a rectangle about the origin covering it, and its height."""

    category: str
    parts: tuple[Part, ...]
    mass: float
    grasp: Vec3
    half: tuple[float, float]
    height: float


def _points(part: Part) -> np.ndarray:
    """Points of a part in the object frame whose hull covers it (exact for meshes and boxes)."""
    s = part.size
    if part.shape == "mesh":
        local = np.asarray(part.mesh.vertices)
    elif part.shape == "box":
        local = np.array(np.meshgrid(*[[-h, h] for h in s])).T.reshape(-1, 3)
    else:
        dirs = np.array(np.meshgrid([-1, 0, 1], [-1, 0, 1], [-1, 0, 1])).T.reshape(-1, 3).astype(float)
        dirs = dirs[np.abs(dirs).sum(axis=1) > 0]
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        if part.shape == "sphere":
            local = s[0] * dirs
        elif part.shape == "ellipsoid":
            local = dirs * np.asarray(s[:3]) * math.sqrt(3)  # covers the ellipsoid in every direction
        elif part.shape == "capsule":
            local = np.concatenate([s[0] * dirs + (0, 0, s[1]), s[0] * dirs - (0, 0, s[1])])
        else:  # cylinder
            t = np.linspace(0, 2 * np.pi, 17)[:-1]
            ring = np.stack([s[0] * np.cos(t), s[0] * np.sin(t)], axis=1)
            local = np.concatenate([np.column_stack([ring, np.full(16, z)]) for z in (-s[1], s[1])])
    out = np.empty_like(local, dtype=float)
    q = np.asarray(part.quat, float)
    for i, p in enumerate(local):
        mujoco.mju_rotVecQuat(out[i], np.asarray(p, float), q)
    return out + np.asarray(part.pos)


def _design(category: str, parts: list[Part], mass: float, grasp: Vec3) -> ObjectDesign:
    pts = np.concatenate([_points(p) for p in parts])
    if abs(pts[:, 2].min()) > 1e-4:
        raise AssertionError(f"{category}: base at z = {pts[:, 2].min():.4f}, not 0")
    half = np.abs(pts[:, :2]).max(axis=0)
    return ObjectDesign(category, tuple(parts), float(mass), tuple(float(v) for v in grasp),
                        (float(half[0]), float(half[1])), float(pts[:, 2].max()))


def _fill(name: str, radius: float, z_top: float, rgba: RGBA) -> Part:
    """A thin disc just above a rim (coffee in a cup, water in a glass)."""
    return Part(name, "cylinder", (radius, 0.001), (0.0, 0.0, z_top - 0.0005), IDENTITY, rgba, "gloss")


# ---------------------------------------------------------------- tableware
def cup(radius: float = 0.04, height: float = 0.095, color: RGBA = WHITE) -> ObjectDesign:
    """Tapered ceramic cup of coffee, 0.2 kg."""
    rb = 0.75 * radius
    parts = [mesh_part("body", frustum(rb, radius, height, 28), (0, 0, height / 2), color, "gloss"),
             _fill("coffee", radius - 0.004, height, (0.28, 0.16, 0.08, 1.0))]
    r23 = rb + (radius - rb) * 2 / 3
    return _design("cup", parts, 0.2, (r23, 0.0, 2 / 3 * height))


def mug(radius: float = 0.042, height: float = 0.095, color: RGBA = (0.85, 0.35, 0.25, 1.0)) -> ObjectDesign:
    """Mug with a handle at +x, 0.33 kg; grasp through the handle."""
    r, h = radius, height
    parts = [Part("body", "cylinder", (r, h / 2), (0, 0, h / 2), IDENTITY, color, "gloss"),
             _fill("coffee", r - 0.005, h, (0.28, 0.16, 0.08, 1.0)),
             box("handle_top", (r + 0.014, 0, 0.75 * h), (0.018, 0.007, 0.006), color, "gloss"),
             box("handle_bottom", (r + 0.014, 0, 0.3 * h), (0.018, 0.007, 0.006), color, "gloss"),
             box("handle_side", (r + 0.03, 0, 0.525 * h), (0.006, 0.007, 0.225 * h + 0.006), color, "gloss")]
    return _design("mug", parts, 0.33, (r + 0.016, 0.0, 0.525 * h))


def glass(radius: float = 0.036, height: float = 0.12) -> ObjectDesign:
    """Drinking glass of water, 0.22 kg."""
    parts = [mesh_part("body", frustum(0.85 * radius, radius, height, 28), (0, 0, height / 2), GLASS, "gloss")]
    return _design("glass", parts, 0.22, (0.95 * radius, 0.0, 2 / 3 * height))


def bottle(radius: float = 0.035, height: float = 0.3, color: RGBA = (0.2, 0.45, 0.32, 0.9),
           label: RGBA = (0.92, 0.88, 0.7, 1.0)) -> ObjectDesign:
    """Glass bottle of water (body, shoulder, neck, cap), 0.8 kg; grasp at 2/3 of the body."""
    r, h = radius, height
    hb, hs = 0.62 * h, 0.8 * h
    body = revolve([(0, 0), (r, 0), (r, hb), (0.4 * r, hs), (0, hs)], 28)
    parts = [mesh_part("body", body, (0, 0, 0), color, "gloss"),
             Part("label", "cylinder", (r + 0.0008, 0.18 * h), (0, 0, 0.36 * h), IDENTITY, label),
             Part("neck", "cylinder", (0.38 * r, (h - 0.02 - hs) / 2 + 0.005), (0, 0, (hs + h - 0.02) / 2), IDENTITY,
                  color, "gloss"),
             Part("cap", "cylinder", (0.43 * r, 0.0125), (0, 0, h - 0.0125), IDENTITY, (0.85, 0.2, 0.15, 1.0))]
    return _design("bottle", parts, 0.8, (r, 0.0, 2 / 3 * hb))


def can(radius: float = 0.033, height: float = 0.122, color: RGBA = (0.8, 0.1, 0.12, 1.0)) -> ObjectDesign:
    """Soda can, full, 0.35 kg."""
    parts = [Part("body", "cylinder", (radius, (height - 0.004) / 2), (0, 0, (height - 0.004) / 2), IDENTITY, color, "gloss"),
             Part("lid", "cylinder", (radius - 0.004, 0.002), (0, 0, height - 0.002), IDENTITY, STEEL, "metal")]
    return _design("can", parts, 0.35, (radius, 0.0, 2 / 3 * height))


def bowl(radius: float = 0.08, height: float = 0.065, color: RGBA = (0.85, 0.9, 0.95, 1.0), segments: int = 16) -> ObjectDesign:
    """Open bowl composed of convex pieces: a foot disc and ``segments`` wall plates, 0.35 kg; grasp at the rim."""
    rb, wall = 0.5 * radius, 0.006
    parts = [mesh_part("foot", frustum(rb, rb + 0.004, 0.008, 32), (0, 0, 0.004), color, "gloss")]
    for k in range(segments):
        pts = []
        for a in (2 * np.pi * k / segments, 2 * np.pi * (k + 1) / segments):
            c, s = math.cos(a), math.sin(a)
            for r, z in ((rb, 0.004), (rb - wall, 0.008), (radius, height), (radius - wall, height)):
                pts.append((r * c, r * s, z))
        parts.append(mesh_part(f"wall{k}", hull(np.array(pts)), (0, 0, 0), color, "gloss"))
    return _design("bowl", parts, 0.35, (radius - 0.003, 0.0, height - 0.005))


def plate(radius: float = 0.12, height: float = 0.02, color: RGBA = WHITE) -> ObjectDesign:
    """Dinner plate, 0.45 kg; grasp at the rim."""
    parts = [mesh_part("body", frustum(0.6 * radius, radius, height, 40), (0, 0, height / 2), color, "gloss"),
             Part("well", "cylinder", (0.55 * radius, 0.001), (0, 0, height - 0.0005), IDENTITY, (0.88, 0.88, 0.86, 1), "gloss")]
    return _design("plate", parts, 0.45, (radius, 0.0, 0.6 * height))


def kettle(radius: float = 0.09, height: float = 0.22, color: RGBA = STEEL) -> ObjectDesign:
    """Electric kettle on its base, handle at -x, spout at +x, 1.1 kg; grasp at the handle."""
    r, h = radius, height
    hb = h - 0.03
    body = revolve([(0, 0.015), (r, 0.015), (r * 1.05, 0.04), (r, 0.6 * hb), (0.75 * r, hb), (0, hb)], 32)
    parts = [Part("base", "cylinder", (r + 0.005, 0.0075), (0, 0, 0.0075), IDENTITY, BLACK, "satin"),
             mesh_part("body", body, (0, 0, 0), color, "metal"),
             Part("knob", "sphere", (0.018,), (0, 0, hb + 0.01), IDENTITY, BLACK, "satin"),
             box("handle_top", (-r + 0.005, 0, hb - 0.02), (0.035, 0.012, 0.01), BLACK, "satin"),
             box("handle_side", (-r - 0.03, 0, 0.5 * hb + 0.01), (0.01, 0.012, 0.25 * hb + 0.01), BLACK, "satin"),
             box("handle_bottom", (-r - 0.01, 0, 0.25 * hb), (0.025, 0.012, 0.01), BLACK, "satin"),
             rod("spout", (0.8 * r, 0, 0.45 * hb), (r + 0.05, 0, 0.75 * hb), 0.013, color, "metal")]
    return _design("kettle", parts, 1.1, (-r - 0.018, 0.0, 0.6 * hb))


def vase(radius: float = 0.07, height: float = 0.26, color: RGBA = (0.3, 0.5, 0.6, 1.0),
         flowers: RGBA = (0.9, 0.35, 0.5, 1.0)) -> ObjectDesign:
    """Bulbous ceramic vase with three flowers, 0.9 kg; grasp at 2/3 height."""
    zs = np.linspace(0, height, 9)
    rs = 0.6 * radius + 0.4 * radius * np.sin(np.pi * zs / height) ** 0.8
    parts = [mesh_part("body", revolve(np.column_stack([rs, zs]).tolist() + [(0, height), (0, 0)], 32), (0, 0, 0), color, "gloss")]
    for k, (dx, dy) in enumerate(((0.02, 0.0), (-0.012, 0.018), (-0.012, -0.018))):
        top = (dx * 2.5, dy * 2.5, height + 0.12 + 0.02 * k)
        parts.append(rod(f"stem{k}", (dx * 0.5, dy * 0.5, height - 0.03), top, 0.003, (0.3, 0.5, 0.25, 1.0)))
        parts.append(Part(f"flower{k}", "sphere", (0.022,), top, IDENTITY, flowers))
    i23 = 6
    return _design("vase", parts, 0.9, (float(rs[i23]), 0.0, float(zs[i23])))


def jar(radius: float = 0.04, height: float = 0.12, content: RGBA = (0.7, 0.12, 0.15, 1.0)) -> ObjectDesign:
    """Glass jar of jam with a lid, 0.45 kg."""
    parts = [Part("content", "cylinder", (radius - 0.004, (height - 0.03) / 2), (0, 0, (height - 0.03) / 2 + 0.004),
                  IDENTITY, content),
             Part("body", "cylinder", (radius, (height - 0.015) / 2), (0, 0, (height - 0.015) / 2), IDENTITY, GLASS, "gloss"),
             Part("lid", "cylinder", (radius + 0.002, 0.0075), (0, 0, height - 0.0075), IDENTITY, (0.8, 0.65, 0.2, 1), "metal")]
    return _design("jar", parts, 0.45, (radius, 0.0, 2 / 3 * height))


# ---------------------------------------------------------------- food
def _fruit(category: str, radius: float, squash: float, mass: float, color: RGBA, stem: bool) -> ObjectDesign:
    """Round fruit: an ellipsoid of revolution (semi-axes radius, radius × squash) cut flat at the bottom."""
    a, c = radius, radius * squash
    t0 = math.asin(0.35)
    t = np.linspace(t0, np.pi, 12)
    z0 = c * (1 - math.cos(t0))
    prof = np.column_stack([a * np.sin(t), c * (1 - np.cos(t)) - z0])
    prof[-1, 0] = 0.0
    parts = [mesh_part("body", revolve(prof, 28), (0, 0, 0), color, "satin")]
    top = 2 * c - z0
    if stem:
        parts.append(rod("stem", (0, 0, top - 0.005), (0.004, 0, top + 0.012), 0.0025, (0.35, 0.22, 0.1, 1)))
    return _design(category, parts, mass, (a, 0.0, c - z0))


def apple(radius: float = 0.04, color: RGBA = (0.75, 0.12, 0.1, 1.0)) -> ObjectDesign:
    """Apple, 0.18 kg."""
    return _fruit("apple", radius, 0.92, 0.18, color, True)


def orange(radius: float = 0.04, color: RGBA = (0.95, 0.55, 0.1, 1.0)) -> ObjectDesign:
    """Orange, 0.2 kg."""
    return _fruit("orange", radius, 1.0, 0.2, color, False)


def banana(radius: float = 0.018, length: float = 0.19, color: RGBA = (0.95, 0.82, 0.25, 1.0)) -> ObjectDesign:
    """Banana lying flat: three capsules on an arc in the xy plane, 0.12 kg; grasp on the middle."""
    rc = 0.12
    span = length / rc
    th = np.linspace(-span / 2, span / 2, 4)
    xs = rc * np.cos(th) - rc * np.cos(th).mean()
    ys = rc * np.sin(th)
    parts = [rod(f"seg{i}", (xs[i], ys[i], radius), (xs[i + 1], ys[i + 1], radius), radius, color, "satin", "capsule")
             for i in range(3)]
    parts.append(rod("tip", (xs[-1], ys[-1], radius), (xs[-1] - 0.01, ys[-1] + 0.012, radius), 0.006,
                     (0.3, 0.25, 0.1, 1), shape="capsule"))
    return _design("banana", parts, 0.12, ((xs[1] + xs[2]) / 2, 0.0, 1.8 * radius))


def cereal_box(width: float = 0.2, depth: float = 0.07, height: float = 0.3, color: RGBA = (0.9, 0.7, 0.15, 1.0)) -> ObjectDesign:
    """Cereal box standing, front at +x, 0.5 kg."""
    parts = [box("body", (0, 0, height / 2), (depth / 2, width / 2, height / 2), color, "satin"),
             box("panel", (depth / 2 + 0.0005, 0, 0.55 * height), (0.001, 0.38 * width, 0.3 * height), (0.9, 0.2, 0.15, 1))]
    return _design("cereal_box", parts, 0.5, (depth / 2, 0.0, 2 / 3 * height))


# ---------------------------------------------------------------- media, electronics
def book(width: float = 0.16, length: float = 0.23, thickness: float = 0.03, upright: bool = False,
         color: RGBA = (0.2, 0.35, 0.6, 1.0)) -> ObjectDesign:
    """Hardcover book (covers, spine, pages), 0.45 kg. Lying flat (spine at -x) the grasp is the
    middle of the fore edge; ``upright`` (standing on a shelf, spine at +x facing out) it is the
    spine at 80 % height."""
    w, L, t, c = width, length, thickness, 0.003
    parts = [box("cover0", (0, 0, c / 2), (w / 2, L / 2, c / 2), color),
             box("cover1", (0, 0, t - c / 2), (w / 2, L / 2, c / 2), color),
             box("spine", (-w / 2 + 0.002, 0, t / 2), (0.002, L / 2, t / 2), color),
             box("pages", (0.002, 0, t / 2), (w / 2 - 0.006, L / 2 - 0.004, t / 2 - c), (0.95, 0.93, 0.86, 1))]
    if not upright:
        return _design("book", parts, 0.45, (w / 2, 0.0, t / 2))
    q = (0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5))  # (x, y, z) -> (-x, z, y): the book on its bottom edge
    parts = [p.placed((0.0, -t / 2, L / 2), q) for p in parts]
    return _design("book", parts, 0.45, (w / 2, 0.0, 0.8 * L))


def phone(width: float = 0.075, length: float = 0.155, thickness: float = 0.008) -> ObjectDesign:
    """Smartphone lying on its back, 0.18 kg; grasp at its long edge."""
    parts = [box("body", (0, 0, thickness / 2), (width / 2, length / 2, thickness / 2), GRAPHITE, "satin"),
             box("screen", (0, 0, thickness), (width / 2 - 0.004, length / 2 - 0.008, 0.0005), (0.05, 0.08, 0.15, 1), "gloss")]
    return _design("phone", parts, 0.18, (width / 2, 0.0, thickness / 2))


def remote(width: float = 0.045, length: float = 0.18, thickness: float = 0.02) -> ObjectDesign:
    """TV remote, 0.12 kg; grasp at its long edge."""
    parts = [mesh_part("body", chamfered_box(width, length, thickness, 0.005), (0, 0, thickness / 2), BLACK, "satin"),
             Part("power", "cylinder", (0.006, 0.001), (0, length / 2 - 0.02, thickness), IDENTITY, (0.85, 0.1, 0.1, 1))]
    for k in range(3):
        parts.append(box(f"keys{k}", (0, -0.02 + 0.035 * k, thickness), (0.014, 0.012, 0.0008), GRAPHITE))
    return _design("remote", parts, 0.12, (width / 2, 0.0, thickness / 2))


def gamepad(color: RGBA = (0.15, 0.15, 0.17, 1.0)) -> ObjectDesign:
    """Game controller (body and two grips), 0.25 kg; grasp at the front edge."""
    parts = [mesh_part("body", chamfered_box(0.065, 0.1, 0.032, 0.01), (0, 0, 0.016), color, "satin")]
    for i, sy in enumerate((1, -1)):
        parts.append(rod(f"grip{i}", (0.0, sy * 0.045, 0.018), (-0.045, sy * 0.065, 0.018), 0.018, color, "satin", "capsule"))
    for k, (x, y, col) in enumerate(((0.012, -0.03, (0.2, 0.7, 0.3, 1)), (0.0, -0.042, (0.85, 0.2, 0.2, 1)),
                                      (0.0, -0.018, (0.2, 0.4, 0.9, 1)), (-0.012, -0.03, (0.95, 0.8, 0.2, 1)))):
        parts.append(Part(f"button{k}", "sphere", (0.005,), (x, y, 0.031), IDENTITY, col))
    return _design("gamepad", parts, 0.25, (0.0325, 0.0, 0.016))


def laptop(width: float = 0.32, depth: float = 0.22, opening: float = 1.85, color: RGBA = (0.62, 0.64, 0.67, 1.0)) -> ObjectDesign:
    """Open laptop: base with keys, lid opened ``opening`` rad about the hinge at -x, 1.6 kg;
    grasp at the front edge of the base."""
    hx, hy, t = depth / 2, width / 2, 0.018
    lid_dir = np.array([math.cos(opening), 0.0, math.sin(opening)])
    lid_centre = np.array([-hx, 0.0, t]) + hx * lid_dir
    tilt = math.atan2(lid_dir[0], lid_dir[2])
    q = axis_quat((0, 1, 0), tilt)
    normal = np.array([math.cos(tilt), 0, -math.sin(tilt)])  # the lid's +x: its inner (screen) face
    parts = [box("base", (0, 0, t / 2), (hx, hy, t / 2), color, "metal"),
             box("keys", (0.02, 0, t), (hx - 0.05, hy - 0.02, 0.0006), BLACK, "satin"),
             box("lid", tuple(lid_centre), (0.0035, hy, hx), color, "metal", quat=q),
             box("screen", tuple(lid_centre + 0.0036 * normal), (0.0005, hy - 0.012, hx - 0.012), (0.05, 0.1, 0.2, 1),
                 "gloss", quat=q)]
    return _design("laptop", parts, 1.6, (hx, 0.0, t / 2))


def keyboard(width: float = 0.44, depth: float = 0.14, color: RGBA = GRAPHITE) -> ObjectDesign:
    """Computer keyboard, 0.6 kg; grasp at its front edge."""
    parts = [mesh_part("body", chamfered_box(depth, width, 0.022, 0.006), (0, 0, 0.011), color, "satin"),
             box("keys", (0.0, 0, 0.0225), (depth / 2 - 0.015, width / 2 - 0.015, 0.0015), (0.8, 0.8, 0.82, 1))]
    return _design("keyboard", parts, 0.6, (depth / 2, 0.0, 0.011))


def mouse(color: RGBA = GRAPHITE) -> ObjectDesign:
    """Computer mouse (half ellipsoid), 0.09 kg; grasp on its top front."""
    parts = [mesh_part("body", half_ellipsoid(0.055, 0.031, 0.035), (0, 0, 0), color, "satin")]
    return _design("mouse", parts, 0.09, (0.03, 0.0, 0.028))


def pen(length: float = 0.14, radius: float = 0.005, color: RGBA = (0.15, 0.25, 0.7, 1.0)) -> ObjectDesign:
    """Hexagonal pen lying on a face along y, 0.012 kg; grasp at its middle."""
    hexagon = radius * np.stack([np.cos(np.arange(6) * np.pi / 3), np.sin(np.arange(6) * np.pi / 3)], axis=1)
    zc = radius * math.sin(math.pi / 3)
    parts = [mesh_part("body", prism(hexagon, length), (0, 0, zc), color, "satin", quat=axis_quat((1, 0, 0), np.pi / 2)),
             rod("cap", (0, length / 2 - 0.03, zc), (0, length / 2 + 0.002, zc), radius * 0.75, WHITE, "satin")]
    return _design("pen", parts, 0.012, (0.0, 0.0, 2 * zc))


# ---------------------------------------------------------------- home
def cardboard_box(width: float = 0.3, depth: float = 0.25, height: float = 0.2, color: RGBA = (0.72, 0.56, 0.38, 1.0)) -> ObjectDesign:
    """Cardboard box with a tape strip, 0.8 kg; grasp at 2/3 height of its +x side."""
    parts = [box("body", (0, 0, height / 2), (depth / 2, width / 2, height / 2), color),
             box("tape", (0, 0, height), (0.025, width / 2 + 0.0005, 0.0006), (0.8, 0.7, 0.55, 1), "gloss")]
    return _design("box", parts, 0.8, (depth / 2, 0.0, 2 / 3 * height))


def toy(color: RGBA = (0.85, 0.15, 0.15, 1.0)) -> ObjectDesign:
    """Toy car on four wheels, 0.15 kg; grasp on the cabin roof."""
    parts = [box("chassis", (0, 0, 0.024), (0.06, 0.028, 0.012), color, "gloss"),
             box("cabin", (-0.01, 0, 0.046), (0.03, 0.024, 0.011), (0.6, 0.8, 0.95, 1), "gloss")]
    for k, (x, y) in enumerate(((0.038, 0.033), (0.038, -0.033), (-0.038, 0.033), (-0.038, -0.033))):
        parts.append(rod(f"wheel{k}", (x, y - 0.006, 0.015), (x, y + 0.006, 0.015), 0.015, BLACK, "satin"))
    return _design("toy", parts, 0.15, (-0.01, 0.0, 0.057))


def pillow(width: float = 0.42, thickness: float = 0.13, color: RGBA = (0.85, 0.55, 0.35, 1.0)) -> ObjectDesign:
    """Throw pillow, 0.4 kg; grasp at the middle of a side."""
    parts = [mesh_part("body", rounded_slab(width, width, thickness, 0.08, 0.05), (0, 0, thickness / 2), color)]
    return _design("pillow", parts, 0.4, (width / 2, 0.0, thickness / 2))


def towel(width: float = 0.3, depth: float = 0.2, thickness: float = 0.05, color: RGBA = (0.55, 0.75, 0.85, 1.0)) -> ObjectDesign:
    """Folded towel, 0.3 kg; grasp at the folded edge."""
    parts = [mesh_part("body", rounded_slab(depth, width, thickness, 0.02, 0.012), (0, 0, thickness / 2), color)]
    return _design("towel", parts, 0.3, (depth / 2, 0.0, thickness / 2))


#: category -> recipe (each takes optional size and colour parameters)
CATEGORIES = {
    "cup": cup, "mug": mug, "glass": glass, "bottle": bottle, "can": can, "bowl": bowl, "plate": plate,
    "kettle": kettle, "vase": vase, "jar": jar, "apple": apple, "orange": orange, "banana": banana,
    "cereal_box": cereal_box, "book": book, "phone": phone, "remote": remote, "gamepad": gamepad, "laptop": laptop,
    "keyboard": keyboard, "mouse": mouse, "pen": pen, "box": cardboard_box, "toy": toy, "pillow": pillow, "towel": towel,
}


def design(category: str, **params) -> ObjectDesign:
    """The :class:`ObjectDesign` of ``category`` with optional parameters."""
    if category not in CATEGORIES:
        raise ValueError(f"unknown object category {category!r}; known: {', '.join(sorted(CATEGORIES))}")
    try:
        return CATEGORIES[category](**params)
    except TypeError as exc:
        raise ValueError(f"{category}: {exc}") from exc


def add_object(spec: mujoco.MjSpec, name: str, obj: ObjectDesign, pos: Vec3, yaw: float) -> mujoco.MjsBody:
    """Write ``obj`` as a free body ``name`` with its base centre at ``pos``, turned by ``yaw``."""
    body = spec.worldbody.add_body(name=name, pos=list(pos), quat=list(yaw_quat(yaw)))
    body.add_freejoint(name=f"{name}/free")
    volumes = np.array([p.volume() for p in obj.parts])
    for part, v in zip(obj.parts, volumes):
        add_part(spec, body, part, prefix=f"{name}/", group=fmt.DYNAMIC_GROUP, mass=float(obj.mass * v / volumes.sum()),
                 friction=list(FRICTION), condim=CONDIM, contype=fmt.OBJECT_COLLISION[0],
                 conaffinity=fmt.OBJECT_COLLISION[1])
    spec.add_text(name=fmt.CATEGORY_PREFIX + name, data=obj.category)
    body.add_site(name=f"{name}:grasp", pos=list(obj.grasp), size=[0.01, 0, 0], group=GRASP_SITE_GROUP,
                  rgba=[1.0, 0.4, 0.1, 0.8])
    return body
