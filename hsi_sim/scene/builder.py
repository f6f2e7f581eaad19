"""``SceneBuilder``: compose a furnished room in the scene format (docs/scene-format.md).

The room is centred on the origin: walkable floor x in [-sx/2, sx/2], y in [-sy/2, sy/2]
(``hsi:bounds``, the inner faces of the walls), walls ``wall_height`` high outside it. Furniture
and objects are recorded as they are added and checked at once (a ``ValueError`` when a
footprint leaves the room or overlaps another, or an object does not fit on its surface);
:meth:`SceneBuilder.spec` composes the ``MjSpec`` and :meth:`SceneBuilder.save` writes one
self-contained MJCF file (inline meshes, builtin textures).

Walkability: the floor is rasterised on a :data:`GRID` m grid; a cell is free when a body of
radius :data:`BODY_RADIUS` centred there touches no footprint or wall (footprints dilated by
the radius, via a Euclidean distance transform), and free cells are grouped into 4-connected
components (``scipy.ndimage.label``). An anchor is reachable when a cell of the largest
component lies within :data:`REACH` of it (of its rectangle for ``place``): one can walk
there and then sit, lie down, reach or put down.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from scipy import ndimage

from hsi_sim.scene import format as fmt
from hsi_sim.scene import furniture as fur
from hsi_sim.scene import objects as obj
from hsi_sim.scene.geometry import Vec3, add_finishes

BODY_RADIUS = 0.3  # m, clearance radius of a walking body
GRID = 0.05  # m, cell size of the walkable grid
#: m, largest distance from a free standing cell to an anchor (to a place rectangle)
REACH = {"sit": 0.9, "lie": 1.3, "place": 0.75, "grasp": 0.9}
TOUCH = 1e-6  # m, footprints may touch each other and the walls

_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")

#: room type -> (floor checker colours, tile size m, wall rgba)
STYLES: dict[str, tuple[tuple[tuple[float, ...], tuple[float, ...]], float, tuple[float, ...]]] = {
    "bedroom": (((0.7, 0.62, 0.53), (0.66, 0.58, 0.49)), 0.5, (0.86, 0.84, 0.8, 1.0)),
    "living_room": (((0.62, 0.53, 0.44), (0.58, 0.49, 0.41)), 0.6, (0.88, 0.85, 0.78, 1.0)),
    "office": (((0.56, 0.58, 0.6), (0.52, 0.54, 0.57)), 0.5, (0.85, 0.87, 0.88, 1.0)),
    "kitchen": (((0.78, 0.78, 0.76), (0.62, 0.64, 0.66)), 0.4, (0.9, 0.88, 0.84, 1.0)),
    "dining_room": (((0.55, 0.46, 0.38), (0.51, 0.43, 0.35)), 0.6, (0.84, 0.8, 0.74, 1.0)),
    "shop": (((0.74, 0.74, 0.72), (0.68, 0.68, 0.66)), 0.6, (0.92, 0.92, 0.9, 1.0)),
}


# ---------------------------------------------------------------- 2-D convex polygons
def polygons_overlap(a: np.ndarray, b: np.ndarray, tol: float = TOUCH) -> bool:
    """True when convex polygons ``a`` and ``b`` (K, 2) overlap by more than ``tol`` (separating axes)."""
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        pa, pb = a @ normals.T, b @ normals.T
        if ((pa.max(axis=0) <= pb.min(axis=0) + tol) | (pb.max(axis=0) <= pa.min(axis=0) + tol)).any():
            return False
    return True


def segment_crossing(p: np.ndarray, q: np.ndarray, poly: np.ndarray) -> float:
    """Length (m) of the part of segment p–q inside the convex counter-clockwise polygon (Cyrus–Beck)."""
    t0, t1 = 0.0, 1.0
    d = q - p
    for a, b in zip(poly, np.roll(poly, -1, axis=0)):
        n = np.array([b[1] - a[1], a[0] - b[0]])  # outward normal of a ccw edge
        num, den = float(n @ (a - p)), float(n @ d)
        if abs(den) < 1e-12:
            if num < 0:
                return 0.0
            continue
        t = num / den
        if den > 0:
            t1 = min(t1, t)
        else:
            t0 = max(t0, t)
        if t0 >= t1:
            return 0.0
    return (t1 - t0) * float(np.linalg.norm(d))


def _rect(center: np.ndarray, half: tuple[float, float], yaw: float) -> np.ndarray:
    local = np.array([[half[0], half[1]], [-half[0], half[1]], [-half[0], -half[1]], [half[0], -half[1]]])
    return fur.to_world(local, float(center[0]), float(center[1]), yaw)


def _fill_polygon(mask: np.ndarray, poly: np.ndarray, x0: float, y0: float, res: float) -> None:
    """Set the cells of ``mask`` (ix, iy; cell centres x0 + (i + 0.5) res) inside a ccw convex polygon."""
    lo = np.floor((poly.min(axis=0) - (x0, y0)) / res).astype(int).clip(0, mask.shape)
    hi = np.ceil((poly.max(axis=0) - (x0, y0)) / res).astype(int).clip(0, mask.shape)
    if (hi <= lo).any():
        return
    xs = x0 + (np.arange(lo[0], hi[0]) + 0.5) * res
    ys = y0 + (np.arange(lo[1], hi[1]) + 0.5) * res
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    inside = np.ones_like(X, bool)
    for a, b in zip(poly, np.roll(poly, -1, axis=0)):
        inside &= (b[0] - a[0]) * (Y - a[1]) - (b[1] - a[1]) * (X - a[0]) >= 0
    mask[lo[0]:hi[0], lo[1]:hi[1]] |= inside


# ---------------------------------------------------------------- placed objects and anchors
@dataclass(frozen=True, eq=False)
class PlacedObject:
    """A dynamic object: its design, base centre (world, m), world yaw, and what it rests on."""

    name: str
    design: obj.ObjectDesign
    pos: Vec3
    yaw: float
    on: str
    surface: str | None  # the place site it stands on, None on the floor

    @property
    def footprint(self) -> np.ndarray:
        return _rect(np.array(self.pos[:2]), self.design.half, self.yaw)

    @property
    def grasp(self) -> np.ndarray:
        g = fur.to_world(np.array(self.design.grasp[:2]), self.pos[0], self.pos[1], self.yaw)
        return np.array([g[0], g[1], self.pos[2] + self.design.grasp[2]])


@dataclass(frozen=True, eq=False)
class AnchorInfo:
    """An anchor site: name, kind, world position, world yaw of its x axis, its body and what
    it stands on (the body, or for an object its support furniture), and for ``place`` the
    surface rectangle (half extents)."""

    site: str
    kind: str
    pos: np.ndarray
    yaw: float
    body: str
    base: str
    half: tuple[float, float] | None = None


@dataclass
class Walkable:
    """The walkable grid: ``free`` (nx, ny) cells where a body fits, ``main`` cells of the
    largest free component; cell (i, j) has centre (x0 + (i + ½) res, y0 + (j + ½) res)."""

    free: np.ndarray
    main: np.ndarray
    x0: float
    y0: float
    res: float

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        nx, ny = self.free.shape
        return self.x0 + (np.arange(nx) + 0.5) * self.res, self.y0 + (np.arange(ny) + 0.5) * self.res


class SceneBuilder:
    """A room of ``room_type`` (``format.ROOM_TYPES``), ``size`` = (sx, sy) m, centred on the origin."""

    def __init__(self, name: str, room_type: str, size: tuple[float, float] = (5.0, 4.0), wall_height: float = 2.6) -> None:
        if room_type not in fmt.ROOM_TYPES:
            raise ValueError(f"unknown room type {room_type!r}; known: {', '.join(fmt.ROOM_TYPES)}")
        if not (2.0 <= size[0] <= 20.0 and 2.0 <= size[1] <= 20.0) or not 2.0 <= wall_height <= 5.0:
            raise ValueError(f"room size {size} m / wall height {wall_height} m out of range ([2, 20] m, [2, 5] m)")
        self.name, self.room_type = name, room_type
        self.size = (float(size[0]), float(size[1]))
        self.wall_height = float(wall_height)
        self.furniture: dict[str, fur.Furniture] = {}
        self.objects: dict[str, PlacedObject] = {}

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of the walkable floor: the inner faces of the walls."""
        sx, sy = self.size
        return -sx / 2, -sy / 2, sx / 2, sy / 2

    # ------------------------------------------------------------ composing
    def _check_name(self, name: str) -> None:
        if not _NAME.match(name):
            raise ValueError(f"body name {name!r}: use letters, digits and '_' (starting with a letter)")
        if name in self.furniture or name in self.objects:
            raise ValueError(f"body name {name!r} is used twice in scene {self.name!r}")

    def contains(self, poly: np.ndarray) -> bool:
        """True when the floor polygon (K, 2) lies inside the room bounds."""
        x0, y0, x1, y1 = self.bounds
        return bool((poly[:, 0] >= x0 - TOUCH).all() and (poly[:, 0] <= x1 + TOUCH).all()
                    and (poly[:, 1] >= y0 - TOUCH).all() and (poly[:, 1] <= y1 + TOUCH).all())

    def add_furniture(self, kind: str, name: str, x: float, y: float, yaw: float = 0.0, **params) -> fur.Furniture:
        """Place furniture ``kind`` (``furniture.KINDS``) as body ``name`` at (x, y) m, turned by ``yaw`` rad.

        ValueError when its footprint leaves the room or overlaps furniture or an object on the floor."""
        self._check_name(name)
        f = fur.Furniture(name, fur.design(kind, **params), float(x), float(y), float(yaw))
        poly = f.footprint
        if not self.contains(poly):
            raise ValueError(f"{name} ({kind}) at ({x:.2f}, {y:.2f}) leaves the room {self.bounds}")
        for other in list(self.furniture.values()) + [o for o in self.objects.values() if o.surface is None]:
            if polygons_overlap(poly, other.footprint):
                raise ValueError(f"{name} ({kind}) overlaps {other.name}")
        self.furniture[name] = f
        return f

    def wall_pose(self, kind: str, wall: str, offset: float = 0.0, gap: float = 0.02, **params) -> tuple[float, float, float]:
        """(x, y, yaw) that puts ``kind``'s back (its -x side) ``gap`` m from ``wall`` (``"x-"``,
        ``"x+"``, ``"y-"``, ``"y+"``), facing into the room, its centre ``offset`` m along the wall
        from the wall's middle (along +y for x walls, +x for y walls)."""
        x0, y0, x1, y1 = self.bounds
        back = fur.design(kind, **params).extent[0]
        poses = {"x-": (x0 + gap - back, offset, 0.0), "x+": (x1 - gap + back, offset, math.pi),
                 "y-": (offset, y0 + gap - back, math.pi / 2), "y+": (offset, y1 - gap + back, -math.pi / 2)}
        if wall not in poses:
            raise ValueError(f"wall {wall!r}: use one of x-, x+, y-, y+")
        return poses[wall]

    def remove(self, name: str) -> None:
        """Remove furniture (with nothing on it) or an object."""
        if name in self.objects:
            del self.objects[name]
        elif name in self.furniture:
            if any(o.on == name for o in self.objects.values()):
                raise ValueError(f"{name} carries objects; remove them first")
            del self.furniture[name]
        else:
            raise KeyError(name)

    def add_object(self, category: str, name: str, on: str = "floor", slot: int | tuple[float, float] = 0,
                   yaw: float = 0.0, surface: int = 0, **params) -> PlacedObject:
        """Rest a dynamic object of ``category`` (``objects.CATEGORIES``) on a support surface.

        ``on`` is a furniture name: ``slot`` = the index of its place surface (object at the
        surface centre) or a (u, v) offset in m from the centre of surface ``surface`` in the
        furniture's frame; ``yaw`` is relative to the furniture. ``on="floor"``: ``slot`` = world
        (x, y), ``yaw`` world. The base is put :data:`objects.REST_GAP` above the surface.
        ValueError when the object does not fit (surface rectangle, clearance, other objects)."""
        self._check_name(name)
        d = obj.design(category, **params)
        if on == "floor":
            if isinstance(slot, (int, np.integer)):
                raise ValueError(f"{name}: on the floor, slot must be world (x, y) in m")
            pos = (float(slot[0]), float(slot[1]), obj.REST_GAP)
            p = PlacedObject(name, d, pos, float(yaw), "floor", None)
            if not self.contains(p.footprint):
                raise ValueError(f"{name} ({category}) at {slot} leaves the room")
            blockers = list(self.furniture.values()) + [o for o in self.objects.values() if o.surface is None]
        else:
            if on not in self.furniture:
                raise ValueError(f"{name}: no furniture named {on!r} to put it on")
            f = self.furniture[on]
            if isinstance(slot, (int, np.integer)):
                index, uv = int(slot), (0.0, 0.0)
            else:
                index, uv = surface, (float(slot[0]), float(slot[1]))
            surfaces = f.surfaces
            if not 0 <= index < len(surfaces):
                raise ValueError(f"{name}: {on} ({f.kind}) has {len(surfaces)} place surfaces, not index {index}")
            s = surfaces[index]
            local = f.design.surfaces[index]
            corners = _rect(np.array(uv), d.half, float(yaw))
            if (np.abs(corners) > np.array(local.half) + TOUCH).any():
                raise ValueError(f"{name} ({category}) at {uv} does not fit on {s.site} (half extents {local.half})")
            if d.height > local.clearance - 0.01:
                raise ValueError(f"{name} ({category}) is {d.height:.2f} m tall; {s.site} has {local.clearance:.2f} m above")
            cxy = fur.to_world(np.array(local.center[:2]) + uv, f.x, f.y, f.yaw)
            pos = (float(cxy[0]), float(cxy[1]), s.center[2] + obj.REST_GAP)
            p = PlacedObject(name, d, pos, f.yaw + float(yaw), on, s.site)
            blockers = [o for o in self.objects.values() if o.surface == s.site]
        for other in blockers:
            if polygons_overlap(p.footprint, other.footprint):
                raise ValueError(f"{name} ({category}) overlaps {other.name}")
        self.objects[name] = p
        return p

    # ------------------------------------------------------------ semantics
    def anchors(self) -> list[AnchorInfo]:
        """All anchors: sit, lie and place of the furniture, grasp of the objects."""
        out = []
        for f in self.furniture.values():
            halves = {s.site: s.half for s in f.surfaces}
            for site, kind, pos, yaw in f.anchor_sites():
                out.append(AnchorInfo(site, kind, pos, yaw, f.name, f.name, halves.get(site)))
        for o in self.objects.values():
            out.append(AnchorInfo(f"{o.name}:grasp", "grasp", o.grasp, o.yaw, o.name, o.on))
        return out

    def walkable(self, res: float = GRID) -> Walkable:
        """The walkable grid (see the module docstring)."""
        x0, y0, x1, y1 = self.bounds
        nx, ny = int(round((x1 - x0) / res)), int(round((y1 - y0) / res))
        occupied = np.zeros((nx, ny), bool)
        for poly in [f.footprint for f in self.furniture.values()] + \
                    [o.footprint for o in self.objects.values() if o.surface is None]:
            _fill_polygon(occupied, poly, x0, y0, res)
        padded = np.pad(occupied, 1, constant_values=True)
        clearance = ndimage.distance_transform_edt(~padded)[1:-1, 1:-1] * res
        free = clearance >= BODY_RADIUS + res / 2 - 1e-9
        labels, n = ndimage.label(free)
        main = np.zeros_like(free)
        if n:
            sizes = ndimage.sum(free, labels, index=np.arange(1, n + 1))
            main = labels == 1 + int(np.argmax(sizes))
        return Walkable(free, main, x0, y0, res)

    def unreachable(self, walk: Walkable | None = None) -> list[str]:
        """Sites of anchors that no cell of the main walkable component reaches (see :data:`REACH`)."""
        walk = walk or self.walkable()
        xs, ys = walk.centres()
        X, Y = np.meshgrid(xs, ys, indexing="ij")
        cx, cy = X[walk.main], Y[walk.main]
        bad = []
        for a in self.anchors():
            dx, dy = cx - a.pos[0], cy - a.pos[1]
            if a.half is not None:  # distance to the rotated rectangle
                c, s = math.cos(a.yaw), math.sin(a.yaw)
                u, v = c * dx + s * dy, -s * dx + c * dy
                dx, dy = np.maximum(np.abs(u) - a.half[0], 0.0), np.maximum(np.abs(v) - a.half[1], 0.0)
            if not (dx * dx + dy * dy <= REACH[a.kind] ** 2).any():
                bad.append(a.site)
        return bad

    def blocked_pairs(self, min_crossing: float = 0.1, limit: int | None = None) -> list[tuple[str, str]]:
        """Anchor pairs whose straight floor path crosses at least ``min_crossing`` m of the footprint
        of furniture neither of them belongs to or stands on (the first ``limit`` found, or all)."""
        anchors = self.anchors()
        polys = {n: f.footprint for n, f in self.furniture.items()}
        out = []
        for i, a in enumerate(anchors):
            for b in anchors[i + 1:]:
                if a.base == b.base:
                    continue
                p, q = a.pos[:2], b.pos[:2]
                if any(segment_crossing(p, q, poly) >= min_crossing for n, poly in polys.items() if n not in (a.base, b.base)):
                    out.append((a.site, b.site))
                    if limit is not None and len(out) >= limit:
                        return out
        return out

    # ------------------------------------------------------------ output
    def spec(self) -> mujoco.MjSpec:
        """The composed ``MjSpec``: options, visuals, floor, walls, lights, custom data, bodies."""
        spec = mujoco.MjSpec()
        spec.modelname = self.name
        spec.compiler.degree = False
        spec.option.timestep = 0.002
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        spec.option.impratio = 10.0
        spec.visual.headlight.ambient = [0.2, 0.2, 0.2]
        spec.visual.headlight.diffuse = [0.25, 0.25, 0.25]
        spec.visual.headlight.specular = [0.05, 0.05, 0.05]
        spec.visual.quality.shadowsize = 4096
        spec.visual.global_.offwidth, spec.visual.global_.offheight = 1280, 960
        add_finishes(spec)
        (rgb1, rgb2), tile, wall_rgba = STYLES[self.room_type]
        spec.add_texture(name="floor", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                         rgb1=list(rgb1), rgb2=list(rgb2), width=512, height=512)
        spec.add_material(name="floor", textures=["", "floor"], texrepeat=[1 / tile, 1 / tile], texuniform=True,
                          specular=0.1, shininess=0.2, reflectance=0.03)
        spec.add_material(name="wall", specular=0.05, shininess=0.1, emission=0.3)
        sx, sy = self.size
        h, t = self.wall_height, 0.1
        wb = spec.worldbody
        static = dict(group=fmt.STATIC_GROUP, contype=fmt.STATIC_COLLISION[0], conaffinity=fmt.STATIC_COLLISION[1])
        wb.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[sx / 2 + t, sy / 2 + t, 0.05],
                    material="floor", **static)
        for name, c, half in (("wall_x-", (-sx / 2 - t / 2, 0, h / 2), (t / 2, sy / 2 + t, h / 2)),
                              ("wall_x+", (sx / 2 + t / 2, 0, h / 2), (t / 2, sy / 2 + t, h / 2)),
                              ("wall_y-", (0, -sy / 2 - t / 2, h / 2), (sx / 2, t / 2, h / 2)),
                              ("wall_y+", (0, sy / 2 + t / 2, h / 2), (sx / 2, t / 2, h / 2))):
            wb.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=list(c), size=list(half), rgba=list(wall_rgba),
                        material="wall", **static)
        wb.add_light(name="sun", type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, pos=[0, 0, h + 2.0], dir=[0.12, 0.2, -1.0],
                     castshadow=True, diffuse=[0.5, 0.5, 0.48], specular=[0.1, 0.1, 0.1], ambient=[0.1, 0.1, 0.1])
        wb.add_light(name="ceiling", type=mujoco.mjtLightType.mjLIGHT_POINT, pos=[0, 0, h - 0.1], castshadow=False,
                     diffuse=[0.2, 0.2, 0.2], attenuation=[1.0, 0.0, 0.0])
        spec.add_text(name=fmt.ROOM_TYPE_TEXT, data=self.room_type)
        spec.add_numeric(name=fmt.BOUNDS_NUMERIC, data=list(self.bounds), size=4)
        for f in self.furniture.values():
            fur.add_furniture(spec, f)
        for o in self.objects.values():
            obj.add_object(spec, o.name, o.design, o.pos, o.yaw)
        return spec

    def xml(self) -> str:
        """The scene as one self-contained MJCF string."""
        return self.spec().to_xml()

    def save(self, path: str | Path) -> Path:
        """Write the scene's MJCF to ``path`` (folders created); returns the path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(self.xml())
        return path

    def object_names(self) -> list[str]:
        return list(self.objects)
