"""Load a scene (docs/scene-format.md), attach the humanoid and build the semantic index.

``load_scene(name_or_path)`` accepts a library name (``scenes_mjcf/manifest.json``), a path to
an MJCF file, or an ``MjSpec``. The result bundles the compiled model (scene + humanoid +
inactive hand-object welds), the humanoid and the index of objects, categories and anchors.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from hsi_sim.errors import UserError
from hsi_sim.humanoid.mjcf import attach_humanoid
from hsi_sim.humanoid.model import Humanoid
from hsi_sim.humanoid.placement import scene_qpos_index
from hsi_sim.humanoid.shape import BodyShape
from hsi_sim.paths import scenes_dir
from hsi_sim.scene import format as fmt
from hsi_sim.scene.navigation import WalkableMap
from hsi_sim.scene.occupancy import OccupancyGrid, geom_world_aabb, scene_grid


@dataclass(frozen=True)
class Anchor:
    """An interaction anchor: ``kind`` in sit/lie/grasp/place, world pose at load time.

    ``facing``: yaw (rad) of the site's x axis; ``size``: the site's half extents (m)."""

    name: str
    body: str
    kind: str
    pos: np.ndarray
    facing: float
    size: np.ndarray
    site_id: int


@dataclass
class SceneObject:
    """An interactable body: static furniture or a dynamic (free-joint) object."""

    name: str
    category: str
    body_id: int
    dynamic: bool
    anchors: list[Anchor] = field(default_factory=list)
    aabb: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))  # (min, max) corners, m

    def anchor(self, kind: str) -> Anchor:
        for a in self.anchors:
            if a.kind == kind:
                return a
        raise UserError(f"{self.name} has no {kind!r} anchor; it has: {', '.join(a.name for a in self.anchors) or 'none'}")


@dataclass
class SemanticIndex:
    room_type: str
    bounds: np.ndarray  # (xmin, ymin, xmax, ymax), m
    objects: dict[str, SceneObject]
    categories: dict[str, list[str]]

    @property
    def anchors(self) -> list[Anchor]:
        return [a for o in self.objects.values() for a in o.anchors]

    @property
    def dynamic_objects(self) -> list[SceneObject]:
        return [o for o in self.objects.values() if o.dynamic]

    def inside(self, xy: np.ndarray, margin: float = 0.0) -> bool:
        x0, y0, x1, y1 = self.bounds
        return bool(x0 + margin <= xy[0] <= x1 - margin and y0 + margin <= xy[1] <= y1 - margin)


@dataclass
class Scene:
    """A compiled scene with the humanoid attached under :data:`format.HUMANOID_PREFIX`."""

    name: str
    path: Path | None
    spec: mujoco.MjSpec
    model: mujoco.MjModel
    humanoid: Humanoid
    index: SemanticIndex
    qpos_index: np.ndarray  # humanoid qpos entries inside the scene's qpos
    welds: dict[tuple[str, str], int]  # (hand, object) -> equality id (inactive at load)
    _grids: dict = field(default_factory=dict, repr=False)
    _walkable: dict = field(default_factory=dict, repr=False)

    def grid(self, voxel: float = 0.02, height: float = 2.4, progress: bool = False) -> OccupancyGrid:
        """The static occupancy grid over the room bounds (built once, cached on disk)."""
        key = (voxel, height)
        if key not in self._grids:
            self._grids[key] = scene_grid(self.model, self.make_data(), self.index.bounds, voxel, height, progress=progress)
        return self._grids[key]

    def walkable(self, clearance: float = 0.25) -> WalkableMap:
        """The walkable map of :meth:`grid` for a body of ``clearance`` m radius."""
        if clearance not in self._walkable:
            self._walkable[clearance] = WalkableMap.from_grid(self.grid(), clearance=clearance)
        return self._walkable[clearance]

    def make_data(self) -> mujoco.MjData:
        """MjData at the initial state (objects where the file puts them, humanoid at rest)."""
        data = mujoco.MjData(self.model)
        data.qpos[self.qpos_index] = self.humanoid.rest_qpos()
        mujoco.mj_forward(self.model, data)
        return data

    def object_qpos_index(self, names) -> np.ndarray:
        """Scene qpos addresses (K, 7) of the free joints of dynamic objects ``names``."""
        out = np.empty((len(names), 7), dtype=np.int64)
        for k, name in enumerate(names):
            obj = self.object(name)
            if not obj.dynamic:
                movable = ", ".join(o.name for o in self.index.dynamic_objects) or "none"
                raise UserError(f"object {name!r} in {self.name} is static furniture, not a free-joint object; "
                                f"dynamic objects: {movable}")
            adr = int(self.model.jnt_qposadr[self.model.body_jntadr[obj.body_id]])
            out[k] = np.arange(adr, adr + 7)
        return out

    def grasp(self, data: mujoco.MjData, hand: str, obj: str) -> None:
        """Weld ``obj`` to ``hand`` (a name in format.HANDS) at their current relative pose; while
        held it does not collide with the humanoid (format.GRASPED_COLLISION)."""
        eq = self._weld(hand, obj)
        m = self.model
        h, o = m.body(fmt.HUMANOID_PREFIX + hand).id, m.body(obj).id
        rot_h = data.xmat[h].reshape(3, 3)
        rel_pos = rot_h.T @ (data.xpos[o] - data.xpos[h])  # the object's pose in the hand frame
        rel_quat = np.empty(4)
        mujoco.mju_mat2Quat(rel_quat, (rot_h.T @ data.xmat[o].reshape(3, 3)).ravel())
        m.eq_data[eq, :3] = 0.0  # anchor at the object's origin (body2)
        m.eq_data[eq, 3:6] = rel_pos
        m.eq_data[eq, 6:10] = rel_quat
        m.eq_data[eq, 10] = 1.0
        data.eq_active[eq] = 1
        self._set_collision(obj, fmt.GRASPED_COLLISION)

    def release(self, data: mujoco.MjData, hand: str, obj: str) -> None:
        """Switch the weld off: the object is left to physics (and collides with the body again)."""
        data.eq_active[self._weld(hand, obj)] = 0
        self._set_collision(obj, fmt.OBJECT_COLLISION)

    def _set_collision(self, obj: str, bits: tuple[int, int]) -> None:
        m = self.model
        b = m.body(obj).id
        geoms = np.flatnonzero(m.geom_bodyid == b)
        geoms = geoms[(m.geom_contype[geoms] | m.geom_conaffinity[geoms]) != 0]
        m.geom_contype[geoms], m.geom_conaffinity[geoms] = bits

    def _weld(self, hand: str, obj: str) -> int:
        try:
            return self.welds[(hand, obj)]
        except KeyError:
            movable = ", ".join(o.name for o in self.index.dynamic_objects) or "none"
            raise UserError(f"cannot grasp {obj!r} with {hand!r}; hands: {', '.join(fmt.HANDS)}; "
                            f"dynamic objects: {movable}") from None

    def object(self, name: str) -> SceneObject:
        try:
            return self.index.objects[name]
        except KeyError:
            raise UserError(f"no object {name!r} in {self.name}; objects: {', '.join(self.index.objects)}") from None

    def grasp_site(self, name: str) -> np.ndarray:
        """Object ``name``'s grasp site in its body frame (3,) m (its origin when it has none)."""
        obj, m = self.object(name), self.model
        site = next((a.site_id for a in obj.anchors if a.kind == "grasp"), None)
        return m.site_pos[site].copy() if site is not None and m.site_bodyid[site] == obj.body_id else np.zeros(3)


