"""Physical-plausibility metrics of a humanoid trajectory in a scene (DESIGN.md, "Metric
definitions"). Units: metres, seconds, radians; foot sliding in cm per frame at 30 fps.

- Penetration (after DIMOS) of the skin points (:mod:`hsi_sim.checks.surface`) into the static
  scene: ``sdf`` = signed distance to the static furniture (the occupancy grid's field, trilinear
  between 2 cm voxel centres) combined with the room's walls, taken as the outside of the room
  bounds: sdf = min(sdf_grid, distance to the nearest bound). The floor plane does NOT count
  (it is not in the grid); below-floor points are measured by the ground metric instead.
- Foot sliding (NeMF), ground penetration and floating, MuJoCo contacts, object drop tests.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import mujoco
import numpy as np

from hsi_sim import skeleton as sk
from hsi_sim.checks.surface import SurfacePoints, world_points
from hsi_sim.errors import UserError
from hsi_sim.humanoid.model import Humanoid
from hsi_sim.scene import format as fmt
from hsi_sim.scene.contact import humanoid_geoms
from hsi_sim.scene.loader import Scene
from hsi_sim.scene.occupancy import OccupancyGrid
from hsi_sim.threads import thread_map

#: NeMF contact heights H (m) of the ankle and foot (toe) joints
ANKLE_HEIGHT = 0.08
FOOT_HEIGHT = 0.04
#: frame rate (fps) at which foot sliding is expressed
SLIDING_FPS = 30.0
#: floating: lowest skin point above this height (m) ...
FLOAT_HEIGHT = 0.05
#: ... while every skin point is farther than this from the static scene (m)
TOUCH_DISTANCE = 0.02
#: contact report: humanoid-scene pairs closer than this (m) are listed (touching on the floor
#: is dist = 0, which MuJoCo's default zero margin would not report)
CONTACT_MARGIN = 0.005
#: drop test: at rest when linear speed < 1 cm/s and angular speed < 0.1 rad/s for 0.2 s
REST_LINEAR = 0.01
REST_ANGULAR = 0.1
REST_DURATION = 0.2
#: drop test: fell through when the centre of mass is 1 cm below the floor or inside static geometry
FELL_MARGIN = 0.01
#: drop test: flew away when the centre of mass got farther than this from its release point (m)
FLY_DISTANCE = 3.0


# -- distances of the skin to the static scene ---------------------------------------------------
def scene_sdf(grid: OccupancyGrid, bounds: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Signed distance (...) in metres of world points (..., 3) to the static scene (negative
    inside): min(trilinear grid SDF, distance to the nearest room bound). Points off the grid take
    the nearest grid cell's value (then the bound term decides). Floor not included."""
    p = np.asarray(points, dtype=np.float64)
    flat = p.reshape(-1, 3)
    inner = grid.signed_distance(flat)
    x0, y0, x1, y1 = np.asarray(bounds, dtype=np.float64)
    walls = np.min(np.stack([flat[:, 0] - x0, x1 - flat[:, 0], flat[:, 1] - y0, y1 - flat[:, 1]]), axis=0)
    return np.minimum(inner, walls).reshape(p.shape[:-1])


