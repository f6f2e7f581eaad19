"""Dynamic objects during a rollout: resting, held (welded to a hand), or falling after release.

Poses are free-joint qpos (7,) (position m, quaternion wxyz). A grasp stores the object's pose in
the hand frame (``corpus.build.hand_transform``: wrist origin, x towards the knuckles) at the grasp
frame; while held, pose(t) = H_hand(t) · G. A release hands the object to MuJoCo
(``checks.metrics.drop_test`` with the humanoid out of the way, recorded at the output fps) from
its pose and velocity at that frame, and it is where the simulation leaves it from then on.

Putting down: a hand carries an object at whatever tilt the grasp gave it, and a tilted box let go
1 cm above a surface has corners inside it, which MuJoCo resolves by throwing it (measured: books
put on a bed ended on the floor 0.7 m away). So on the last ``LEVEL_M`` m to the place point the
held object turns towards upright (:meth:`ObjectTracker.upright`: its put-down rest,
``scene.rests.put_down_rotation``: the scene file's tilt, or for a tippy rest such as a shelf book
standing on its edge, lying on its broadest face; the yaw nearest its current one, slerped by the
approach; it turns about its grasp site, so the part in the hand stays in the hand), and at
release it is lifted out of any penetration (:func:`lift_clear`) before MuJoCo takes it."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

import mujoco
from scipy.spatial.transform import Rotation, Slerp

from hsi_sim.checks.metrics import DropResult, drop_test
from hsi_sim.rotations import quat_to_matrix
from hsi_sim.scene import Scene
from hsi_sim.scene.contact import depths, penetration
from hsi_sim.scene.rests import box_centre, place_point, put_down_rotation
from hsi_sim.vocabulary.grasp import hand_transform


LEVEL_M = 0.35  # m: on the last LEVEL_M to the place point a held object turns upright


def lift_clear(scene: Scene, name: str, pose: np.ndarray, object_poses: dict[str, np.ndarray],
               clearance: float = 0.002, rounds: int = 4) -> np.ndarray:
    """``pose`` (7,) raised along z until the object's geoms penetrate nothing of the scene (the
    humanoid ignored): each round, the deepest contact depth (:func:`penetration`) + ``clearance`` m up."""
    data = scene.make_data()
    out = np.asarray(pose, np.float64).copy()
    for _ in range(rounds):
        depth = penetration(scene, name, out, object_poses, data)
        if depth <= 0.0:
            break
        out[2] += depth + clearance
    return out


def pose_to_matrix(pose: np.ndarray) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = quat_to_matrix(np.asarray(pose[3:], np.float64))
    m[:3, 3] = pose[:3]
    return m


def matrix_to_pose(m: np.ndarray) -> np.ndarray:
    """Pose (7,) of a transform (4, 4), or poses (T, 7) of transforms (T, 4, 4) in one call."""
    return np.concatenate([m[..., :3, 3], Rotation.from_matrix(m[..., :3, :3]).as_quat(scalar_first=True)], axis=-1)


@dataclass
class Held:
    name: str
    hand: str  # left | right
    grip: np.ndarray  # (4, 4) object pose in the hand frame
    frame: int  # output frame of the grasp


@dataclass
class Release:
    name: str
    frame: int  # output frame of the release
    drop: DropResult


@dataclass
class ObjectTracker:
    """Object poses over the rollout's output frames (``fps``)."""

    scene: Scene
    fps: float
    poses: dict[str, np.ndarray] = field(default_factory=dict)  # current pose per dynamic object
    held: Held | None = None
    grasps: list[Held] = field(default_factory=list)
    releases: list[Release] = field(default_factory=list)
    rest: dict[str, Rotation] = field(default_factory=dict)  # the rotation each object is put down in
    laid: dict[str, np.ndarray] = field(default_factory=dict)  # box centre (body frame) of those laid down
    _scratch: mujoco.MjData | None = field(default=None, repr=False)  # for contact queries

    @classmethod
    def start(cls, scene: Scene, fps: float) -> "ObjectTracker":
        data = scene.make_data()
        names = [o.name for o in scene.index.dynamic_objects]
        adr = scene.object_qpos_index(names) if names else np.zeros((0, 7), np.int64)
        poses = {n: data.qpos[a].copy() for n, a in zip(names, adr)}
        rests = {n: put_down_rotation(scene, n, p[3:]) for n, p in poses.items()}
        return cls(scene, fps, poses, rest={n: r for n, (r, _) in rests.items()},
                   laid={n: box_centre(scene, n) for n, (_, laid) in rests.items() if laid})

    def upright(self, name: str, pose: np.ndarray, weight: float) -> np.ndarray:
        """``pose`` (7,) turned by ``weight`` in [0, 1] towards upright: R_up = Rz(ψ) R_rest, ψ the
        yaw of R R_rest^T (the z-rotation nearest it), slerped from R to R'; about the grasp site s
        (object frame), so its world point p + R s stays put: p' = p + (R − R') s."""
        if weight <= 0.0:
            return pose
        rest = self.rest[name]
        now = Rotation.from_quat(pose[3:], scalar_first=True)
        m = (now * rest.inv()).as_matrix()
        up = Rotation.from_euler("z", np.arctan2(m[1, 0] - m[0, 1], m[0, 0] + m[1, 1])) * rest
        turned = Slerp([0.0, 1.0], Rotation.concatenate([now, up]))([min(weight, 1.0)])[0]
        site = self.scene.grasp_site(name)
        return np.r_[pose[:3] + now.apply(site) - turned.apply(site), turned.as_quat(scalar_first=True)]

    def place_point(self, name: str, pose: np.ndarray) -> np.ndarray:
        """The point (3,) of ``name`` at ``pose`` (7,) that a put-down brings to the place point, or
        points (T, 3) of poses (T, 7) (``scene.rests.place_point``: its origin, or the box centre's
        (x, y) of one laid down)."""
        return place_point(pose, self.laid.get(name))

    def depths(self, name: str, pose: np.ndarray) -> dict[str, float]:
        """How deep (m) ``name`` at ``pose`` (7,) is in each thing it touches (furniture, walls as
        "world", other objects): :func:`hsi_sim.scene.contact.depths`."""
        if self._scratch is None:
            self._scratch = self.scene.make_data()
        return depths(self.scene, name, pose, self.poses, self._scratch)

    def grasp_point(self, name: str) -> np.ndarray:
        """World position (3,) of the object's grasp site at its current pose (its origin without one)."""
        pose = self.poses[name]
        return quat_to_matrix(pose[3:]) @ self.scene.grasp_site(name) + pose[:3]

    def grasp(self, name: str, hand: str, joints: np.ndarray, frame: int) -> None:
        """Weld ``name`` to ``hand`` at the relative pose of output frame ``frame`` (joints (28, 3))."""
        h = hand_transform(joints[None], hand)[0]
        self.held = Held(name, hand, np.linalg.inv(h) @ pose_to_matrix(self.poses[name]), frame)
        self.grasps.append(self.held)

    def follow(self, joints: np.ndarray) -> np.ndarray | None:
        """Poses (T, 7) of the held object for frames joints (T, 28, 3), updating its current pose."""
        if self.held is None:
            return None
        poses = matrix_to_pose(hand_transform(joints, self.held.hand) @ self.held.grip)  # all frames in one call
        self.poses[self.held.name] = poses[-1]
        return poses

    def release(self, frame: int, velocity: np.ndarray | None = None) -> Release | None:
        """Let the held object go at output frame ``frame``; simulate it until it rests."""
        if self.held is None:
            return None
        name = self.held.name
        self.poses[name] = lift_clear(self.scene, name, self.poses[name],
                                      {n: p for n, p in self.poses.items() if n != name})
        drop = drop_test(self.scene, name, self.poses[name], velocity, grid=self.scene.grid(),
                         object_poses=dict(self.poses), record_fps=self.fps)
        self.poses[name] = drop.qpos.copy()
        rel = Release(name, frame, drop)
        self.releases.append(rel)
        self.held = None
        return rel