# -- finding and reading files -----------------------------------------------------------------
def library_manifest() -> list[dict]:
    """Entries of ``scenes_mjcf/manifest.json`` (empty when there is no library)."""
    path = scenes_dir() / "manifest.json"
    if not path.is_file():
        return []
    entries = json.loads(path.read_text())
    for e in entries:
        e["path"] = str((path.parent / e["path"]).resolve())
    return entries


def resolve_scene(name_or_path: str | os.PathLike) -> Path:
    """Path of a library scene name or an MJCF file; UserError listing known names otherwise."""
    p = Path(name_or_path)
    if p.suffix.lower() == ".xml" or p.exists():
        if not p.is_file():
            raise UserError(f"scene file {p} not found")
        return p
    entries = library_manifest()
    for e in entries:
        if e["name"] == str(name_or_path):
            return Path(e["path"])
    known = ", ".join(e["name"] for e in entries) or "none (scenes_mjcf/manifest.json is missing)"
    raise UserError(f"unknown scene {name_or_path!r}; known scenes: {known}")


def _read_spec(path: Path) -> mujoco.MjSpec:
    try:
        spec = mujoco.MjSpec.from_file(str(path))
        spec.compile()
    except ValueError as exc:  # MuJoCo's parser and compiler errors
        msg = " ".join(str(exc).split())
        raise UserError(f"malformed MJCF {path}: {msg}") from exc
    return spec


