"""Furniture recipes: static bodies of convex parts, with anchors, a floor footprint and surfaces.

A recipe (``sofa``, ``bed`` … in :data:`KINDS`) takes size parameters in metres and returns a
:class:`Design` in the furniture's local frame: origin at the centre of its footprint on the
floor, +x its **front** (the way a seated person faces, the side a shelf or counter is used
from), y its width. :func:`add_furniture` writes a design as ONE static body (no joint) at
(x, y) turned by ``yaw`` (radians about +z): geoms in ``format.STATIC_GROUP`` with
``format.STATIC_COLLISION`` bits, the category
text ``hsi:category:BODY``, and the anchor sites of docs/scene-format.md:

- ``BODY:sit_<n>``: the seated pelvis, 0.1 m above the seat surface; site x axis = facing.
- ``BODY:lie``: the lying pelvis, 0.1 m above the lying surface; site x axis = towards the head.
- ``BODY:place_<n>``: a box site at the centre of a support surface, z = its height, size =
  its half extents (x, y) and 3 mm.

Anchor sites are in site group 3 (hidden by default in viewers). Seat heights follow common
furniture sizes: chair 0.45, sofa 0.42, stool 0.45–0.65, bar stool 0.75, bed top 0.535,
tables and desks 0.74, counters 0.9.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial import ConvexHull

from hsi_sim.scene import format as fmt
from hsi_sim.scene.geometry import (
    IDENTITY, RGBA, Part, Vec3, add_part, axis_quat, box, frustum, mesh_part, revolve, rod, rounded_slab,
    yaw_quat,
)

ANCHOR_SITE_GROUP = 3
SIT_ABOVE_SEAT = 0.1  # m, pelvis above the seat surface (docs/scene-format.md)

# palette (rgba)
OAK: RGBA = (0.71, 0.55, 0.37, 1.0)
WALNUT: RGBA = (0.40, 0.27, 0.18, 1.0)
BIRCH: RGBA = (0.85, 0.75, 0.60, 1.0)
WHITE: RGBA = (0.92, 0.91, 0.88, 1.0)
CREAM: RGBA = (0.93, 0.89, 0.80, 1.0)
BLACK: RGBA = (0.10, 0.10, 0.11, 1.0)
GRAPHITE: RGBA = (0.26, 0.27, 0.29, 1.0)
STEEL: RGBA = (0.72, 0.74, 0.77, 1.0)
STONE: RGBA = (0.80, 0.79, 0.76, 1.0)
NAVY: RGBA = (0.24, 0.32, 0.46, 1.0)
SLATE: RGBA = (0.45, 0.50, 0.56, 1.0)
SAGE: RGBA = (0.52, 0.60, 0.49, 1.0)
RUST: RGBA = (0.70, 0.40, 0.28, 1.0)
MUSTARD: RGBA = (0.80, 0.64, 0.28, 1.0)
LINEN: RGBA = (0.90, 0.87, 0.80, 1.0)
SOIL: RGBA = (0.24, 0.17, 0.12, 1.0)
TERRACOTTA: RGBA = (0.72, 0.42, 0.30, 1.0)
LEAF: tuple[RGBA, ...] = ((0.25, 0.48, 0.22, 1.0), (0.32, 0.55, 0.26, 1.0), (0.20, 0.40, 0.20, 1.0))

FABRICS: tuple[RGBA, ...] = (NAVY, SLATE, SAGE, RUST, MUSTARD, (0.55, 0.56, 0.58, 1.0))
WOODS: tuple[RGBA, ...] = (OAK, WALNUT, BIRCH)


@dataclass(frozen=True)
class Surface:
    """A horizontal support rectangle in the local frame: centre (x, y, z = height), half extents
    (x, y), free height above it (m; ``inf`` when nothing is above)."""

    center: Vec3
    half: tuple[float, float]
    clearance: float = math.inf


@dataclass(frozen=True)
class Anchor:
    """A sit or lie pelvis target in the local frame; ``yaw`` is the direction of the site's x axis."""

    kind: str
    pos: Vec3
    yaw: float = 0.0


@dataclass(frozen=True, eq=False)
class Design:
    """A piece of furniture in its local frame: parts, convex floor footprint (K, 2)
    counter-clockwise, support surfaces and sit/lie anchors."""

    kind: str
    parts: tuple[Part, ...]
    footprint: np.ndarray
    surfaces: tuple[Surface, ...] = ()
    anchors: tuple[Anchor, ...] = ()

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """Local bounding box of the footprint (xmin, ymin, xmax, ymax)."""
        (x0, y0), (x1, y1) = self.footprint.min(axis=0), self.footprint.max(axis=0)
        return float(x0), float(y0), float(x1), float(y1)


def to_world(xy: np.ndarray, x: float, y: float, yaw: float) -> np.ndarray:
    """Local (..., 2) floor points to world: rotate by ``yaw`` then translate by (x, y)."""
    c, s = math.cos(yaw), math.sin(yaw)
    p = np.asarray(xy, float)
    return np.stack([x + c * p[..., 0] - s * p[..., 1], y + s * p[..., 0] + c * p[..., 1]], axis=-1)


@dataclass(frozen=True)
class WorldSurface:
    """A support surface in the world: its place site name, centre, half extents, yaw, clearance."""

    site: str
    center: Vec3
    half: tuple[float, float]
    yaw: float
    clearance: float


@dataclass(frozen=True, eq=False)
class Furniture:
    """A design placed at (x, y) with ``yaw``, as body ``name``."""

    name: str
    design: Design
    x: float
    y: float
    yaw: float

    @property
    def kind(self) -> str:
        return self.design.kind

    @property
    def footprint(self) -> np.ndarray:
        """World (K, 2) convex footprint polygon, counter-clockwise."""
        return to_world(self.design.footprint, self.x, self.y, self.yaw)

    @property
    def surfaces(self) -> list[WorldSurface]:
        out = []
        for i, s in enumerate(self.design.surfaces):
            cx, cy = to_world(np.array(s.center[:2]), self.x, self.y, self.yaw)
            out.append(WorldSurface(f"{self.name}:place_{i}", (float(cx), float(cy), s.center[2]), s.half,
                                    self.yaw, s.clearance))
        return out

    def anchor_sites(self) -> list[tuple[str, str, np.ndarray, float]]:
        """(site name, kind, world position, world yaw) of every anchor, place sites included."""
        out = []
        for name, a in zip(_anchor_names(self.design), self.design.anchors):
            xy = to_world(np.array(a.pos[:2]), self.x, self.y, self.yaw)
            out.append((f"{self.name}:{name}", a.kind, np.array([xy[0], xy[1], a.pos[2]]), self.yaw + a.yaw))
        for s in self.surfaces:
            out.append((s.site, "place", np.array(s.center), s.yaw))
        return out


def _anchor_names(design: Design) -> list[str]:
    """``sit_<n>`` numbered per design, ``lie`` unnumbered when there is one."""
    n_lie = sum(a.kind == "lie" for a in design.anchors)
    count: dict[str, int] = {}
    names = []
    for a in design.anchors:
        k = count.get(a.kind, 0)
        count[a.kind] = k + 1
        names.append("lie" if a.kind == "lie" and n_lie == 1 else f"{a.kind}_{k}")
    return names


