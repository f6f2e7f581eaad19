"""The humanoid as MJCF, composed in code with ``mujoco.MjSpec``.

22 bodies in the SMPL tree (named after the joint at their origin), a free joint on the pelvis and
a ball joint with a cone limit (maximum rotation angle from rest, radians) on every other body.
Capsule, ellipsoid and box geoms in :data:`GEOM_GROUP`, density 1000 kg/m^3, so every moving
body has mass; their collision bits (``hsi_sim.collision.HUMANOID_COLLISION``) never meet each other,
so the kinematic body does not collide with itself.
A site at each of the 28 joints, named like :data:`hsi_sim.skeleton.NAMES`; the eye and finger
sites are fixed in the head and hand frames. Every body frame is world-aligned in the rest pose,
so a ball joint's quaternion is the body's rotation relative to its parent from the T-pose.
"""

from __future__ import annotations

import mujoco
import numpy as np

from hsi_sim import skeleton as sk
from hsi_sim.humanoid.shape import BodyShape
from hsi_sim.collision import HUMANOID_COLLISION

#: geom group of the humanoid's geoms (scene geoms use 0 and 1), for ray casts and checks
GEOM_GROUP = 2
#: name of the free joint on the pelvis
ROOT_JOINT = "root"
SKIN_RGBA = (0.85, 0.62, 0.48, 1.0)
CLOTH_RGBA = (0.22, 0.33, 0.55, 1.0)

#: cone limit of each ball joint, degrees (maximum rotation from the T-pose)
JOINT_LIMIT_DEG: dict[str, float] = {
    "hip": 130.0, "knee": 160.0, "ankle": 75.0, "foot": 50.0, "spine1": 60.0, "spine2": 50.0,
    "spine3": 50.0, "neck": 70.0, "collar": 40.0, "head": 80.0, "shoulder": 175.0,
    "elbow": 165.0, "wrist": 100.0,
}


def joint_limit(name: str) -> float:
    """Cone limit (radians) of the ball joint of body ``name``."""
    key = name.removeprefix("left_").removeprefix("right_")
    return float(np.deg2rad(JOINT_LIMIT_DEG[key]))


def _geom(body: mujoco.MjsBody, **kwargs) -> mujoco.MjsGeom:
    """A humanoid geom: group GEOM_GROUP, collision bits that never meet the humanoid's own."""
    contype, conaffinity = HUMANOID_COLLISION
    g = body.add_geom(group=GEOM_GROUP, contype=contype, conaffinity=conaffinity, **kwargs)
    g.name = f"{body.name}_geom"
    return g


def _capsule(body: mujoco.MjsBody, a: np.ndarray, b: np.ndarray, radius: float, rgba) -> None:
    _geom(body, type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=np.concatenate([a, b]), size=[radius, 0, 0], rgba=rgba)


def _box(body: mujoco.MjsBody, center: np.ndarray, half: np.ndarray, rgba, quat=None) -> None:
    g = _geom(body, type=mujoco.mjtGeom.mjGEOM_BOX, pos=center, size=half, rgba=rgba)
    if quat is not None:
        g.quat = quat