# -- the index ---------------------------------------------------------------------------------
def _texts(model: mujoco.MjModel) -> dict[str, str]:
    out = {}
    for i in range(model.ntext):
        name = bytes(model.names[model.name_textadr[i]:]).split(b"\0", 1)[0].decode()
        out[name] = bytes(model.text_data[model.text_adr[i]: model.text_adr[i] + model.text_size[i]]).rstrip(b"\0").decode()
    return out


def _bounds(model: mujoco.MjModel, data: mujoco.MjData, static_bodies: set[int]) -> np.ndarray:
    try:
        b = np.asarray(model.numeric(fmt.BOUNDS_NUMERIC).data, dtype=float)
        if b.shape == (4,) and b[0] < b[2] and b[1] < b[3]:
            return b
        raise UserError(f"{fmt.BOUNDS_NUMERIC} must be 'xmin ymin xmax ymax' with min < max, got {b.tolist()}")
    except KeyError:
        pass
    planes = np.flatnonzero(model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE)
    for g in planes:
        sx, sy = model.geom_size[g][:2]
        if sx > 0 and sy > 0:
            c = data.geom_xpos[g]
            return np.array([c[0] - sx, c[1] - sy, c[0] + sx, c[1] + sy])
    lo, hi = _geom_aabb(model, data, [g for g in range(model.ngeom) if model.geom_bodyid[g] in static_bodies])
    return np.array([lo[0], lo[1], hi[0], hi[1]])


def _geom_aabb(model: mujoco.MjModel, data: mujoco.MjData, geoms) -> tuple[np.ndarray, np.ndarray]:
    """World AABB of a set of geoms (planes left out)."""
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for g in geoms:
        if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE:
            a, b = geom_world_aabb(model, data, g)
            lo, hi = np.minimum(lo, a), np.maximum(hi, b)
    return lo, hi


