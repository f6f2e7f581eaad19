"""glTF 2.0 binary (.glb) of an episode: the room, the humanoid and the objects, animated.

Nodes mirror the compiled MuJoCo model's body tree: node 0 is the world body (its geoms: floor,
walls) and carries the rotation from this project's z-up world to glTF's y up (-90 degrees about
x, :data:`hsi_sim.export.pose.Y_UP`), so everything below it keeps MuJoCo's coordinates; node
``b`` (1 <= b < nbody) is body ``b`` under its parent body's node, named as in the model
("sofa_0", "humanoid/left_knee", ...). The humanoid's six fixed joint points (eyes, index1 /
ring1) follow as empty child nodes of their bodies, so its 28 joints are all nodes. Units:
metres (glTF's).

Geometry: each body's visible geoms (groups 0-2, alpha > 0) become the primitives of one mesh,
in the body's frame: boxes, spheres, ellipsoids, capsules, cylinders and planes tessellated with
trimesh, mesh geoms from the compiled model's ``mesh_vert`` / ``mesh_face`` (already in the geom
frame). Colours: the geom's rgba (the material's where the geom keeps MuJoCo's default grey), as
an sRGB colour converted to glTF's linear ``baseColorFactor``; no textures. Normals are left out,
so viewers shade flat (the glTF rule).

Animation: one animation, LINEAR, keyframe k at time k / fps s. A body gets translation and
rotation channels when it has a joint and some jointed body of its tree moves during the episode
(all of the humanoid's bodies, the objects that moved); its local pose at frame t is
``X_parent(t)^-1 X_body(t)`` from ``mj_kinematics`` of the scene qpos at t.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import pygltflib as gl
import trimesh
from scipy.spatial.transform import Rotation

from hsi_sim import skeleton as sk
from hsi_sim.export.pose import Y_UP
from hsi_sim.rotations import continuous_quats
from hsi_sim.scene.format import HUMANOID_PREFIX

VISIBLE_GROUPS = (0, 1, 2)
DEFAULT_RGBA = np.array([0.5, 0.5, 0.5, 1.0], dtype=np.float32)  # MuJoCo's geom rgba default
INFINITE_PLANE_M = 10.0  # half size of a plane whose MJCF size is 0 (infinite)
FLOAT, UINT32 = 5126, 5125
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963


@dataclass(frozen=True)
class GlbInfo:
    """What :func:`scene_glb` wrote: node count, animated node names, frames, duration (s)."""

    nodes: int
    animated: tuple[str, ...]
    frames: int
    duration_s: float
    skipped_geoms: int  # height fields and SDF geoms, not exported


def _srgb_to_linear(c: np.ndarray) -> np.ndarray:
    c = np.clip(c, 0.0, 1.0)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def geom_triangles(model: mujoco.MjModel, g: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Vertices (V, 3) in the geom's frame (m) and triangles (F, 3) of geom ``g``; None if unsupported."""
    t, size = model.geom_type[g], model.geom_size[g]
    G = mujoco.mjtGeom
    if t == G.mjGEOM_PLANE:
        sx, sy = (s if s > 0 else INFINITE_PLANE_M for s in size[:2])
        v = np.array([[-sx, -sy, 0], [sx, -sy, 0], [sx, sy, 0], [-sx, sy, 0]], dtype=np.float64)
        return v, np.array([[0, 1, 2], [0, 2, 3]])
    if t == G.mjGEOM_MESH:
        k = model.geom_dataid[g]
        va, vn = model.mesh_vertadr[k], model.mesh_vertnum[k]
        fa, fn = model.mesh_faceadr[k], model.mesh_facenum[k]
        return model.mesh_vert[va: va + vn].astype(np.float64), model.mesh_face[fa: fa + fn].astype(np.int64)
    if t == G.mjGEOM_BOX:
        mesh = trimesh.creation.box(extents=2 * size)
    elif t == G.mjGEOM_SPHERE:
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=size[0])
    elif t == G.mjGEOM_ELLIPSOID:
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        mesh.vertices *= size
    elif t == G.mjGEOM_CAPSULE:
        mesh = trimesh.creation.capsule(height=2 * size[1], radius=size[0], count=[16, 16])
    elif t == G.mjGEOM_CYLINDER:
        mesh = trimesh.creation.cylinder(radius=size[0], height=2 * size[1], sections=24)
    else:  # height field, SDF
        return None
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