def _add_geoms(body: mujoco.MjsBody, j: int, shape: BodyShape) -> None:
    """Collision/visual geometry of body ``j`` in its own (rest, world-aligned) frame."""
    name, s, off, rest = sk.NAMES[j], shape.scale, shape.offsets, shape.rest
    kids = [c for c in sk.children(j) if c < sk.NUM_BODY_JOINTS]
    key = name.removeprefix("left_").removeprefix("right_")
    if key in ("pelvis", "spine1", "spine2", "spine3"):
        # torso: overlapping ellipsoids (half sizes x, y, z) between this joint and the next
        top = off[sk.INDEX["spine1"]] if key == "pelvis" else off[kids[0]]
        half = {"pelvis": (0.105, 0.165, 0.115), "spine1": (0.1, 0.158, 0.11),
                "spine2": (0.105, 0.162, 0.11), "spine3": (0.11, 0.168, 0.135)}[key]
        center = 0.5 * top + np.array([0.0, 0.0, {"pelvis": -0.045, "spine3": -0.03}.get(key, 0.0) * s])
        _geom(body, type=mujoco.mjtGeom.mjGEOM_ELLIPSOID, size=np.array(half) * s, pos=center, rgba=CLOTH_RGBA)
    elif key == "neck":
        _capsule(body, np.zeros(3), 0.7 * off[sk.INDEX["head"]], 0.05 * s, SKIN_RGBA)
    elif key == "head":
        eyes = np.mean([off[e] for e in sk.EYES], axis=0)
        _geom(body, type=mujoco.mjtGeom.mjGEOM_ELLIPSOID, size=np.array([0.1, 0.085, 0.11]) * s,
              pos=np.array([eyes[0] - 0.085 * s, 0.0, eyes[2] - 0.025 * s]), rgba=SKIN_RGBA)
    elif key in ("collar", "shoulder", "elbow", "hip", "knee"):
        radius = {"collar": 0.045, "shoulder": 0.046, "elbow": 0.038, "hip": 0.068, "knee": 0.05}[key] * s
        bone = off[kids[0]]
        inset = {"collar": 0.2, "shoulder": 0.05, "elbow": 0.06, "hip": 0.08, "knee": 0.07}[key]
        rgba = SKIN_RGBA if key == "elbow" else CLOTH_RGBA
        _capsule(body, inset * bone, (1 - inset) * bone, radius, rgba)
    elif key == "wrist":
        idx = sk.INDEX[f"{name.split('_')[0]}_index1"]
        ring = sk.INDEX[f"{name.split('_')[0]}_ring1"]
        fingers = 0.5 * (off[idx] + off[ring])
        length = np.linalg.norm(fingers) + 0.07 * s  # palm plus folded fingers
        along = fingers / np.linalg.norm(fingers)
        yaw = np.arctan2(along[1], along[0])
        quat = np.array([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)])
        _box(body, along * 0.5 * length, np.array([0.5 * length, 0.045 * s, 0.014 * s]), SKIN_RGBA, quat)
    elif key == "ankle":
        toe = off[sk.INDEX[f"{name.split('_')[0]}_foot"]]
        heel_x, top_z = -0.065 * s, 0.01 * s
        bottom_z = -rest[j][2]
        cx = 0.5 * (heel_x + toe[0])
        cz = 0.5 * (top_z + bottom_z)
        _box(body, np.array([cx, 0.5 * toe[1], cz]),
             np.array([0.5 * (toe[0] - heel_x), 0.045 * s, 0.5 * (top_z - bottom_z)]), (0.2, 0.2, 0.2, 1))
    elif key == "foot":
        bottom_z = -rest[j][2]
        _box(body, np.array([0.03 * s, 0.0, 0.5 * (bottom_z + 0.012 * s)]),
             np.array([0.035 * s, 0.045 * s, 0.5 * (0.012 * s - bottom_z)]), (0.2, 0.2, 0.2, 1))
    else:  # pragma: no cover - every body is covered above
        raise AssertionError(name)


def build_humanoid_spec(shape: BodyShape | None = None, name: str = "humanoid") -> mujoco.MjSpec:
    """MjSpec of the humanoid for ``shape`` (default: the 1.70 m humanoid)."""
    shape = shape or BodyShape.default()
    spec = mujoco.MjSpec()
    spec.modelname = name
    spec.compiler.degree = False
    off = shape.offsets
    bodies: dict[int, mujoco.MjsBody] = {}
    for j in range(sk.NUM_BODY_JOINTS):
        parent = spec.worldbody if j == 0 else bodies[sk.PARENTS[j]]
        body = parent.add_body(name=sk.NAMES[j], pos=off[j])
        if j == 0:
            body.add_freejoint(name=ROOT_JOINT)
        else:
            body.add_joint(name=sk.NAMES[j], type=mujoco.mjtJoint.mjJNT_BALL,
                           range=[0.0, joint_limit(sk.NAMES[j])], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                           damping=0.5, armature=0.01)
        _add_geoms(body, j, shape)
        body.add_site(name=sk.NAMES[j], size=[0.012 * shape.scale, 0, 0], rgba=(1, 0.2, 0.2, 1), group=4)
        bodies[j] = body
    for j in range(sk.NUM_BODY_JOINTS, sk.NUM_JOINTS):
        bodies[sk.PARENTS[j]].add_site(name=sk.NAMES[j], pos=off[j], size=[0.008 * shape.scale, 0, 0],
                                       rgba=(1, 0.2, 0.2, 1), group=4)
    return spec


def attach_humanoid(scene: mujoco.MjSpec, shape: BodyShape | None = None, prefix: str = "humanoid/") -> mujoco.MjSpec:
    """Attach a humanoid into ``scene`` (in place) under the world body with a name prefix.

    Returns ``scene``; the humanoid's names there are ``prefix + name`` (sites, bodies, joints)."""
    child = build_humanoid_spec(shape)
    frame = scene.worldbody.add_frame()
    scene.attach(child, prefix=prefix, frame=frame)
    return scene