def build_index(model: mujoco.MjModel, data: mujoco.MjData, prefix: str = fmt.HUMANOID_PREFIX,
                strict: bool = True) -> SemanticIndex:
    """Semantic index of a compiled scene (humanoid bodies, named with ``prefix``, excluded).
    ``strict``: an anchor outside the bounds is an error (else ``hsi-sim scenes check`` reports it)."""
    texts = _texts(model)
    objects: dict[str, SceneObject] = {}
    static_bodies = {0}
    for b in range(1, model.nbody):
        name = model.body(b).name
        if model.body_parentid[b] != 0 or name.startswith(prefix) or not name:
            continue
        jnt = model.body_jntadr[b]
        dynamic = model.body_jntnum[b] == 1 and model.jnt_type[jnt] == mujoco.mjtJoint.mjJNT_FREE
        if not dynamic:
            static_bodies.add(b)
        category = texts.get(fmt.CATEGORY_PREFIX + name, fmt.default_category(name))
        geoms = [g for g in range(model.ngeom) if _root_body(model, model.geom_bodyid[g]) == b]
        lo, hi = _geom_aabb(model, data, geoms)
        objects[name] = SceneObject(name, category, b, bool(dynamic), aabb=np.stack([lo, hi]))
    for s in range(model.nsite):
        parsed = fmt.parse_anchor(model.site(s).name)
        if parsed is None:
            continue
        body, kind = parsed
        owner = model.body(_root_body(model, model.site_bodyid[s])).name
        if owner not in objects or owner != body:
            continue
        xmat = data.site_xmat[s].reshape(3, 3)
        facing = float(np.arctan2(xmat[1, 0], xmat[0, 0]))
        objects[owner].anchors.append(Anchor(model.site(s).name, owner, kind, data.site_xpos[s].copy(), facing,
                                             model.site_size[s].copy(), s))
    categories: dict[str, list[str]] = {}
    for o in objects.values():
        categories.setdefault(o.category, []).append(o.name)
    index = SemanticIndex(texts.get(fmt.ROOM_TYPE_TEXT, "unknown"), _bounds(model, data, static_bodies), objects, categories)
    problems = anchors_outside(index)
    if strict and problems:
        raise UserError(problems[0])
    return index


def anchors_outside(index: SemanticIndex) -> list[str]:
    """One message per anchor outside the room bounds."""
    return [f"anchor {a.name} at ({a.pos[0]:.2f}, {a.pos[1]:.2f}) lies outside the room bounds "
            f"{np.round(index.bounds, 2).tolist()}; move it or fix {fmt.BOUNDS_NUMERIC}"
            for a in index.anchors if not index.inside(a.pos[:2])]


def floor_problem(model: mujoco.MjModel, data: mujoco.MjData, bounds: np.ndarray, name: str) -> str | None:
    """The message for a scene without a floor under most of its bounds, else None."""
    missing = float(floor_gaps(model, data, bounds).mean())
    if missing <= FLOOR_GAP_MAX:
        return None
    return (f"scene {name} has no floor under {100 * missing:.0f} % of its bounds {np.round(bounds, 2).tolist()}: "
            'nothing static at z = 0 to stand on; add <geom type="plane" size="0 0 0.05"/> to <worldbody> '
            "(the floor is z = 0)")


FLOOR_GAP_MAX = 0.2  # a scene may have holes (a stair well), not lack most of its floor
FLOOR_TOLERANCE_M = 0.05


def floor_gaps(model: mujoco.MjModel, data: mujoco.MjData, bounds: np.ndarray, n: int = 7) -> np.ndarray:
    """(n, n) bool over a grid of points inside ``bounds``: True where no static geom has a surface
    within FLOOR_TOLERANCE_M of z = 0 (a vertical ray down from just above the floor)."""
    x0, y0, x1, y1 = bounds
    xs, ys = (np.linspace(a + (b - a) / (2 * n), b - (b - a) / (2 * n), n) for a, b in ((x0, x1), (y0, y1)))
    group = np.zeros(6, np.uint8)
    group[fmt.STATIC_GROUP] = 1
    geom = np.zeros(1, np.int32)
    out = np.ones((n, n), bool)
    for i, x in enumerate(xs):
        for j, y in enumerate(ys):
            d = mujoco.mj_ray(model, data, np.array([x, y, FLOOR_TOLERANCE_M / 2]), np.array([0.0, 0.0, -1.0]),
                              group, 1, -1, geom)
            out[i, j] = not (0 <= d <= 1.5 * FLOOR_TOLERANCE_M)
    return out


def _root_body(model: mujoco.MjModel, b: int) -> int:
    """The world child body that ``b`` belongs to."""
    while model.body_parentid[b] != 0:
        b = model.body_parentid[b]
    return b