def skin_distances(surface: SurfacePoints, humanoid: Humanoid, qpos: np.ndarray, grid: OccupancyGrid, bounds: np.ndarray,
                   chunk: int = 64, workers: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Scene signed distance (T, N) float32 of every skin point and the lowest skin point's
    height (T,) (m) for humanoid qpos (T, 91), ``chunk`` frames at a time (on ``workers`` threads)."""
    qpos = np.atleast_2d(qpos)
    sdf = np.empty((qpos.shape[0], len(surface)), dtype=np.float32)
    lowest = np.empty(qpos.shape[0])
    grid.sdf()  # computed (or read) once, before any thread looks it up

    def one(a: int) -> None:
        pts = world_points(surface, humanoid, qpos[a: a + chunk])
        sdf[a: a + chunk] = scene_sdf(grid, bounds, pts)
        lowest[a: a + chunk] = pts[..., 2].min(axis=1)

    thread_map(one, range(0, qpos.shape[0], chunk), workers)
    return sdf, lowest


# -- (a) penetration -------------------------------------------------------------------------------
def penetration(sdf: np.ndarray) -> dict:
    """DIMOS penetration of skin points with scene signed distances ``sdf`` (T, N), m.

    pene_scene = #(sdf < 0) / (T N) (a fraction; x100 for percent); P_t = sum_n |min(sdf, 0)| (m);
    pene_mean = mean_t P_t, pene_max = max_t P_t; max_depth = max over points and frames of
    -sdf (m, 0 without penetration). The floor does not count."""
    depth = np.maximum(-np.asarray(sdf, dtype=np.float64), 0.0)
    per_frame = depth.sum(axis=1)
    return {"pene_scene": float(np.mean(depth > 0)), "pene_mean_m": float(per_frame.mean()),
            "pene_max_m": float(per_frame.max()), "max_depth_m": float(depth.max()),
            "frames_penetrating": float(np.mean(per_frame > 0)), "floor_counts": False}


# -- (b) foot sliding ------------------------------------------------------------------------------
def foot_sliding(joints: np.ndarray, fps: float = SLIDING_FPS) -> dict:
    """NeMF foot sliding of joints (T, 28, 3) at ``fps``.

    Feet = both ankles (H = 0.08 m) and both foot joints (H = 0.04 m). For each foot and each pair
    of consecutive frames: v = horizontal displacement in cm, rescaled to a 30 fps frame
    (v * fps / 30); h = mean height of the two frames (m); s = v (2 - 2^clamp(h / H, 0, 1)), which is
    0 when h >= H (no contact). ``foot_sliding_cm`` = mean of s over all foot-frames (cm per
    frame at 30 fps). ``contact_*`` = fraction of foot-frames with h < H, overall and per kind:
    the humanoid's ankle joint sits about 0.08 m high in stance, so ankles rarely count as in
    contact and the foot joints carry the metric. Needs T >= 2 (else the values are None)."""
    j = np.asarray(joints, dtype=np.float64)
    feet = j[:, list(sk.ANKLES + sk.TOES)]  # (T, 4, 3)
    if feet.shape[0] < 2:
        return {"foot_sliding_cm": None, "contact_fraction": None, "contact_ankles": None, "contact_feet": None}
    limit = np.array([ANKLE_HEIGHT] * len(sk.ANKLES) + [FOOT_HEIGHT] * len(sk.TOES))
    v = np.linalg.norm(feet[1:, :, :2] - feet[:-1, :, :2], axis=-1) * 100.0 * fps / SLIDING_FPS
    h = 0.5 * (feet[1:, :, 2] + feet[:-1, :, 2])
    s = v * (2.0 - 2.0 ** np.clip(h / limit, 0.0, 1.0))
    contact = h < limit
    na = len(sk.ANKLES)
    return {"foot_sliding_cm": float(s.mean()), "contact_fraction": float(contact.mean()),
            "contact_ankles": float(contact[:, :na].mean()), "contact_feet": float(contact[:, na:].mean())}


# -- (c) ground penetration and floating -----------------------------------------------------------
def ground_and_floating(lowest: np.ndarray, sdf: np.ndarray) -> dict:
    """Floor metrics from the lowest skin point's height ``lowest`` (T,) and the scene distances
    ``sdf`` (T, N), m.

    Ground penetration per frame = max(0, -lowest): its mean and max over frames (m). A frame
    floats when lowest > 0.05 m and every skin point is more than 0.02 m from the static scene
    (walls included); reported: the fraction of floating frames and their mean lowest height (m,
    None when none float)."""
    lowest = np.asarray(lowest, dtype=np.float64)
    ground = np.maximum(-lowest, 0.0)
    floating = (lowest > FLOAT_HEIGHT) & (np.asarray(sdf).min(axis=1) > TOUCH_DISTANCE)
    return {"ground_pene_mean_m": float(ground.mean()), "ground_pene_max_m": float(ground.max()),
            "floating_fraction": float(floating.mean()),
            "floating_height_mean_m": float(lowest[floating].mean()) if floating.any() else None}


# -- (d) contacts ----------------------------------------------------------------------------------
def _root_bodies(model: mujoco.MjModel) -> np.ndarray:
    """Top-level body (a child of the world; 0 for the world itself) of every body (nbody,)."""
    root = np.arange(model.nbody)
    for b in range(1, model.nbody):
        root[b] = b if model.body_parentid[b] == 0 else root[model.body_parentid[b]]
    return root


def _owners(model: mujoco.MjModel) -> list[str]:
    """Per geom, what it belongs to: its top-level body's name (an object), or for geoms of the
    world body (floor, walls) the geom's own name."""
    roots = _root_bodies(model)
    return [model.body(int(roots[b])).name if b else (model.geom(g).name or f"geom {g}")
            for g, b in enumerate(model.geom_bodyid)]


def contact_report(scene: Scene, qpos: np.ndarray, object_names: tuple[str, ...] = (),
                   object_qpos: np.ndarray | None = None) -> list[list[dict]]:
    """Per frame, the humanoid's contacts with the scene from MuJoCo's collision detection.

    For each frame: humanoid qpos (T, 91) (and object poses (T, K, 7) of ``object_names``, others
    where the file puts them) set in the scene, ``mj_forward``, then every contact between a
    humanoid geom and a scene geom (self-contacts dropped), deepest per (body, scene geom):
    ``{"body": humanoid body without the prefix, "other": scene object (top-level body) or world
    geom name (floor, walls), "geom": scene geom name, "depth_m": -dist (m, > 0 = penetrating,
    < 0 = a gap)}``. Pairs are listed when dist < 5 mm (:data:`CONTACT_MARGIN`, set as the
    humanoid geoms' margin in a copy of the model), so a foot standing exactly on the floor
    (dist = 0, which MuJoCo's default zero margin leaves out) counts as touching it. Contacts
    are position-dependent only, so each frame runs ``mj_fwdPosition`` (kinematics and collision
    detection), not the whole ``mj_forward``: the same contacts in half the time."""
    model = copy.deepcopy(scene.model)
    human, owners = humanoid_geoms(model), _owners(model)
    model.geom_margin[human] = np.maximum(model.geom_margin[human], CONTACT_MARGIN)
    bodies = [model.body(int(b)).name.removeprefix(fmt.HUMANOID_PREFIX) for b in model.geom_bodyid]
    geoms = [model.geom(g).name or f"geom {g}" for g in range(model.ngeom)]
    data = mujoco.MjData(model)
    data.qpos[:] = scene.make_data().qpos
    qpos = np.atleast_2d(qpos)
    obj_adr = scene.object_qpos_index(object_names) if object_names else None
    report = []
    for t in range(qpos.shape[0]):
        data.qpos[scene.qpos_index] = qpos[t]
        if obj_adr is not None:
            data.qpos[obj_adr] = object_qpos[t]
        mujoco.mj_fwdPosition(model, data)
        pairs = np.asarray(data.contact.geom[: data.ncon]).reshape(-1, 2)
        dist = np.asarray(data.contact.dist[: data.ncon])
        mixed = human[pairs[:, 0]] != human[pairs[:, 1]]
        deepest: dict[tuple[str, int], dict] = {}
        for (g1, g2), d in zip(pairs[mixed].tolist(), dist[mixed].tolist()):
            hg, sg = (g1, g2) if human[g1] else (g2, g1)
            body = bodies[hg]
            key = (body, sg)
            if key not in deepest or -d > deepest[key]["depth_m"]:
                deepest[key] = {"body": body, "other": owners[sg], "geom": geoms[sg], "depth_m": -d}
        report.append(list(deepest.values()))
    return report


def contact_summary(report: list[list[dict]]) -> list[dict]:
    """Per (humanoid body, scene object): number of frames in contact, first frame, max depth (m)."""
    pairs: dict[tuple[str, str], dict] = {}
    for t, frame in enumerate(report):
        seen = set()
        for c in frame:
            key = (c["body"], c["other"])
            p = pairs.setdefault(key, {"body": key[0], "other": key[1], "frames": 0, "first_frame": t,
                                       "max_depth_m": c["depth_m"]})
            p["max_depth_m"] = max(p["max_depth_m"], c["depth_m"])
            if key not in seen:
                p["frames"] += 1
                seen.add(key)
    return sorted(pairs.values(), key=lambda p: (-p["frames"], p["body"], p["other"]))


# -- (e) object drop test --------------------------------------------------------------------------
@dataclass
class DropResult:
    """Outcome of :func:`drop_test`. ``time_s``: when the object came to rest (start of the still
    window), else the simulated time; ``qpos``: final free-joint pose (7,) (position m, quaternion
    wxyz); ``support``: what carries the most normal force at the end (object or world geom name,
    None if nothing); ``supports``: normal force (N) per contact partner; ``travelled_m``: largest
    distance of the centre of mass from its release point."""

    object: str
    came_to_rest: bool
    time_s: float
    qpos: np.ndarray
    support: str | None
    supports: dict[str, float] = field(default_factory=dict)
    fell_through: bool = False
    flew_away: bool = False
    travelled_m: float = 0.0
    path: np.ndarray | None = None  # (F, 7) poses every 1 / record_fps s from the release on, when recorded

    def to_dict(self) -> dict:
        return {"object": self.object, "came_to_rest": self.came_to_rest, "time_s": self.time_s,
                "qpos": [float(x) for x in self.qpos], "support": self.support, "supports_n": self.supports,
                "fell_through": self.fell_through, "flew_away": self.flew_away, "travelled_m": self.travelled_m}


def _supports(model: mujoco.MjModel, data: mujoco.MjData, own: np.ndarray) -> dict[str, float]:
    """Normal contact force (N) on the object's geoms ``own`` (mask) per contact partner."""
    force = np.zeros(6)
    owners = _owners(model)
    out: dict[str, float] = {}
    for i in range(data.ncon):
        c = data.contact[i]
        g1, g2 = int(c.geom[0]), int(c.geom[1])
        if own[g1] == own[g2]:
            continue
        mujoco.mj_contactForce(model, data, i, force)
        name = owners[g2 if own[g1] else g1]
        out[name] = out.get(name, 0.0) + float(force[0])
    return out


def drop_test(scene: Scene, object_name: str, qpos0: np.ndarray, qvel0: np.ndarray | None = None,
              max_time: float = 5.0, grid: OccupancyGrid | None = None,
              object_poses: dict[str, np.ndarray] | None = None, record_fps: float | None = None) -> DropResult:
    """Release a dynamic object and simulate until it rests or ``max_time`` (s) passes.

    ``qpos0`` (7,): position (m) and quaternion (wxyz) of its free joint; ``qvel0`` (6,): MuJoCo's
    free-joint velocity (linear m/s in the world frame, angular rad/s in the body frame), zero by
    default; ``object_poses``: release poses (7,) of other dynamic objects (default: as in the
    file). The humanoid is taken out in a copy of the model (its geoms' contype and conaffinity set
    to 0: it falls freely and touches nothing). At rest: linear speed < 1 cm/s and angular
    < 0.1 rad/s for 0.2 s, at every step or on average (moved < 2 mm and turned < 0.02 rad in
    0.2 s: contact chatter spikes the instantaneous velocities of a still object). ``fell_through``: the centre of mass was more than 1 cm below the floor
    at any step (release included), or, by ``grid`` (static scene SDF with walls), more than 1 cm
    inside static geometry at release or at the end (not checked per step: one SDF lookup costs
    more than a physics step). ``flew_away``: the centre of mass left the room bounds (x, y) or got
    more than 3 m from its release point (the run stops then). ``record_fps``: also return the
    pose every 1 / record_fps s (frame 0 = the release pose) in ``path``."""
    obj = scene.object(object_name)
    adr = scene.object_qpos_index([object_name])[0]
    model = copy.deepcopy(scene.model)
    human = humanoid_geoms(model)
    model.geom_contype[human] = 0
    model.geom_conaffinity[human] = 0
    data = mujoco.MjData(model)
    data.qpos[scene.qpos_index] = scene.humanoid.rest_qpos()
    for name, pose in (object_poses or {}).items():
        data.qpos[scene.object_qpos_index([name])[0]] = pose
    q0 = np.asarray(qpos0, dtype=np.float64).copy()
    q0[3:] /= np.linalg.norm(q0[3:])
    data.qpos[adr] = q0
    dof = int(model.jnt_dofadr[model.body_jntadr[obj.body_id]])
    if qvel0 is not None:
        data.qvel[dof: dof + 6] = qvel0
    mujoco.mj_forward(model, data)
    start = data.xipos[obj.body_id].copy()

    def embedded(com: np.ndarray) -> bool:
        return grid is not None and float(scene_sdf(grid, scene.index.bounds, com[None])[0]) < -FELL_MARGIN

    fell = bool(start[2] < -FELL_MARGIN or embedded(start))
    still_steps = int(np.ceil(REST_DURATION / model.opt.timestep))
    still, rest_time, travelled, flew = 0, 0.0, 0.0, False
    recent: list[tuple[np.ndarray, np.ndarray, float]] = []  # (com, quaternion, time) of the last steps
    x0, y0, x1, y1 = scene.index.bounds
    path = [data.qpos[adr].copy()] if record_fps else None
    while data.time < max_time:
        mujoco.mj_step(model, data)
        if path is not None and data.time >= len(path) / record_fps - 1e-9:
            path.append(data.qpos[adr].copy())
        com = data.xipos[obj.body_id]
        fell |= bool(com[2] < -FELL_MARGIN)
        travelled = max(travelled, float(np.linalg.norm(com - start)))
        if travelled > FLY_DISTANCE or not (x0 <= com[0] <= x1 and y0 <= com[1] <= y1):
            flew = True
            break
        v = data.qvel[dof: dof + 6]
        if np.linalg.norm(v[:3]) < REST_LINEAR and np.linalg.norm(v[3:]) < REST_ANGULAR:
            still += 1
            rest_time = float(data.time) if still == 1 else rest_time
            if still >= still_steps:
                break
        else:
            still = 0
        # or on average over the rest window: contact chatter (a box on a mesh shelf, hundreds of
        # contacts) makes the instantaneous velocities spike while the pose does not change
        recent.append((com.copy(), data.xquat[obj.body_id].copy(), float(data.time)))
        if len(recent) > still_steps:
            c0, q0, t0 = recent.pop(0)
            turned = 2.0 * np.arccos(min(1.0, abs(float(q0 @ data.xquat[obj.body_id]))))
            if (np.linalg.norm(com - c0) < REST_LINEAR * REST_DURATION
                    and turned < REST_ANGULAR * REST_DURATION):
                still, rest_time = still_steps, t0
                break
    rested = still >= still_steps
    fell |= embedded(data.xipos[obj.body_id])
    supports = _supports(model, data, _root_bodies(model)[model.geom_bodyid] == obj.body_id)
    support = max(supports, key=supports.get) if supports and max(supports.values()) > 0 else None
    return DropResult(object_name, rested, rest_time if rested else float(data.time), data.qpos[adr].copy(), support,
                      supports, fell, flew, travelled, None if path is None else np.asarray(path))