def add_furniture(spec: mujoco.MjSpec, furniture: Furniture) -> mujoco.MjsBody:
    """Write ``furniture`` into ``spec`` as one static body with geoms, category text and anchor sites."""
    f = furniture
    body = spec.worldbody.add_body(name=f.name, pos=[f.x, f.y, 0.0], quat=list(yaw_quat(f.yaw)))
    for part in f.design.parts:
        add_part(spec, body, part, prefix=f"{f.name}/", group=fmt.STATIC_GROUP, contype=fmt.STATIC_COLLISION[0],
                 conaffinity=fmt.STATIC_COLLISION[1])
    spec.add_text(name=fmt.CATEGORY_PREFIX + f.name, data=f.kind)
    for name, a in zip(_anchor_names(f.design), f.design.anchors):
        body.add_site(name=f"{f.name}:{name}", pos=list(a.pos), quat=list(yaw_quat(a.yaw)), size=[0.04, 0, 0],
                      group=ANCHOR_SITE_GROUP, rgba=[0.2, 0.6, 1.0, 0.5])
    for i, s in enumerate(f.design.surfaces):
        body.add_site(name=f"{f.name}:place_{i}", type=mujoco.mjtGeom.mjGEOM_BOX, pos=list(s.center),
                      size=[s.half[0], s.half[1], 0.003], group=ANCHOR_SITE_GROUP, rgba=[0.2, 1.0, 0.4, 0.3])
    return body


# ---------------------------------------------------------------- helpers
def _rect(x0: float, x1: float, y0: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float)


def _ngon(radius: float, n: int = 12) -> np.ndarray:
    """Regular n-gon circumscribing a circle of ``radius`` (a footprint that covers the circle)."""
    t = np.pi / n + 2 * np.pi * np.arange(n) / n
    return radius / np.cos(np.pi / n) * np.stack([np.cos(t), np.sin(t)], axis=1)