# -- composing ---------------------------------------------------------------------------------
def _assign_groups(spec: mujoco.MjSpec) -> None:
    """Dynamic objects' geoms -> group 1, every other scene geom -> group 0, and collision bits
    (format.*_COLLISION) for geoms that collide at all."""
    def set_geom(g: mujoco.MjsGeom, dynamic: bool) -> None:
        g.group = fmt.DYNAMIC_GROUP if dynamic else fmt.STATIC_GROUP
        if g.contype or g.conaffinity:
            g.contype, g.conaffinity = fmt.OBJECT_COLLISION if dynamic else fmt.STATIC_COLLISION

    def walk(body: mujoco.MjsBody, dynamic: bool) -> None:
        for g in body.geoms:
            set_geom(g, dynamic)
        for child in body.bodies:
            walk(child, dynamic)

    for g in spec.worldbody.geoms:
        set_geom(g, False)
    for body in spec.worldbody.bodies:
        free = any(j.type == mujoco.mjtJoint.mjJNT_FREE for j in body.joints)
        walk(body, free)
    for site in spec.sites:  # anchors are annotations, not scenery: never drawn in a video
        if fmt.parse_anchor(site.name) is not None:
            site.group = fmt.ANCHOR_GROUP


def compose(spec: mujoco.MjSpec, shape: BodyShape | None = None) -> tuple[mujoco.MjSpec, list[tuple[str, str]]]:
    """Attach the humanoid and an inactive weld per (hand, dynamic object); returns (spec, pairs)."""
    _assign_groups(spec)
    dynamic = [b.name for b in spec.worldbody.bodies if any(j.type == mujoco.mjtJoint.mjJNT_FREE for j in b.joints)]
    attach_humanoid(spec, shape, prefix=fmt.HUMANOID_PREFIX)
    pairs = []
    for hand in fmt.HANDS:
        for obj in dynamic:
            eq = spec.add_equality(type=mujoco.mjtEq.mjEQ_WELD, name1=fmt.HUMANOID_PREFIX + hand, name2=obj,
                                   objtype=mujoco.mjtObj.mjOBJ_BODY)
            eq.name = fmt.weld_name(hand, obj)
            eq.active = False
            eq.solref = fmt.WELD_SOLREF
            pairs.append((hand, obj))
    return spec, pairs


def load_scene(scene: str | os.PathLike | mujoco.MjSpec, shape: BodyShape | None = None, name: str | None = None,
               strict: bool = True) -> Scene:
    """Load a library scene by name, an MJCF path or an MjSpec, with the humanoid attached.
    ``strict`` False loads a scene without a floor or with anchors outside its bounds (to report them)."""
    if isinstance(scene, mujoco.MjSpec):
        spec, path = mujoco.MjSpec.from_string(scene.to_xml()), None  # the caller's spec stays as it was
        name = name or spec.modelname or "scene"
    else:
        path = resolve_scene(scene)
        spec = _read_spec(path)
        name = name or path.stem
    spec, pairs = compose(spec, shape)
    try:
        model = spec.compile()
    except ValueError as exc:
        raise UserError(f"scene {name} does not compile with the humanoid: {' '.join(str(exc).split())}") from exc
    humanoid = Humanoid(shape or BodyShape.default())
    data = mujoco.MjData(model)
    idx = scene_qpos_index(model, humanoid, fmt.HUMANOID_PREFIX)
    data.qpos[idx] = humanoid.rest_qpos()
    mujoco.mj_forward(model, data)
    index = build_index(model, data, strict=strict)
    problem = floor_problem(model, data, index.bounds, name) if strict else None
    if problem:
        raise UserError(problem)
    welds = {(h, o): model.equality(fmt.weld_name(h, o)).id for h, o in pairs}
    return Scene(name, path, spec, model, humanoid, index, idx, welds)
