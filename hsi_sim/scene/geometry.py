"""Convex mesh pieces (trimesh) and geom parts, and how they are written into an ``MjSpec``.

MuJoCo collides a mesh geom as its convex hull while ``mj_ray`` hits its real triangles, so
every mesh made here is convex by construction: it is the convex hull (qhull) of the piece's
points, which is watertight with outward normals. Non-convex furniture is composed of several
such pieces. Lengths are metres; a piece is centred on the origin of its own frame unless a
docstring says otherwise.

A :class:`Part` is one geom in a body's local frame (primitive or mesh, pose, colour, finish);
:func:`add_part` writes it, and :func:`add_mesh_geom` adds a trimesh as an inline mesh asset
(vertices and faces in the XML, deduplicated by content) plus its geom.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import mujoco
import numpy as np
import trimesh

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
RGBA = tuple[float, float, float, float]

IDENTITY: Quat = (1.0, 0.0, 0.0, 0.0)

#: surface finishes: material name -> (specular, shininess, reflectance)
FINISHES: dict[str, tuple[float, float, float]] = {
    "matte": (0.05, 0.1, 0.0),
    "satin": (0.25, 0.35, 0.0),
    "gloss": (0.5, 0.7, 0.02),
    "metal": (0.8, 0.9, 0.05),
}


# ---------------------------------------------------------------- rotations
def yaw_quat(yaw: float) -> Quat:
    """Quaternion (w, x, y, z) of a rotation by ``yaw`` radians about +z."""
    return (float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2)))


def axis_quat(axis: Vec3, angle: float) -> Quat:
    """Quaternion (w, x, y, z) of a rotation by ``angle`` radians about the unit ``axis``."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    s = np.sin(angle / 2)
    return (float(np.cos(angle / 2)), float(a[0] * s), float(a[1] * s), float(a[2] * s))


def z_to(direction: Vec3) -> Quat:
    """Quaternion turning +z onto ``direction`` (the axis of cylinders and capsules)."""
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    c = float(np.clip(d[2], -1.0, 1.0))
    axis = np.cross((0.0, 0.0, 1.0), d)
    if np.linalg.norm(axis) < 1e-12:
        return IDENTITY if c > 0 else (0.0, 1.0, 0.0, 0.0)
    return axis_quat(tuple(axis), float(np.arccos(c)))


# ---------------------------------------------------------------- convex pieces
def hull(points: np.ndarray) -> trimesh.Trimesh:
    """Convex hull of (N, 3) points: a watertight convex mesh with outward normals."""
    mesh = trimesh.convex.convex_hull(np.asarray(points, float))
    if not (mesh.is_watertight and mesh.volume > 0):
        raise ValueError("degenerate convex piece: its points span no volume")
    return mesh


def _circle(radius: float, sections: int, phase: float = 0.0) -> np.ndarray:
    t = phase + 2 * np.pi * np.arange(sections) / sections
    return np.stack([radius * np.cos(t), radius * np.sin(t)], axis=1)


def rounded_rect(sx: float, sy: float, radius: float, segments: int = 4) -> np.ndarray:
    """(K, 2) corners of a sx × sy rectangle whose corners are arcs of ``radius`` (counter-clockwise)."""
    r = float(min(radius, sx / 2, sy / 2))
    if r <= 1e-6:
        return np.array([[sx / 2, sy / 2], [-sx / 2, sy / 2], [-sx / 2, -sy / 2], [sx / 2, -sy / 2]])
    pts = []
    for k, (cx, cy) in enumerate(((sx / 2 - r, sy / 2 - r), (-sx / 2 + r, sy / 2 - r),
                                  (-sx / 2 + r, -sy / 2 + r), (sx / 2 - r, -sy / 2 + r))):
        t = np.linspace(k * np.pi / 2, (k + 1) * np.pi / 2, segments + 1)
        pts.append(np.stack([cx + r * np.cos(t), cy + r * np.sin(t)], axis=1))
    return np.concatenate(pts)


def rounded_slab(sx: float, sy: float, height: float, radius: float = 0.02, bevel: float = 0.0,
                 segments: int = 4) -> trimesh.Trimesh:
    """A sx × sy × height slab with rounded vertical edges of ``radius``, z in [-h/2, h/2].

    The extrusion of a rounded rectangle; with ``bevel`` > 0 the top and bottom rings are inset
    by ``bevel`` and a mid ring keeps the full size, which gives the soft edge of a cushion."""
    def ring(inset: float, z: float) -> np.ndarray:
        xy = rounded_rect(sx - 2 * inset, sy - 2 * inset, max(radius - inset, radius * 0.5), segments)
        return np.column_stack([xy, np.full(len(xy), z)])

    h = height / 2
    if bevel <= 0:
        return hull(np.concatenate([ring(0.0, -h), ring(0.0, h)]))
    b = min(bevel, 0.45 * min(sx, sy), 0.45 * height)
    rings = [ring(b, -h), ring(b * 0.3, -h + b * 0.5), ring(0.0, -h + b), ring(0.0, h - b),
             ring(b * 0.3, h - b * 0.5), ring(b, h)]
    return hull(np.concatenate(rings))