def geom_rgba(model: mujoco.MjModel, g: int) -> np.ndarray:
    """The colour MuJoCo draws geom ``g`` with (rgba in [0, 1]), textures aside."""
    rgba = model.geom_rgba[g]
    mat = model.geom_matid[g]
    if mat >= 0 and np.allclose(rgba, DEFAULT_RGBA):
        return model.mat_rgba[mat].astype(np.float64)
    return rgba.astype(np.float64)


def body_poses(model: mujoco.MjModel, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each body's pose relative to its parent body, per frame: translations (T, nbody, 3) m and
    quaternions (T, nbody, 4) x y z w (glTF order), from ``mj_kinematics`` of scene qpos (T, nq)."""
    data = mujoco.MjData(model)
    n = qpos.shape[0]
    xpos, xquat = np.empty((n, model.nbody, 3)), np.empty((n, model.nbody, 4))
    for t in range(n):
        data.qpos[:] = qpos[t]
        mujoco.mj_kinematics(model, data)
        xpos[t], xquat[t] = data.xpos, data.xquat
    parent = model.body_parentid
    rot = Rotation.from_quat(xquat.reshape(-1, 4), scalar_first=True)
    rot_parent = Rotation.from_quat(xquat[:, parent].reshape(-1, 4), scalar_first=True)
    trans = rot_parent.inv().apply((xpos - xpos[:, parent]).reshape(-1, 3)).reshape(n, model.nbody, 3)
    quat = (rot_parent.inv() * rot).as_quat().reshape(n, model.nbody, 4)
    return trans, continuous_quats(quat, axis=0)


class _Blob:
    """The one binary buffer: each array gets its own 4-byte aligned buffer view and accessor."""

    def __init__(self, doc: gl.GLTF2) -> None:
        self.doc, self.data = doc, bytearray()

    def add(self, arr: np.ndarray, kind: str, target: int | None = None, bounds: bool = False) -> int:
        arr = np.ascontiguousarray(arr, dtype=np.uint32 if kind == "SCALAR_INDEX" else np.float32)
        self.data.extend(b"\0" * (-len(self.data) % 4))
        view = len(self.doc.bufferViews)
        self.doc.bufferViews.append(gl.BufferView(buffer=0, byteOffset=len(self.data), byteLength=arr.nbytes,
                                                  target=target))
        self.data.extend(arr.tobytes())
        flat = arr.reshape(arr.shape[0], -1)
        acc = gl.Accessor(bufferView=view, componentType=UINT32 if kind == "SCALAR_INDEX" else FLOAT,
                          count=int(arr.shape[0]), type="SCALAR" if kind == "SCALAR_INDEX" else kind)
        if bounds:
            acc.min, acc.max = flat.min(axis=0).tolist(), flat.max(axis=0).tolist()
        self.doc.accessors.append(acc)
        return len(self.doc.accessors) - 1


def scene_glb(model: mujoco.MjModel, qpos: np.ndarray, fps: float = 30.0,
              joint_sites: tuple[str, ...] = ()) -> tuple[bytes, GlbInfo]:
    """The .glb bytes of a compiled scene animated by its qpos (T, nq) at ``fps``.

    ``joint_sites``: names of sites to add as empty child nodes of their bodies (the humanoid's
    fixed joint points)."""
    qpos = np.atleast_2d(np.asarray(qpos, dtype=np.float64))
    n = qpos.shape[0]
    trans, quat = body_poses(model, qpos)
    asset = gl.Asset(generator="hsi-sim export", version="2.0",
                     extras={"fps": float(fps), "frames": int(n), "units": "m", "up": "y (node 0 turns MuJoCo's z up)"})
    doc = gl.GLTF2(asset=asset, scene=0, nodes=[], meshes=[],
                   materials=[], accessors=[], bufferViews=[], buffers=[])
    blob = _Blob(doc)
    materials: dict[tuple, int] = {}
    skipped = 0
    for b in range(model.nbody):
        node = gl.Node(name=model.body(b).name or f"body_{b}", children=[])
        if b == 0:
            node.name = "world (z up -> y up)"
            node.rotation = Rotation.from_matrix(Y_UP).as_quat().tolist()
        else:
            node.translation, node.rotation = trans[0, b].tolist(), quat[0, b].tolist()
        prims = []
        for g in np.flatnonzero(model.geom_bodyid == b):
            rgba = geom_rgba(model, g)
            if model.geom_group[g] not in VISIBLE_GROUPS or rgba[3] <= 0:
                continue
            tri = geom_triangles(model, g)
            if tri is None:
                skipped += 1
                continue
            verts, faces = tri
            rot = Rotation.from_quat(model.geom_quat[g], scalar_first=True)
            verts = rot.apply(verts) + model.geom_pos[g]
            key = tuple(np.round(rgba, 4))
            if key not in materials:
                materials[key] = len(doc.materials)
                color = [*_srgb_to_linear(rgba[:3]).tolist(), float(rgba[3])]
                doc.materials.append(gl.Material(
                    name=f"rgba {' '.join(f'{c:.3f}' for c in rgba)}", doubleSided=True,
                    alphaMode="OPAQUE" if rgba[3] >= 1 else "BLEND",
                    pbrMetallicRoughness=gl.PbrMetallicRoughness(baseColorFactor=color, metallicFactor=0.0,
                                                                 roughnessFactor=0.9)))
            pos = blob.add(verts, "VEC3", ARRAY_BUFFER, bounds=True)
            idx = blob.add(faces.reshape(-1), "SCALAR_INDEX", ELEMENT_ARRAY_BUFFER)
            prims.append(gl.Primitive(attributes=gl.Attributes(POSITION=pos), indices=idx,
                                      material=materials[key]))
        if prims:
            node.mesh = len(doc.meshes)
            doc.meshes.append(gl.Mesh(name=node.name, primitives=prims))
        doc.nodes.append(node)
    for b in range(1, model.nbody):
        doc.nodes[model.body_parentid[b]].children.append(b)
    for name in joint_sites:
        s = model.site(name)
        doc.nodes[int(model.site_bodyid[s.id])].children.append(len(doc.nodes))
        doc.nodes.append(gl.Node(name=name, translation=model.site_pos[s.id].tolist(),
                                 rotation=Rotation.from_quat(model.site_quat[s.id], scalar_first=True).as_quat().tolist()))
    doc.scenes = [gl.Scene(name="episode", nodes=[0])]

    moves = (np.abs(trans - trans[:1]).max(axis=(0, 2)) > 1e-7) | (np.abs(quat - quat[:1]).max(axis=(0, 2)) > 1e-7)
    moving_trees = {int(model.body_rootid[b]) for b in range(1, model.nbody) if model.body_jntnum[b] > 0 and moves[b]}
    animated = [b for b in range(1, model.nbody) if model.body_jntnum[b] > 0 and model.body_rootid[b] in moving_trees]
    times = np.arange(n, dtype=np.float64) / fps
    anim = gl.Animation(name="episode", channels=[], samplers=[])
    if animated:
        t_acc = blob.add(times, "SCALAR", bounds=True)
        for b in animated:
            for path, values in (("translation", trans[:, b]), ("rotation", quat[:, b])):
                out = blob.add(values, "VEC3" if path == "translation" else "VEC4")
                anim.channels.append(gl.AnimationChannel(sampler=len(anim.samplers),
                                                         target=gl.AnimationChannelTarget(node=b, path=path)))
                anim.samplers.append(gl.AnimationSampler(input=t_acc, output=out, interpolation="LINEAR"))
        doc.animations = [anim]
    doc.buffers = [gl.Buffer(byteLength=len(blob.data))]
    doc.set_binary_blob(bytes(blob.data))
    info = GlbInfo(len(doc.nodes), tuple(doc.nodes[b].name for b in animated), n, float(times[-1]), skipped)
    return b"".join(doc.save_to_bytes()), info


def humanoid_joint_sites(prefix: str = HUMANOID_PREFIX) -> tuple[str, ...]:
    """Site names of the humanoid's fixed joint points (joints 22..27) inside a composed scene."""
    return tuple(prefix + name for name in sk.NAMES[sk.NUM_BODY_JOINTS:])