def _hull2d(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (K, 2) of floor points."""
    pts = np.asarray(points, float)
    return pts[ConvexHull(pts).vertices]


def _bx(name: str, x0: float, x1: float, y0: float, y1: float, z0: float, z1: float, rgba: RGBA,
        finish: str = "matte") -> Part:
    """Box primitive spanning [x0, x1] × [y0, y1] × [z0, z1]."""
    return box(name, ((x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2), ((x1 - x0) / 2, (y1 - y0) / 2, (z1 - z0) / 2),
               rgba, finish)


def _slab(name: str, x0: float, x1: float, y0: float, y1: float, z0: float, z1: float, rgba: RGBA,
          radius: float = 0.01, bevel: float = 0.0, finish: str = "matte", tilt: float = 0.0) -> Part:
    """Rounded slab mesh spanning the box [x0, x1] × [y0, y1] × [z0, z1], tilted ``tilt`` rad about y."""
    mesh = rounded_slab(x1 - x0, y1 - y0, z1 - z0, radius, bevel)
    quat = axis_quat((0.0, 1.0, 0.0), tilt) if tilt else IDENTITY
    return mesh_part(name, mesh, ((x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2), rgba, finish, quat)


def _legs(prefix: str, hx: float, hy: float, z1: float, half: float, rgba: RGBA, taper: float = 1.0) -> list[Part]:
    """Four square legs at (±hx, ±hy) from the floor to ``z1``, half width ``half`` (tapering to
    ``taper`` × half at the floor)."""
    parts = []
    for i, (sx, sy) in enumerate(((1, 1), (-1, 1), (-1, -1), (1, -1))):
        if taper == 1.0:
            parts.append(_bx(f"{prefix}{i}", sx * hx - half, sx * hx + half, sy * hy - half, sy * hy + half, 0.0, z1,
                             rgba))
        else:
            r = half * math.sqrt(2)
            mesh = frustum(r * taper, r, z1, sections=4)
            parts.append(mesh_part(f"{prefix}{i}", mesh, (sx * hx, sy * hy, z1 / 2), rgba, quat=yaw_quat(math.pi / 4)))
    return parts


def _knob(name: str, x: float, y: float, z: float, rgba: RGBA = STEEL) -> Part:
    return Part(name, "sphere", (0.012,), (x, y, z), IDENTITY, rgba, "metal")


def _check(cond: bool, msg: str) -> None:
    if not cond:
        raise ValueError(msg)


# ---------------------------------------------------------------- seating
def _upholstered(kind: str, width: float, depth: float, seat_height: float, seats: int, back_height: float,
                 arm_height: float, arm_width: float, color: RGBA, legs: RGBA, lie: bool) -> Design:
    _check(seats >= 1 and width - 2 * arm_width >= 0.5 * seats, f"{kind}: width {width} m is too small for {seats} seats")
    d, w, aw, sh = depth, width, arm_width, seat_height
    darker = tuple(c * 0.85 for c in color[:3]) + (1.0,)
    base_top, back_t, cushion_back = sh - 0.13, 0.18, 0.16
    parts = _legs("leg", d / 2 - 0.06, w / 2 - 0.06, 0.08, 0.02, legs, taper=0.7)
    parts.append(_slab("base", -d / 2, d / 2, -w / 2 + aw, w / 2 - aw, 0.08, base_top, darker, 0.02))
    parts.append(_slab("back", -d / 2, -d / 2 + back_t, -w / 2 + aw - 0.01, w / 2 - aw + 0.01, 0.08, back_height,
                       color, 0.04, 0.03))
    for side, sgn in (("arm_l", 1), ("arm_r", -1)):
        y0, y1 = sorted((sgn * (w / 2 - aw), sgn * w / 2))
        parts.append(_slab(side, -d / 2, d / 2, y0, y1, 0.08, arm_height, color, 0.05, 0.035))
    inner = w - 2 * aw
    seat_w = inner / seats
    anchors = []
    x_front_back = -d / 2 + back_t + cushion_back
    for i in range(seats):
        yc = -inner / 2 + (i + 0.5) * seat_w
        parts.append(_slab(f"seat{i}", -d / 2 + back_t - 0.01, d / 2 - 0.01, yc - seat_w / 2 + 0.004,
                           yc + seat_w / 2 - 0.004, base_top, sh, color, 0.05, 0.035))
        parts.append(_slab(f"cushion{i}", -d / 2 + back_t - 0.02, x_front_back, yc - seat_w / 2 + 0.006,
                           yc + seat_w / 2 - 0.006, sh - 0.005, back_height - 0.04, color, 0.06, 0.05, tilt=-0.12))
        anchors.append(Anchor("sit", (x_front_back + 0.13, yc, sh + SIT_ABOVE_SEAT), 0.0))
    if lie:
        _check(inner >= 1.2, f"{kind}: width {width} m is too small to lie on (inner width >= 1.2 m)")
        x_mid = (x_front_back + d / 2) / 2
        anchors.append(Anchor("lie", (x_mid, inner / 2 - 0.8, sh + SIT_ABOVE_SEAT), math.pi / 2))
    return Design(kind, tuple(parts), _rect(-d / 2, d / 2, -w / 2, w / 2), (), tuple(anchors))


def sofa(width: float = 2.1, depth: float = 0.92, seat_height: float = 0.42, seats: int = 3, back_height: float = 0.85,
         arm_height: float = 0.62, color: RGBA = SLATE, legs: RGBA = WALNUT) -> Design:
    """Sofa with ``seats`` seat and back cushions, two arms; one sit anchor per seat and a lie
    anchor on the seat with the head towards the +y arm."""
    return _upholstered("sofa", width, depth, seat_height, seats, back_height, arm_height, 0.18, color, legs, True)


def armchair(width: float = 0.92, depth: float = 0.88, seat_height: float = 0.42, back_height: float = 0.88,
             arm_height: float = 0.62, color: RGBA = MUSTARD, legs: RGBA = WALNUT) -> Design:
    """Armchair: one seat, two arms, a sit anchor."""
    return _upholstered("armchair", width, depth, seat_height, 1, back_height, arm_height, 0.17, color, legs, False)


def bed(width: float = 1.6, length: float = 2.05, top: float = 0.535, headboard: float = 1.0,
        sit_sides: tuple[int, ...] = (1, -1), color: RGBA = LINEN, duvet: RGBA = NAVY, wood: RGBA = OAK) -> Design:
    """Bed with the headboard at -x: frame, mattress, duvet, pillows. Lie anchor with its x axis
    towards the headboard; one sit anchor on each side in ``sit_sides`` (+1: the +y side); a
    place surface on the duvet at the foot end."""
    _check(0.8 <= width <= 2.0 and 1.9 <= length <= 2.3, "bed: width must be in [0.8, 2.0] m, length in [1.9, 2.3] m")
    L, W = length, width
    parts = _legs("leg", L / 2 - 0.05, W / 2 - 0.05, 0.12, 0.03, wood)
    parts.append(_slab("frame", -L / 2 + 0.06, L / 2, -W / 2, W / 2, 0.1, 0.3, wood, 0.02))
    parts.append(_slab("headboard", -L / 2, -L / 2 + 0.07, -W / 2, W / 2, 0.05, headboard, wood, 0.02, 0.015))
    parts.append(_slab("mattress", -L / 2 + 0.08, L / 2 - 0.02, -W / 2 + 0.02, W / 2 - 0.02, 0.3, top - 0.03, color,
                       0.05, 0.04))
    parts.append(_slab("duvet", -L / 2 + 0.62, L / 2 - 0.01, -W / 2 + 0.01, W / 2 - 0.01, top - 0.05, top, duvet,
                       0.04, 0.02))
    n_pillow = 2 if W >= 1.2 else 1
    pw = (W - 0.12) / n_pillow
    for i in range(n_pillow):
        y0 = -W / 2 + 0.06 + i * pw
        parts.append(_slab(f"pillow{i}", -L / 2 + 0.1, -L / 2 + 0.48, y0 + 0.02, y0 + pw - 0.02, top - 0.04,
                           top + 0.08, WHITE, 0.06, 0.05))
    anchors = [Anchor("sit", (0.15, s * (W / 2 - 0.2), top + SIT_ABOVE_SEAT), s * math.pi / 2) for s in sit_sides]
    anchors.append(Anchor("lie", (-L / 2 + 1.05, 0.0, top + SIT_ABOVE_SEAT), math.pi))
    foot = Surface((L / 2 - 0.35, 0.0, top), (0.25, W / 2 - 0.15))
    return Design("bed", tuple(parts), _rect(-L / 2, L / 2, -W / 2, W / 2), (foot,), tuple(anchors))


def chair(seat_height: float = 0.45, width: float = 0.46, depth: float = 0.5, back_height: float = 0.9,
          wood: RGBA = OAK, color: RGBA = LINEN) -> Design:
    """Dining chair: four legs, wooden seat with a pad, back rest at -x; one sit anchor."""
    d, w, sh = depth, width, seat_height
    parts = _legs("leg", d / 2 - 0.03, w / 2 - 0.03, sh - 0.03, 0.018, wood, taper=0.75)
    for i, sy in enumerate((1, -1)):
        y = sy * (w / 2 - 0.03)
        parts.append(_bx(f"post{i}", -d / 2 + 0.012, -d / 2 + 0.048, y - 0.018, y + 0.018, sh - 0.03, back_height, wood))
    parts.append(_slab("seat", -d / 2, d / 2, -w / 2, w / 2, sh - 0.045, sh - 0.015, wood, 0.02))
    parts.append(_slab("pad", -d / 2 + 0.05, d / 2 - 0.02, -w / 2 + 0.025, w / 2 - 0.025, sh - 0.02, sh, color,
                       0.03, 0.008))
    parts.append(_slab("back", -d / 2 + 0.01, -d / 2 + 0.04, -w / 2 + 0.04, w / 2 - 0.04, sh + 0.22, back_height - 0.01,
                       wood, 0.02))
    parts.append(_bx("rail", -d / 2 + 0.015, -d / 2 + 0.04, -w / 2 + 0.04, w / 2 - 0.04, sh + 0.08, sh + 0.12, wood))
    anchor = Anchor("sit", (-d / 2 + 0.19, 0.0, sh + SIT_ABOVE_SEAT))
    return Design("chair", tuple(parts), _rect(-d / 2, d / 2, -w / 2, w / 2), (), (anchor,))


def office_chair(seat_height: float = 0.47, color: RGBA = GRAPHITE) -> Design:
    """Swivel office chair (static): five-star base on casters, gas column, seat, tilted back,
    armrests; one sit anchor."""
    sh = seat_height
    parts = []
    for k in range(5):
        a = 2 * math.pi * k / 5
        c, s = math.cos(a), math.sin(a)
        parts.append(rod(f"star{k}", (0.02 * c, 0.02 * s, 0.085), (0.29 * c, 0.29 * s, 0.07), 0.016, BLACK, "satin"))
        parts.append(Part(f"caster{k}", "sphere", (0.03,), (0.29 * c, 0.29 * s, 0.03), IDENTITY, BLACK, "satin"))
    parts.append(rod("column", (0, 0, 0.08), (0, 0, sh - 0.09), 0.025, STEEL, "metal"))
    parts.append(_bx("mech", -0.1, 0.1, -0.1, 0.1, sh - 0.11, sh - 0.075, BLACK))
    parts.append(_slab("seat", -0.25, 0.25, -0.25, 0.25, sh - 0.08, sh, color, 0.08, 0.03))
    parts.append(_bx("spine", -0.29, -0.25, -0.04, 0.04, sh - 0.1, sh + 0.2, BLACK))
    parts.append(_slab("back", -0.31, -0.25, -0.23, 0.23, sh + 0.12, sh + 0.6, color, 0.08, 0.025, tilt=-0.12))
    for i, sy in enumerate((1, -1)):
        y = sy * 0.26
        parts.append(_bx(f"armpost{i}", -0.05, -0.01, y - 0.015, y + 0.015, sh - 0.05, sh + 0.2, BLACK))
        parts.append(_slab(f"armpad{i}", -0.16, 0.1, y - 0.035, y + 0.035, sh + 0.2, sh + 0.23, BLACK, 0.03))
    anchor = Anchor("sit", (-0.04, 0.0, sh + SIT_ABOVE_SEAT))
    footprint = _hull2d(np.concatenate([_ngon(0.33, 10), [(-0.36, 0.24), (-0.36, -0.24)]]))
    return Design("office_chair", tuple(parts), footprint, (), (anchor,))


def stool(seat_height: float = 0.45, radius: float = 0.17, wood: RGBA = OAK) -> Design:
    """Round stool on four splayed legs with a rail; one sit anchor (facing +x)."""
    _check(0.35 <= seat_height <= 0.7, "stool: seat_height must be in [0.35, 0.7] m (use bar_stool above)")
    sh, r = seat_height, radius
    seat = revolve([(0, 0), (r - 0.01, 0), (r, 0.015), (r, 0.025), (r - 0.02, 0.04), (0, 0.04)], 32)
    parts = [mesh_part("seat", seat, (0, 0, sh - 0.04), wood, "satin")]
    foot = r * 0.95
    for k in range(4):
        a = math.pi / 4 + k * math.pi / 2
        c, s = math.cos(a), math.sin(a)
        parts.append(rod(f"leg{k}", (0.6 * r * c, 0.6 * r * s, sh - 0.04), (foot * c, foot * s, 0.015), 0.016, wood))
    z_rail = 0.35 * sh
    q = 0.6 * r + (foot - 0.6 * r) * (1 - z_rail / sh)
    for k in range(4):
        a0, a1 = math.pi / 4 + k * math.pi / 2, math.pi / 4 + (k + 1) * math.pi / 2
        parts.append(rod(f"rail{k}", (q * math.cos(a0), q * math.sin(a0), z_rail), (q * math.cos(a1), q * math.sin(a1), z_rail),
                         0.01, wood))
    anchor = Anchor("sit", (0.0, 0.0, sh + SIT_ABOVE_SEAT))
    half = max(r, foot * math.sqrt(0.5) + 0.02)
    return Design("stool", tuple(parts), _rect(-half, half, -half, half), (), (anchor,))


def bar_stool(seat_height: float = 0.75, radius: float = 0.18, color: RGBA = BLACK) -> Design:
    """Bar stool: round base, chrome column, footrest ring, cushioned seat; one sit anchor."""
    sh, r = seat_height, radius
    parts = [mesh_part("base", frustum(0.22, 0.2, 0.02), (0, 0, 0.01), STEEL, "metal"),
             rod("column", (0, 0, 0.02), (0, 0, sh - 0.06), 0.026, STEEL, "metal")]
    z_ring, q, n = 0.45 * sh, 0.16, 8
    pts = [(q * math.cos(2 * math.pi * k / n), q * math.sin(2 * math.pi * k / n), z_ring) for k in range(n)]
    for k in range(n):
        parts.append(rod(f"ring{k}", pts[k], pts[(k + 1) % n], 0.009, STEEL, "metal", shape="capsule"))
    for k in range(0, n, 2):
        parts.append(rod(f"spoke{k}", (0, 0, z_ring), pts[k], 0.008, STEEL, "metal"))
    seat = revolve([(0, 0), (r, 0), (r, 0.04), (r - 0.03, 0.07), (0, 0.075)], 32)
    parts.append(mesh_part("seat", seat, (0, 0, sh - 0.075), color, "satin"))
    anchor = Anchor("sit", (0.0, 0.0, sh + SIT_ABOVE_SEAT))
    return Design("bar_stool", tuple(parts), _rect(-0.22, 0.22, -0.22, 0.22), (), (anchor,))


# ---------------------------------------------------------------- tables
def dining_table(length: float = 1.6, width: float = 0.9, height: float = 0.74, round_top: bool = False,
                 wood: RGBA = OAK) -> Design:
    """Dining table, length along y: a rounded top on tapered legs with an apron, or (``round_top``)
    a disc of diameter ``length`` on a pedestal. One place surface (the top)."""
    h, t = height, 0.035
    if round_top:
        r = length / 2
        parts = [mesh_part("top", revolve([(0, 0), (r - 0.01, 0), (r, 0.01), (r, t - 0.01), (r - 0.01, t), (0, t)], 48),
                           (0, 0, h - t), wood, "satin"),
                 rod("pedestal", (0, 0, 0.04), (0, 0, h - t), 0.05, wood),
                 mesh_part("foot", frustum(0.32, 0.22, 0.05, 32), (0, 0, 0.025), wood)]
        surf = Surface((0.0, 0.0, h), (r * 0.68, r * 0.68))
        return Design("dining_table", tuple(parts), _ngon(r, 16), (surf,))
    hx, hy = width / 2, length / 2
    parts = [_slab("top", -hx, hx, -hy, hy, h - t, h, wood, 0.03, finish="satin")]
    parts += _legs("leg", hx - 0.07, hy - 0.07, h - t, 0.032, wood, taper=0.65)
    parts.append(_bx("apron_x0", -hx + 0.06, -hx + 0.08, -hy + 0.1, hy - 0.1, h - t - 0.09, h - t, wood))
    parts.append(_bx("apron_x1", hx - 0.08, hx - 0.06, -hy + 0.1, hy - 0.1, h - t - 0.09, h - t, wood))
    parts.append(_bx("apron_y0", -hx + 0.1, hx - 0.1, -hy + 0.06, -hy + 0.08, h - t - 0.09, h - t, wood))
    parts.append(_bx("apron_y1", -hx + 0.1, hx - 0.1, hy - 0.08, hy - 0.06, h - t - 0.09, h - t, wood))
    surf = Surface((0.0, 0.0, h), (hx - 0.04, hy - 0.04))
    return Design("dining_table", tuple(parts), _rect(-hx, hx, -hy, hy), (surf,))


def coffee_table(length: float = 1.1, width: float = 0.6, height: float = 0.42, wood: RGBA = WALNUT) -> Design:
    """Low table, length along y, with a lower shelf: place surfaces top (0) and shelf (1)."""
    hx, hy, h = width / 2, length / 2, height
    parts = [_slab("top", -hx, hx, -hy, hy, h - 0.04, h, wood, 0.04, finish="satin"),
             _slab("shelf", -hx + 0.04, hx - 0.04, -hy + 0.04, hy - 0.04, 0.1, 0.12, wood, 0.02)]
    parts += _legs("leg", hx - 0.04, hy - 0.04, h - 0.04, 0.022, wood)
    top = Surface((0.0, 0.0, h), (hx - 0.04, hy - 0.04))
    shelf = Surface((0.0, 0.0, 0.12), (hx - 0.09, hy - 0.09), clearance=h - 0.04 - 0.12)
    return Design("coffee_table", tuple(parts), _rect(-hx, hx, -hy, hy), (top, shelf))


def side_table(diameter: float = 0.5, height: float = 0.55, wood: RGBA = OAK) -> Design:
    """Round side table on three legs; one place surface."""
    r, h = diameter / 2, height
    parts = [mesh_part("top", frustum(r, r, 0.03, 40), (0, 0, h - 0.015), wood, "satin")]
    for k in range(3):
        a = math.pi / 3 + 2 * math.pi * k / 3
        c, s = math.cos(a), math.sin(a)
        parts.append(rod(f"leg{k}", (0.55 * r * c, 0.55 * r * s, h - 0.03), (0.8 * r * c, 0.8 * r * s, 0.014), 0.014, WALNUT))
    surf = Surface((0.0, 0.0, h), (r * 0.66, r * 0.66))
    return Design("side_table", tuple(parts), _ngon(r, 12), (surf,))


def nightstand(width: float = 0.5, depth: float = 0.4, height: float = 0.56, lamp: bool = True, wood: RGBA = OAK,
               front: RGBA = WHITE) -> Design:
    """Nightstand with two drawers and (``lamp``) a table lamp on the -y half of its top; one
    place surface (the free part of the top)."""
    hx, hy, h = depth / 2, width / 2, height
    parts = _legs("leg", hx - 0.04, hy - 0.04, 0.08, 0.015, wood)
    parts.append(_bx("body", -hx, hx - 0.02, -hy, hy, 0.07, h - 0.03, wood))
    parts.append(_slab("top", -hx, hx, -hy, hy, h - 0.03, h, wood, 0.015, finish="satin"))
    dz = (h - 0.03 - 0.09) / 2
    for i in range(2):
        z0 = 0.085 + i * dz
        parts.append(_bx(f"drawer{i}", hx - 0.02, hx, -hy + 0.02, hy - 0.02, z0, z0 + dz - 0.01, front))
        parts.append(_knob(f"knob{i}", hx + 0.008, 0.0, z0 + dz / 2))
    if lamp:
        ly = -hy + 0.13
        parts += [mesh_part("lamp_base", frustum(0.07, 0.05, 0.03), (-0.02, ly, h + 0.015), GRAPHITE, "satin"),
                  rod("lamp_stem", (-0.02, ly, h + 0.03), (-0.02, ly, h + 0.3), 0.008, STEEL, "metal"),
                  mesh_part("lamp_shade", frustum(0.12, 0.085, 0.18), (-0.02, ly, h + 0.33), CREAM)]
        y0 = ly + 0.13
        surf = Surface((0.0, (y0 + hy - 0.03) / 2, h), (hx - 0.04, (hy - 0.03 - y0) / 2))
    else:
        surf = Surface((0.0, 0.0, h), (hx - 0.04, hy - 0.04))
    return Design("nightstand", tuple(parts), _rect(-hx, hx + 0.02, -hy, hy), (surf,))


def desk(length: float = 1.4, depth: float = 0.7, height: float = 0.74, monitor: bool = False, wood: RGBA = BIRCH,
         frame: RGBA = WHITE) -> Design:
    """Desk, length along y, used from +x: drawer pedestal on +y, panel leg on -y, modesty panel,
    (``monitor``) a screen at the back; one place surface (the top, in front of the screen)."""
    hx, hy, h = depth / 2, length / 2, height
    parts = [_slab("top", -hx, hx, -hy, hy, h - 0.03, h, wood, 0.015, finish="satin"),
             _bx("pedestal", -hx + 0.03, hx - 0.05, hy - 0.44, hy - 0.02, 0.02, h - 0.03, frame),
             _bx("panel", -hx + 0.03, hx - 0.03, -hy + 0.02, -hy + 0.05, 0.0, h - 0.03, frame),
             _bx("modesty", -hx + 0.03, -hx + 0.05, -hy + 0.05, hy - 0.44, 0.3, h - 0.03, frame)]
    dz = (h - 0.07) / 3
    for i in range(3):
        z0 = 0.03 + i * dz
        parts.append(_bx(f"drawer{i}", hx - 0.05, hx - 0.03, hy - 0.43, hy - 0.03, z0, z0 + dz - 0.01, wood))
        parts.append(_knob(f"knob{i}", hx - 0.02, hy - 0.23, z0 + dz * 0.7))
    x0 = -hx + 0.04
    if monitor:
        parts += [_bx("monitor_foot", -hx + 0.06, -hx + 0.24, -0.12, 0.12, h, h + 0.01, GRAPHITE, "satin"),
                  _bx("monitor_neck", -hx + 0.1, -hx + 0.13, -0.03, 0.03, h + 0.01, h + 0.16, GRAPHITE, "satin"),
                  _slab("monitor", -hx + 0.07, -hx + 0.1, -0.3, 0.3, h + 0.12, h + 0.47, BLACK, 0.01, finish="gloss")]
        x0 = -hx + 0.27
    surf = Surface(((x0 + hx - 0.04) / 2, 0.0, h), ((hx - 0.04 - x0) / 2, hy - 0.04))
    return Design("desk", tuple(parts), _rect(-hx, hx, -hy, hy), (surf,))


# ---------------------------------------------------------------- storage
def bookshelf(width: float = 0.9, depth: float = 0.32, height: float = 1.9, shelves: int = 5, wood: RGBA = WALNUT) -> Design:
    """Open bookshelf, width along y, back at -x: ``shelves`` compartments of equal height; a
    place surface on every compartment floor up to 1.6 m, with its clearance."""
    _check(2 <= shelves <= 7, "bookshelf: shelves must be in 2..7")
    hx, hy, H, t = depth / 2, width / 2, height, 0.02
    parts = [_bx("side0", -hx, hx, hy - t, hy, 0.0, H, wood), _bx("side1", -hx, hx, -hy, -hy + t, 0.0, H, wood),
             _bx("top", -hx, hx, -hy + t, hy - t, H - t, H, wood), _bx("plinth", -hx + 0.02, hx - 0.02, -hy + t, hy - t, 0.0, 0.08, wood),
             _bx("bottom", -hx, hx, -hy + t, hy - t, 0.08, 0.1, wood),
             _bx("back", -hx, -hx + 0.01, -hy + t, hy - t, 0.1, H - t, tuple(c * 0.8 for c in wood[:3]) + (1.0,))]
    gap = (H - t - 0.1) / shelves
    surfaces = []
    for k in range(shelves):
        z = 0.1 + k * gap
        if k > 0:
            parts.append(_bx(f"shelf{k}", -hx + 0.01, hx, -hy + t, hy - t, z - t, z, wood))
        if z <= 1.6:
            surfaces.append(Surface((0.005, 0.0, z), (hx - 0.025, hy - t - 0.015), clearance=gap - t))
    return Design("bookshelf", tuple(parts), _rect(-hx, hx, -hy, hy), tuple(surfaces))


def wardrobe(width: float = 1.2, depth: float = 0.6, height: float = 2.0, color: RGBA = WHITE, wood: RGBA = OAK) -> Design:
    """Two-door wardrobe, width along y, doors at +x with bar handles. No anchors."""
    hx, hy, H = depth / 2, width / 2, height
    parts = [_bx("plinth", -hx, hx - 0.05, -hy + 0.02, hy - 0.02, 0.0, 0.08, GRAPHITE),
             _bx("body", -hx, hx - 0.02, -hy, hy, 0.08, H - 0.03, color),
             _slab("top", -hx, hx, -hy, hy, H - 0.03, H, wood, 0.01)]
    for i, sy in enumerate((1, -1)):
        y0, y1 = sorted((sy * 0.003, sy * (hy - 0.003)))
        parts.append(_bx(f"door{i}", hx - 0.02, hx, y0, y1, 0.09, H - 0.04, color, "satin"))
        parts.append(rod(f"handle{i}", (hx + 0.025, sy * 0.05, 0.85), (hx + 0.025, sy * 0.05, 1.25), 0.01, STEEL,
                         "metal", shape="capsule"))
    return Design("wardrobe", tuple(parts), _rect(-hx, hx + 0.04, -hy, hy))


def cabinet(width: float = 1.4, depth: float = 0.45, height: float = 0.85, color: RGBA = WHITE, wood: RGBA = OAK) -> Design:
    """Sideboard / low cabinet, width along y, doors at +x; one place surface (the top)."""
    hx, hy, h = depth / 2, width / 2, height
    parts = _legs("leg", hx - 0.05, hy - 0.05, 0.12, 0.016, wood, taper=0.6)
    parts.append(_bx("body", -hx, hx - 0.02, -hy, hy, 0.11, h - 0.03, color))
    parts.append(_slab("top", -hx, hx, -hy, hy, h - 0.03, h, wood, 0.015, finish="satin"))
    n = max(2, round(width / 0.45))
    dw = width / n
    for i in range(n):
        y0 = -hy + i * dw
        parts.append(_bx(f"door{i}", hx - 0.02, hx, y0 + 0.003, y0 + dw - 0.003, 0.12, h - 0.04, color, "satin"))
        parts.append(_knob(f"knob{i}", hx + 0.008, y0 + (dw - 0.06 if i % 2 == 0 else 0.06), h - 0.15))
    surf = Surface((0.0, 0.0, h), (hx - 0.04, hy - 0.04))
    return Design("cabinet", tuple(parts), _rect(-hx, hx + 0.02, -hy, hy), (surf,))


# ---------------------------------------------------------------- kitchen
def kitchen_counter(length: float = 2.4, depth: float = 0.62, height: float = 0.9, sink_at: float | None = None,
                    stove_at: float | None = None, upper: bool = True, color: RGBA = WHITE, top: RGBA = STONE) -> Design:
    """Base cabinets with a stone top, length along y, used from +x; optional sink and cooktop
    centred at y = ``sink_at`` / ``stove_at`` and wall cabinets above (bottom at 1.45 m). The
    free stretches of the top (>= 0.3 m) are the place surfaces, left to right (-y to +y)."""
    hx, hy, h = depth / 2, length / 2, height
    fixtures = sorted([(y, "sink", 0.3) for y in ([sink_at] if sink_at is not None else [])]
                      + [(y, "stove", 0.31) for y in ([stove_at] if stove_at is not None else [])])
    for y, what, half in fixtures:
        _check(-hy + half <= y <= hy - half, f"kitchen_counter: {what}_at {y} m does not fit in length {length} m")
    _check(len(fixtures) < 2 or fixtures[1][0] - fixtures[0][0] >= 0.61, "kitchen_counter: sink and stove overlap")
    parts = [_bx("plinth", -hx, hx - 0.07, -hy, hy, 0.0, 0.1, GRAPHITE),
             _bx("body", -hx, hx - 0.03, -hy, hy, 0.1, h - 0.04, color),
             _slab("top", -hx, hx + 0.02, -hy, hy, h - 0.04, h, top, 0.005, finish="satin")]
    n = max(1, round(length / 0.6))
    dw = length / n
    for i in range(n):
        y0 = -hy + i * dw
        parts.append(_bx(f"door{i}", hx - 0.03, hx - 0.01, y0 + 0.003, y0 + dw - 0.003, 0.11, h - 0.05, color, "satin"))
        parts.append(rod(f"handle{i}", (hx + 0.005, y0 + 0.15, h - 0.1), (hx + 0.005, y0 + dw - 0.15, h - 0.1), 0.008,
                         STEEL, "metal", shape="capsule"))
    for y, what, _ in fixtures:
        if what == "sink":
            parts += [_bx("sink", -0.2, 0.22, y - 0.27, y + 0.27, h - 0.001, h + 0.002, STEEL, "metal"),
                      _bx("basin", -0.17, 0.19, y - 0.24, y + 0.24, h - 0.001, h + 0.003, (0.45, 0.47, 0.5, 1), "metal"),
                      rod("tap", (-hx + 0.08, y, h), (-hx + 0.08, y, h + 0.3), 0.014, STEEL, "metal"),
                      rod("spout", (-hx + 0.08, y, h + 0.29), (-hx + 0.26, y, h + 0.29), 0.011, STEEL, "metal", "capsule")]
        else:
            parts.append(_bx("cooktop", -0.25, 0.25, y - 0.29, y + 0.29, h - 0.001, h + 0.004, BLACK, "gloss"))
            for k, (bx, by) in enumerate(((-0.12, -0.14), (-0.12, 0.14), (0.12, -0.14), (0.12, 0.14))):
                parts.append(Part(f"burner{k}", "cylinder", (0.08, 0.0012), (bx, y + by, h + 0.005), IDENTITY,
                                  (0.3, 0.3, 0.32, 1), "satin"))
    clearance = math.inf
    if upper:
        clearance = 1.45 - h
        parts.append(_bx("upper", -hx, -hx + 0.35, -hy, hy, 1.45, 2.15, color))
        for i in range(n):
            y0 = -hy + i * dw
            parts.append(_bx(f"udoor{i}", -hx + 0.35, -hx + 0.37, y0 + 0.003, y0 + dw - 0.003, 1.455, 2.145, color, "satin"))
    surfaces = []
    edges = [-hy] + [e for y, _, half in fixtures for e in (y - half, y + half)] + [hy]
    for a, b in zip(edges[::2], edges[1::2]):
        if b - a >= 0.3:
            surfaces.append(Surface((0.03, (a + b) / 2, h), (hx - 0.06, (b - a) / 2 - 0.04), clearance))
    return Design("kitchen_counter", tuple(parts), _rect(-hx, hx + 0.02, -hy, hy), tuple(surfaces))


def kitchen_island(length: float = 1.8, depth: float = 0.95, height: float = 0.9, overhang: float = 0.28,
                   color: RGBA = NAVY, top: RGBA = STONE) -> Design:
    """Island, length along y: cabinets on the -x side, a knee overhang of ``overhang`` on +x for
    stools; one place surface (the top)."""
    hx, hy, h = depth / 2, length / 2, height
    xb = hx - overhang
    parts = [_bx("plinth", -hx + 0.06, xb - 0.02, -hy + 0.02, hy - 0.02, 0.0, 0.1, GRAPHITE),
             _bx("body", -hx + 0.03, xb, -hy, hy, 0.1, h - 0.04, color),
             _slab("top", -hx, hx, -hy, hy, h - 0.04, h, top, 0.01, finish="satin")]
    n = max(1, round(length / 0.6))
    dw = length / n
    for i in range(n):
        y0 = -hy + i * dw
        parts.append(_bx(f"door{i}", -hx + 0.01, -hx + 0.03, y0 + 0.003, y0 + dw - 0.003, 0.11, h - 0.05, color, "satin"))
        parts.append(rod(f"handle{i}", (-hx - 0.005, y0 + 0.15, h - 0.1), (-hx - 0.005, y0 + dw - 0.15, h - 0.1),
                         0.008, STEEL, "metal", shape="capsule"))
    surf = Surface((0.0, 0.0, h), (hx - 0.04, hy - 0.04))
    return Design("kitchen_island", tuple(parts), _rect(-hx - 0.015, hx, -hy, hy), (surf,))


def fridge(width: float = 0.75, depth: float = 0.7, height: float = 1.85, color: RGBA = STEEL) -> Design:
    """Fridge-freezer, door at +x with bar handles. No anchors."""
    hx, hy, H = depth / 2, width / 2, height
    parts = [_slab("body", -hx, hx - 0.04, -hy, hy, 0.02, H, color, 0.03, finish="metal"),
             _bx("feet", -hx + 0.05, hx - 0.1, -hy + 0.05, hy - 0.05, 0.0, 0.02, BLACK),
             _slab("freezer", hx - 0.045, hx, -hy + 0.005, hy - 0.005, 0.03, 0.68, color, 0.02, finish="metal"),
             _slab("door", hx - 0.045, hx, -hy + 0.005, hy - 0.005, 0.69, H - 0.01, color, 0.02, finish="metal")]
    for name, z0, z1 in (("handle0", 0.42, 0.64), ("handle1", 0.75, 1.25)):
        parts.append(rod(name, (hx + 0.035, hy - 0.07, z0), (hx + 0.035, hy - 0.07, z1), 0.012, GRAPHITE, "metal",
                         shape="capsule"))
    return Design("fridge", tuple(parts), _rect(-hx, hx + 0.05, -hy, hy))


# ---------------------------------------------------------------- living room
def tv_stand(width: float = 1.6, depth: float = 0.42, height: float = 0.5, tv_width: float = 1.1,
             wood: RGBA = WALNUT, front: RGBA = GRAPHITE) -> Design:
    """Low media cabinet with a flat TV at the back of its top, width along y, facing +x; one
    place surface: the strip of the top in front of the TV."""
    hx, hy, h = depth / 2, width / 2, height
    _check(tv_width <= width, "tv_stand: tv_width must be <= width")
    parts = _legs("leg", hx - 0.04, hy - 0.05, 0.1, 0.015, wood)
    parts.append(_bx("body", -hx, hx - 0.02, -hy, hy, 0.09, h - 0.03, wood))
    parts.append(_slab("top", -hx, hx, -hy, hy, h - 0.03, h, wood, 0.015, finish="satin"))
    n = max(2, round(width / 0.5))
    dw = width / n
    for i in range(n):
        y0 = -hy + i * dw
        parts.append(_bx(f"front{i}", hx - 0.02, hx, y0 + 0.003, y0 + dw - 0.003, 0.1, h - 0.04, front, "satin"))
    tv_h = tv_width * 9 / 16 + 0.02
    xs = -hx + 0.06
    parts += [_bx("tv_foot", xs - 0.05, xs + 0.09, -0.16, 0.16, h, h + 0.012, BLACK, "satin"),
              _bx("tv_neck", xs - 0.02, xs + 0.01, -0.03, 0.03, h + 0.012, h + 0.12, BLACK, "satin"),
              _slab("tv", xs - 0.04, xs, -tv_width / 2, tv_width / 2, h + 0.08, h + 0.08 + tv_h, BLACK, 0.01,
                    finish="gloss")]
    x0 = xs + 0.1
    surf = Surface(((x0 + hx - 0.02) / 2, 0.0, h), ((hx - 0.02 - x0) / 2, hy - 0.04))
    return Design("tv_stand", tuple(parts), _rect(-hx, hx, -hy, hy), (surf,))


def plant(pot_radius: float = 0.18, height: float = 1.2, variant: int = 0, pot: RGBA = TERRACOTTA) -> Design:
    """Potted plant: tapered pot, soil, stem and foliage spheres around the top (layout fixed by
    ``variant``). No anchors; the footprint covers the foliage."""
    R = pot_radius
    ph = min(0.45, 0.3 * height + 0.05)
    rng = np.random.default_rng(variant)
    parts = [mesh_part("pot", frustum(0.72 * R, R, ph), (0, 0, ph / 2), pot),
             mesh_part("rim", frustum(R + 0.012, R + 0.012, 0.04), (0, 0, ph - 0.02), pot),
             Part("soil", "cylinder", (R - 0.015, 0.005), (0, 0, ph - 0.02), IDENTITY, SOIL)]
    crown = max(height - 0.3, ph + 0.2)
    parts.append(rod("stem", (0, 0, ph - 0.03), (0, 0, crown), 0.014, WALNUT))
    spread, reach = 1.3 * R, 0.0
    for k in range(10):
        a = 2 * math.pi * (k / 9 + 0.08 * rng.random())
        rad = spread * (0.45 + 0.35 * rng.random()) if k else 0.0
        size = spread * (0.42 + 0.2 * rng.random())
        z = crown + 0.15 if k == 0 else crown + (rng.random() - 0.55) * min(0.5, crown - ph)
        sz = (size, size * (0.75 + 0.3 * rng.random()), size * (0.7 + 0.3 * rng.random()))
        c = (rad * math.cos(a), rad * math.sin(a), min(z, height - sz[2]))
        parts.append(Part(f"leaf{k}", "ellipsoid", sz, c, yaw_quat(a), LEAF[k % len(LEAF)]))
        reach = max(reach, math.hypot(c[0], c[1]) + max(sz[0], sz[1]))
    return Design("plant", tuple(parts), _ngon(max(R + 0.012, reach), 12))


def lamp(height: float = 1.6, shade: RGBA = CREAM) -> Design:
    """Floor lamp: base disc, pole, shade. No anchors."""
    parts = [mesh_part("base", frustum(0.16, 0.14, 0.03, 32), (0, 0, 0.015), GRAPHITE, "satin"),
             rod("pole", (0, 0, 0.03), (0, 0, height - 0.15), 0.012, STEEL, "metal"),
             mesh_part("shade", frustum(0.22, 0.15, 0.3, 32), (0, 0, height - 0.15), shade)]
    return Design("lamp", tuple(parts), _ngon(0.22, 12))


# ---------------------------------------------------------------- shop
def shop_shelf(width: float = 1.2, depth: float = 0.45, height: float = 1.8, levels: int = 4, double_sided: bool = False,
               color: RGBA = WHITE, board: RGBA = (0.85, 0.86, 0.88, 1.0)) -> Design:
    """Shop gondola, width along y: a back panel with ``levels`` shelves in front (+x), or on both
    sides (``double_sided``, panel in the middle). Shelves step back as they rise; a place
    surface per shelf (up to 1.5 m), with its clearance."""
    _check(2 <= levels <= 5, "shop_shelf: levels must be in 2..5")
    hy, H = width / 2, height
    gap = (1.5 - 0.12) / (levels - 1)

    def side(sgn: int, x_back: float, tag: str) -> tuple[list[Part], list[Surface]]:
        parts, surfaces = [], []
        xf = x_back + depth  # front edge of this side, sgn = +1 for +x
        for k in range(levels):
            z = 0.12 + k * gap
            d_k = depth - 0.04 - 0.03 * k
            x0, x1 = sorted((sgn * (x_back + 0.0), sgn * (x_back + d_k)))
            if k == 0:
                parts.append(_bx(f"{tag}base", *sorted((sgn * x_back, sgn * (xf - 0.02))), -hy, hy, 0.0, 0.12, GRAPHITE))
            else:
                parts.append(_bx(f"{tag}shelf{k}", x0, x1, -hy + 0.02, hy - 0.02, z - 0.025, z, board, "satin"))
                xr0, xr1 = sorted((sgn * (x_back + d_k), sgn * (x_back + d_k + 0.012)))
                parts.append(_bx(f"{tag}rail{k}", xr0, xr1, -hy + 0.02, hy - 0.02, z - 0.03, z + 0.02,
                                 (0.85, 0.25, 0.2, 1.0)))
            clear = (gap - 0.025) if k < levels - 1 else H - z
            cx = sgn * (x_back + (d_k if k else depth - 0.02) / 2)
            half_x = (d_k if k else depth - 0.02) / 2 - 0.025
            surfaces.append(Surface((cx, 0.0, z), (half_x, hy - 0.045), clear))
        return parts, surfaces

    t = 0.02
    if double_sided:
        parts = [_bx("panel", -t, t, -hy, hy, 0.0, H, color), _bx("upright0", -t, t, hy - 0.03, hy, 0.0, H, GRAPHITE),
                 _bx("upright1", -t, t, -hy, -hy + 0.03, 0.0, H, GRAPHITE)]
        pa, sa = side(1, t, "a_")
        pb, sb = side(-1, t, "b_")
        extent = _rect(-t - depth, t + depth, -hy, hy)
        return Design("shop_shelf", tuple(parts + pa + pb), extent, tuple(sa + sb))
    hx = (depth + 2 * t) / 2
    parts = [_bx("panel", -hx, -hx + 2 * t, -hy, hy, 0.0, H, color),
             _bx("upright0", -hx, -hx + 2 * t, hy - 0.03, hy, 0.0, H, GRAPHITE),
             _bx("upright1", -hx, -hx + 2 * t, -hy, -hy + 0.03, 0.0, H, GRAPHITE)]
    pa, sa = side(1, -hx + 2 * t, "")
    return Design("shop_shelf", tuple(parts + pa), _rect(-hx, hx, -hy, hy), tuple(sa))


def display_rack(length: float = 1.2, depth: float = 1.0, low: float = 0.45, high: float = 0.75,
                 color: RGBA = WHITE, top: RGBA = BIRCH) -> Design:
    """Stepped shop display, length along y: a high middle tier between two low tiers (+x, -x);
    a place surface per tier (0: +x low, 1: middle, 2: -x low)."""
    hy, q = length / 2, depth / 4
    parts, surfaces = [], []
    for i, (x0, x1, h) in enumerate(((q, 2 * q, low), (-q, q, high), (-2 * q, -q, low))):
        parts.append(_bx(f"tier{i}", x0 + 0.01, x1 - 0.01, -hy + 0.01, hy - 0.01, 0.0, h - 0.025, color))
        parts.append(_slab(f"top{i}", x0, x1, -hy, hy, h - 0.025, h, top, 0.01, finish="satin"))
        surfaces.append(Surface(((x0 + x1) / 2, 0.0, h), ((x1 - x0) / 2 - 0.03, hy - 0.04)))
    return Design("display_rack", tuple(parts), _rect(-2 * q, 2 * q, -hy, hy), tuple(surfaces))


def checkout_counter(length: float = 1.6, depth: float = 0.6, height: float = 0.92, color: RGBA = (0.2, 0.3, 0.42, 1.0),
                     top: RGBA = STONE) -> Design:
    """Checkout counter, length along y, customer side +x: body, top, a till with screen at +y;
    one place surface (the top left of the till)."""
    hx, hy, h = depth / 2, length / 2, height
    parts = [_bx("plinth", -hx + 0.03, hx - 0.03, -hy + 0.03, hy - 0.03, 0.0, 0.08, GRAPHITE),
             _bx("body", -hx + 0.01, hx - 0.01, -hy, hy, 0.08, h - 0.04, color),
             _slab("top", -hx, hx, -hy, hy, h - 0.04, h, top, 0.01, finish="satin"),
             _bx("stripe", hx - 0.012, hx - 0.005, -hy + 0.05, hy - 0.05, 0.5, 0.6, (0.95, 0.75, 0.2, 1.0))]
    yt = hy - 0.22
    parts += [_bx("till", -0.2, 0.1, yt - 0.16, yt + 0.16, h, h + 0.09, GRAPHITE, "satin"),
              _bx("till_neck", -0.14, -0.1, yt - 0.03, yt + 0.03, h + 0.09, h + 0.22, BLACK),
              box("screen", (-0.11, yt, h + 0.3), (0.012, 0.15, 0.1), BLACK, "gloss", quat=axis_quat((0, 1, 0), -0.3))]
    y1 = yt - 0.2
    surf = Surface((0.0, (-hy + y1) / 2, h), (hx - 0.05, (y1 + hy) / 2 - 0.04))
    return Design("checkout_counter", tuple(parts), _rect(-hx, hx, -hy, hy), (surf,))


#: furniture kind -> recipe
KINDS = {f.__name__: f for f in (
    sofa, armchair, bed, chair, office_chair, stool, bar_stool, dining_table, coffee_table, side_table, nightstand,
    desk, bookshelf, wardrobe, cabinet, kitchen_counter, kitchen_island, fridge, tv_stand, plant, lamp, shop_shelf,
    display_rack, checkout_counter)}


@functools.lru_cache(maxsize=512)
def _design(kind: str, params: tuple) -> Design:
    try:
        return KINDS[kind](**dict(params))
    except TypeError as exc:
        raise ValueError(f"{kind}: {exc}") from exc


def design(kind: str, **params) -> Design:
    """The :class:`Design` of ``kind`` with size parameters ``params`` (cached; do not mutate)."""
    if kind not in KINDS:
        raise ValueError(f"unknown furniture kind {kind!r}; known: {', '.join(sorted(KINDS))}")
    return _design(kind, tuple(sorted(params.items())))