def frustum(r_bottom: float, r_top: float, height: float, sections: int = 24) -> trimesh.Trimesh:
    """A truncated cone (a cylinder when the radii agree, a cone when ``r_top`` = 0), z in [-h/2, h/2]."""
    pts = [np.column_stack([_circle(r_bottom, sections), np.full(sections, -height / 2)])]
    if r_top > 1e-6:
        pts.append(np.column_stack([_circle(r_top, sections), np.full(sections, height / 2)]))
    else:
        pts.append(np.array([[0.0, 0.0, height / 2]]))
    return hull(np.concatenate(pts))


def revolve(profile: np.ndarray, sections: int = 24) -> trimesh.Trimesh:
    """Solid of revolution about +z of a convex profile of (r, z) points (r >= 0).

    The piece is the hull of the revolved points, so the profile must be convex (r a concave
    function of z); a concave profile would be filled in."""
    prof = np.asarray(profile, float)
    if (prof[:, 0] < 0).any():
        raise ValueError("revolve: profile radii must be >= 0")
    ring = _circle(1.0, sections)
    pts = [np.column_stack([r * ring, np.full(sections, z)]) if r > 1e-6 else np.array([[0.0, 0.0, z]])
           for r, z in prof]
    return hull(np.concatenate(pts))


def chamfered_box(sx: float, sy: float, sz: float, chamfer: float) -> trimesh.Trimesh:
    """A sx × sy × sz box whose 12 edges are cut by 45° chamfers of leg ``chamfer``, centred."""
    c = float(min(chamfer, 0.45 * min(sx, sy, sz)))
    h = np.array([sx, sy, sz]) / 2
    pts = []
    for sgn in np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).T.reshape(-1, 3):
        for axis in range(3):
            p = sgn * h
            p[axis] -= sgn[axis] * c
            pts.append(p.copy())
    return hull(np.array(pts))


def half_ellipsoid(ax: float, ay: float, az: float, rings: int = 6, sections: int = 20) -> trimesh.Trimesh:
    """Upper half (z in [0, az]) of an ellipsoid with semi-axes ax, ay, az; flat base at z = 0."""
    pts = [np.column_stack([_circle(1.0, sections) * (ax, ay), np.zeros(sections)])]
    for t in np.linspace(0, np.pi / 2, rings + 1)[1:]:
        r, z = np.cos(t), np.sin(t)
        pts.append(np.column_stack([_circle(1.0, sections) * (ax * r, ay * r), np.full(sections, az * z)]))
    return hull(np.concatenate(pts))


def prism(polygon: np.ndarray, height: float) -> trimesh.Trimesh:
    """Extrusion of a convex (K, 2) polygon over z in [-h/2, h/2]."""
    poly = np.asarray(polygon, float)
    k = len(poly)
    return hull(np.concatenate([np.column_stack([poly, np.full(k, -height / 2)]),
                                np.column_stack([poly, np.full(k, height / 2)])]))


# ---------------------------------------------------------------- parts
@dataclass(frozen=True)
class Part:
    """One geom in a body's local frame.

    ``shape`` is a MuJoCo primitive (``box``, ``cylinder``, ``capsule``, ``sphere``,
    ``ellipsoid``; ``size`` as in MJCF: half extents, radius and half length …) or ``mesh``
    (``mesh`` is a convex trimesh in the part's frame, ``size`` unused)."""

    name: str
    shape: str
    size: tuple[float, ...] = ()
    pos: Vec3 = (0.0, 0.0, 0.0)
    quat: Quat = IDENTITY
    rgba: RGBA = (0.6, 0.6, 0.6, 1.0)
    finish: str = "matte"
    mesh: trimesh.Trimesh | None = field(default=None, compare=False)

    def volume(self) -> float:
        """Volume in m³ (for splitting a body's mass over its geoms)."""
        s = self.size
        if self.shape == "mesh":
            return float(self.mesh.volume)
        if self.shape == "box":
            return 8.0 * s[0] * s[1] * s[2]
        if self.shape == "cylinder":
            return np.pi * s[0] ** 2 * 2 * s[1]
        if self.shape == "capsule":
            return np.pi * s[0] ** 2 * 2 * s[1] + 4 / 3 * np.pi * s[0] ** 3
        if self.shape == "sphere":
            return 4 / 3 * np.pi * s[0] ** 3
        if self.shape == "ellipsoid":
            return 4 / 3 * np.pi * s[0] * s[1] * s[2]
        raise ValueError(f"unknown part shape {self.shape!r}")

    def placed(self, pos: Vec3, quat: Quat = IDENTITY) -> "Part":
        """The same part moved by the rigid transform (pos, quat) applied after its own pose."""
        q = np.empty(4)
        mujoco.mju_mulQuat(q, np.asarray(quat, float), np.asarray(self.quat, float))
        p = np.empty(3)
        mujoco.mju_rotVecQuat(p, np.asarray(self.pos, float), np.asarray(quat, float))
        p += pos
        return Part(self.name, self.shape, self.size, tuple(p), tuple(q), self.rgba, self.finish, self.mesh)


_GEOM_TYPES = {
    "box": mujoco.mjtGeom.mjGEOM_BOX, "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE, "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID, "mesh": mujoco.mjtGeom.mjGEOM_MESH,
}


def box(name: str, center: Vec3, half: Vec3, rgba: RGBA, finish: str = "matte", quat: Quat = IDENTITY) -> Part:
    """A box primitive of half extents ``half`` centred at ``center``."""
    return Part(name, "box", tuple(half), tuple(center), quat, rgba, finish)


def rod(name: str, p0: Vec3, p1: Vec3, radius: float, rgba: RGBA, finish: str = "matte",
        shape: str = "cylinder") -> Part:
    """A cylinder (or capsule) of ``radius`` whose axis runs from ``p0`` to ``p1``."""
    a, b = np.asarray(p0, float), np.asarray(p1, float)
    return Part(name, shape, (radius, float(np.linalg.norm(b - a)) / 2), tuple((a + b) / 2), z_to(tuple(b - a)),
                rgba, finish)


def mesh_part(name: str, mesh: trimesh.Trimesh, pos: Vec3, rgba: RGBA, finish: str = "matte",
              quat: Quat = IDENTITY) -> Part:
    """A convex mesh piece placed at ``pos`` (its own origin goes there)."""
    return Part(name, "mesh", (), tuple(pos), quat, rgba, finish, mesh)


def add_finishes(spec: mujoco.MjSpec) -> None:
    """Add the materials of :data:`FINISHES` (specular look only; colours come from geom rgba)."""
    for name, (specular, shininess, reflectance) in FINISHES.items():
        spec.add_material(name=name, specular=specular, shininess=shininess, reflectance=reflectance)


def add_mesh_geom(spec: mujoco.MjSpec, body: mujoco.MjsBody, name: str, mesh: trimesh.Trimesh,
                  pos: Vec3 = (0.0, 0.0, 0.0), quat: Quat = IDENTITY, **geom) -> mujoco.MjsGeom:
    """Add ``mesh`` as an inline mesh asset (``uservert``/``userface``) and a geom of it in ``body``.

    The vertices are shifted to their bounding-box centre (the shift goes into the geom's
    position), and the asset is shared by every geom with the same shape: its name is a hash
    of the rounded vertices and faces. Extra keyword arguments are geom attributes."""
    if not mesh.is_watertight:
        raise ValueError(f"mesh of {name!r} is not watertight")
    centre = mesh.bounds.mean(axis=0)
    verts = np.round(np.asarray(mesh.vertices) - centre, 6)
    faces = np.asarray(mesh.faces, np.int32)
    digest = hashlib.sha1(verts.astype("<f8").tobytes() + faces.astype("<i4").tobytes()).hexdigest()[:12]
    asset = f"mesh_{digest}"
    if spec.mesh(asset) is None:
        spec.add_mesh(name=asset, uservert=verts.ravel().tolist(), userface=faces.ravel().tolist())
    offset = np.empty(3)
    mujoco.mju_rotVecQuat(offset, centre, np.asarray(quat, float))
    return body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=asset,
                         pos=(np.asarray(pos, float) + offset).tolist(), quat=list(quat), **geom)


def add_part(spec: mujoco.MjSpec, body: mujoco.MjsBody, part: Part, prefix: str, **geom) -> mujoco.MjsGeom:
    """Write ``part`` as a geom named ``prefix + part.name`` in ``body``; ``geom`` are extra attributes."""
    attrs = dict(rgba=list(part.rgba), material=part.finish, **geom)
    if part.shape == "mesh":
        return add_mesh_geom(spec, body, prefix + part.name, part.mesh, part.pos, part.quat, **attrs)
    return body.add_geom(name=prefix + part.name, type=_GEOM_TYPES[part.shape], size=list(part.size) + [0.0] * (3 - len(part.size)),
                         pos=list(part.pos), quat=list(part.quat), **attrs)
