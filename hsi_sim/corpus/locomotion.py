"""Walking along a planned path by motion matching on real mocap (Clavet 2016; Holden et al. 2020).

Database (:class:`LocomotionDatabase`): walk and walk-turn clips, each mapped onto the default
humanoid (:func:`hsi_sim.corpus.proportions.normalized_pose`) and mirrored left/right (twice the
turns and gait phases; the default body is symmetric, so a mirror image is a motion of the same
body). Per clip frame i, 30 fps, metres, radians:

- Root ("simulation bone"): the pelvis path on the floor and the heading
  (:func:`hsi_sim.skeleton.heading`), Gaussian-smoothed (sigma ``ROOT_SIGMA`` frames; ends
  extended along their velocity) so gait sway and pelvis twist stay in the pose. Root motion: the
  root's velocity in its own frame (vx, vy, m/s) and yaw rate (rad/s).
- Pose: local rotations of the 22 bodies (pelvis relative to the root frame) as quaternions, their
  angular velocities w (q(t + dt) = exp(w dt) q(t)), and the pelvis position in the root frame.
- Features, in the root frame of frame i (x forward, y left): root positions (x, y) and facings
  (cos, sin of the relative yaw) at +10/+20/+30 frames; positions and velocities of both ankles and
  toe bases; the pelvis velocity. Each group is centred, divided by the mean standard deviation of
  its dimensions and multiplied by its weight (:data:`FEATURE_WEIGHTS`).
- Foot contacts (ankles, toes): height under ``CONTACT_HEIGHT`` (0.11 / 0.05 m; the stance ankle
  sits at about 0.09 m, the toe at 0.03 m) and horizontal speed under ``CONTACT_SPEED`` (0.3 m/s),
  one-frame gaps and blips removed.
- Frames that may be jumped to (``valid``): 30 future frames, no spin on the spot (yaw rate over
  ``MAX_TURN_RATE``) within them, root faster than ``MIN_JUMP_SPEED``, not the acceleration of a
  standing start, not the clip's first ``EDGE_FRAMES``. Clips that begin standing (both feet
  down, pelvis under 0.1 m/s) give the idle starts and the standing pose of the stop.

Synthesis (:func:`synthesize_walk`):

1. Start standing on the path's start: a standing-start clip plays from its first frame for
   ``START_FRAMES`` frames (its first step).
2. Every ``SEARCH_EVERY`` frames the query (desired trajectory, the played frame's foot and pelvis
   features) is matched by brute force over the normalized features; the character stays on its
   clip while that costs within ``NEAR`` of the best, else jumps (frames played in the last
   ``RECENT_FRAMES``, or their mirror images, are not jumped to: no loops). Desired trajectory:
   the path points ``v k / 30`` m on from the character's place on the path (k = 10, 20, 30; held
   at the goal) and the path's direction there (a +-0.5 m chord, which rounds corners), in the
   character's frame; v is the speed at the database's typical cadence, the time warp below makes
   up the rest, so slow walks match walking frames rather than a start.
3. Inertialization hides each jump: offsets (source minus destination) of the local rotations,
   the pelvis position and the root velocity decay as a critically damped spring of half-life
   ``HALFLIFE`` s, x(t) = e^(-y t) (x0 + (v0 + y x0) t), y = 2 ln 2 / half-life. Rotations, not
   joint positions, are offset, so every frame has the default humanoid's bone lengths; each foot
   is lifted where an offset would put it below its height in the played clip.
4. Root motion is the database's, rotated into the world and integrated, played at a rate
   (``WARP_RANGE``) that gives the requested speed. A gentle correction pulls the root sideways
   toward the path (time constant ``PATH_TAU`` s, at most ``PATH_STEP`` m per frame) and turns it
   toward the path direction (``YAW_TAU`` s, at most ``YAW_STEP`` per frame).
5. Stop (the clips have none): the last ``SLOW_DISTANCE`` m slow to ``SLOW_FACTOR`` of the speed.
   From ``APPROACH`` m before the goal, every heel strike predicts where the standing pose with
   that foot in front would put the root; the stride (root travel per step, ``STRIDE_RANGE``) is
   scaled so a later strike lands there, and at the strike that does the root eases to a halt
   (cubic Hermite, constant deceleration) while the playback slows to zero, the pose blends into
   the standing frame, the planted foot stays and the other foot steps beside it with a lift; the
   standing pose is then held ``HOLD_FRAMES`` frames.
6. Foot locking: where the played clip marks a foot joint in contact (and for the stop), ankle and
   toe are pinned where the contact begins (at the played clip's contact height), eased in and out
   over ``LOCK_RAMP`` frames; the legs are solved by two-bone IK from the hips (knee in the plane
   of the leg, bending forward), the body lowered where a pinned foot is out of reach.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
from scipy import ndimage

from hsi_sim import skeleton as sk
from hsi_sim.corpus.clip import FPS, MotionPiece
from hsi_sim.corpus.proportions import normalized_pose
from hsi_sim.humanoid.kinematics import forward_kinematics
from hsi_sim.humanoid.shape import BodyShape
from hsi_sim.mocap import load_clip
from hsi_sim.paths import cache_dir, mocap_root
from hsi_sim.rotations import continuous_quats, matrix_to_quat, normalize, quat_to_matrix

#: bump when the database arrays change meaning (invalidates caches)
VERSION = 6
_KINDS = ("walk", "walk-turn-left", "walk-turn-right")
MIRRORED = " (mirrored)"

# -- database
FUTURE = (10, 20, 30)  # frames ahead of the trajectory features
ROOT_SIGMA = 8.0  # frames, smoothing of the root path and heading
#: feature groups in order: name -> (dimensions, weight)
FEATURE_WEIGHTS: dict[str, tuple[int, float]] = {
    "trajectory_position": (6, 1.0),
    "trajectory_direction": (6, 1.5),
    "foot_position": (12, 0.75),
    "foot_velocity": (12, 1.0),
    "pelvis_velocity": (3, 1.0),
}
#: contact thresholds of the foot joints sk.FEET (ankles, then toes): height (m), speed (m/s)
CONTACT_HEIGHT = np.array([0.11, 0.11, 0.05, 0.05])
CONTACT_SPEED = 0.3
#: not jumped to: root slower than MIN_JUMP_SPEED (m/s), a standing start's frames before its root
#: reaches START_UP x the clip's median speed, and (nor played on from) frames with a turn faster
#: than MAX_TURN_RATE (rad/s) within 30 frames: spins on the spot overshoot a planned turn
MIN_JUMP_SPEED, START_UP = 0.5, 0.8
MAX_TURN_RATE = np.deg2rad(120.0)
EDGE_FRAMES = 10  # a clip's first frames are not jumped to either (smoothing and differences at its edge)

# -- matching and playback
SEARCH_EVERY = 10  # frames between queries
NEAR = 0.15  # relative cost within which matches count as equally good
RECENT_FRAMES, RECENT_WINDOW = 30, 5  # frames (+-window) played this recently are not jumped to
HALFLIFE = 0.15  # s, inertialization
START_FRAMES = 24  # frames of the standing start before the first query
SPEED_RANGE = (0.6, 1.6)  # m/s, allowed requests
WARP_RANGE = (0.65, 1.3)  # playback rate
PATH_TAU, PATH_STEP = 0.4, 0.02  # s, m per frame: pull toward the path
YAW_TAU, YAW_STEP = 0.8, np.deg2rad(1.0)  # s, rad per frame: turn toward the path direction
ALIGN = 0.5  # m^2, weight of the facing when placing the character on its path
CHORD = 0.5  # m, half-chord of the path direction (desired facing, heading correction)

# -- the stop
SLOW_DISTANCE, SLOW_FACTOR = 1.5, 0.7  # m before the goal, fraction of the speed at it
APPROACH = 3.0  # m before the goal where stride control begins
STRIDE_RANGE = (0.65, 1.2)  # root travel per step, relative to the clip's
STRIKE_AHEAD, STRIKE_HOLD = 0.0, 8  # a heel strike: ankle ahead of the root (m), down for frames
PULL_MAX = 0.2  # m, most the stop may move the root beyond where the standing pose puts it
OVERSHOOT = 0.3  # m past the goal after which the walk stops on whichever heel is down
HOLD_FRAMES = 10  # frames of standing at the end
ARRIVE_RADIUS = 0.15  # m, the "arrive" event

# -- foot locking
LOCK_RAMP, LOCK_SETTLE = 4, 3  # frames of easing in/out, frames averaged for the pinned position
REACH = 0.995  # of thigh + shin; the body is lowered where a pinned foot needs more


def default_clip_paths(root: Path | None = None, per_kind: int = 16) -> list[Path]:
    """Bandai-Namco "normal" walks: the first ``per_kind`` dataset-2 walk, walk-turn-left and
    walk-turn-right clips plus the dataset-1 walks; empty when the mocap folder is missing."""
    root = root or mocap_root()
    if root is None:
        return []
    base = Path(root) / "bandai-namco"
    paths = []
    for kind in _KINDS:
        paths += sorted(base.glob(f"dataset-2/data/dataset-2_{kind}_normal_*.bvh"))[:per_kind]
    return paths + sorted(base.glob("dataset-1/data/dataset-1_walk_normal_*.bvh"))


# -- small numpy helpers ----------------------------------------------------------------------------
def _smooth(x: np.ndarray, sigma: float, edge: int = 8) -> np.ndarray:
    """Gaussian smoothing over axis 0, the ends extended along the mean velocity of their first /
    last ``edge`` frames (a clip that starts standing keeps a still start; a walk keeps moving)."""
    pad = int(np.ceil(3 * sigma))
    m = min(edge, len(x) - 1)
    if m < 1:
        return x.copy()
    k = np.arange(pad, 0, -1).reshape((-1,) + (1,) * (x.ndim - 1))
    head = x[:1] - k * (x[m] - x[0]) / m
    tail = x[-1:] + k[::-1] * (x[-1] - x[-1 - m]) / m
    full = np.concatenate([head, x, tail])
    return ndimage.gaussian_filter1d(full, sigma, axis=0, mode="nearest")[pad: pad + len(x)]


def _rot2(angle: np.ndarray, v: np.ndarray) -> np.ndarray:
    """2-D vectors (..., 2) rotated by ``angle`` (...) radians."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], axis=-1)


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products of (w, x, y, z) quaternions (..., 4)."""
    aw, av, bw, bv = a[..., :1], a[..., 1:], b[..., :1], b[..., 1:]
    return np.concatenate([aw * bw - np.sum(av * bv, axis=-1, keepdims=True),
                           aw * bv + bw * av + np.cross(av, bv)], axis=-1)


def _qconj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def _qlog(q: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3) of unit quaternions (..., 4), shortest way round."""
    q = np.where(q[..., :1] < 0, -q, q)
    s = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, q[..., :1])
    return q[..., 1:] * np.where(s > 1e-9, angle / np.maximum(s, 1e-12), 2.0)


def _qexp(r: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) of rotation vectors (..., 3)."""
    angle = np.linalg.norm(r, axis=-1, keepdims=True)
    k = np.where(angle > 1e-9, np.sin(0.5 * angle) / np.maximum(angle, 1e-12), 0.5)
    return np.concatenate([np.cos(0.5 * angle), r * k], axis=-1)


def _nlerp(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Normalized linear interpolation of quaternions (..., 4) by ``t`` (broadcast), sign-aligned."""
    b = np.where(np.sum(a * b, axis=-1, keepdims=True) < 0, -b, b)
    q = a + t * (b - a)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _spring(x0: np.ndarray, v0: np.ndarray, t: np.ndarray, halflife: float = HALFLIFE) -> tuple[np.ndarray, np.ndarray]:
    """Critically damped decay of an offset x0 with rate v0 after ``t`` s: (x(t), x'(t))."""
    y = 2.0 * np.log(2.0) / halflife
    t = np.asarray(t, dtype=np.float64)
    j = v0 + y * x0
    e = np.exp(-y * t)
    return e * (x0 + j * t), e * (v0 - y * j * t)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) index pairs of the True runs of a boolean series."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def foot_contacts(joints: np.ndarray, fps: float = FPS) -> np.ndarray:
    """Contacts (N, 4) of the foot joints sk.FEET of world joints (N, 28, 3): height under
    :data:`CONTACT_HEIGHT` and horizontal speed under :data:`CONTACT_SPEED`, cleaned of one-frame
    gaps and blips."""
    feet = joints[:, list(sk.FEET)]
    if len(feet) < 2:
        return np.zeros(feet.shape[:2], dtype=bool)
    speed = np.linalg.norm(np.gradient(feet[..., :2], axis=0), axis=-1) * fps
    raw = (feet[..., 2] < CONTACT_HEIGHT) & (speed < CONTACT_SPEED)
    closed = ndimage.binary_closing(raw, structure=np.ones((3, 1)), border_value=0) | raw
    return ndimage.binary_opening(closed, structure=np.ones((3, 1)), border_value=1)


def _mirror(root: np.ndarray, local: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Left/right mirror image (y -> -y) of a pose sequence: root (N, 3), local rotations (N, 22, 3, 3).

    For a symmetric body, L'_j = M L_mirror(j) M with M = diag(1, -1, 1)."""
    m = np.diag([1.0, -1.0, 1.0])
    mirror = list(sk.MIRROR[: sk.NUM_BODY_JOINTS])
    return root * np.array([1.0, -1.0, 1.0]), m @ local[:, mirror] @ m


# -- the database -----------------------------------------------------------------------------------
@dataclass
class LocomotionDatabase:
    """Frames of all clips, concatenated (F frames); see the module docstring for the contents."""

    names: np.ndarray  # (C,) str, clip names ("(mirrored)" appended for mirror images)
    starts: np.ndarray  # (C + 1,) first frame of each clip, then F
    quats: np.ndarray  # (F, 22, 4) local rotations (w, x, y, z); the pelvis relative to the root frame
    angvel: np.ndarray  # (F, 22, 3) rad/s, q(t + dt) = exp(w dt) q(t)
    pelvis: np.ndarray  # (F, 3) pelvis position in the root frame, m
    pelvis_vel: np.ndarray  # (F, 3) its rate, m/s
    root_vel: np.ndarray  # (F, 3) root velocity (vx, vy) m/s in the root frame and yaw rate rad/s
    joints: np.ndarray  # (F, 28, 3) joints in the root frame, m
    contacts: np.ndarray  # (F, 4) bool, foot joints sk.FEET
    features: np.ndarray  # (F, D) raw features
    playable: np.ndarray  # (F,) bool, frames that can be played on from: 30 future frames, no spin in them
    valid: np.ndarray  # (F,) bool, frames that can be jumped to: playable, walking, not starting
    idle: np.ndarray  # (I,) first frames of clips that begin standing

    def __post_init__(self) -> None:
        if not np.any(self.valid):
            raise ValueError("no walking frames to match (clips shorter than 31 frames or not walks)")
        mean, scale = np.zeros(self.features.shape[1]), np.ones(self.features.shape[1])
        ok = self.features[self.valid]
        a = 0
        for dims, weight in FEATURE_WEIGHTS.values():
            block = ok[:, a: a + dims]
            mean[a: a + dims] = block.mean(axis=0)
            scale[a: a + dims] = max(float(block.std(axis=0).mean()), 1e-6) / weight
            a += dims
        self.mean, self.scale = mean, scale
        self._norm = (self.features - mean) / scale
        self._norm_sq = np.sum(self._norm ** 2, axis=1)
        self.clip_of = np.repeat(np.arange(len(self.names)), np.diff(self.starts))
        #: median root speed (m/s) of the frames that can be jumped to
        self.typical_speed = float(np.median(np.linalg.norm(self.root_vel[self.valid, :2], axis=1)))
        stems = [str(n).removesuffix(MIRRORED) for n in self.names]
        #: the mirror image of each clip (itself when it has none)
        self.twin = np.array([next((k for k, o in enumerate(stems) if o == stem and k != c), c)
                              for c, stem in enumerate(stems)])

    # -- building --------------------------------------------------------------------------------
    @classmethod
    def build(cls, clip_paths: list[Path] | list[str] | None = None, cache: bool | str | Path = True,
              mirror: bool = True) -> "LocomotionDatabase":
        """Database of ``clip_paths`` (default :func:`default_clip_paths`), with their mirror images.

        ``cache``: True caches under ``hsi_sim.paths.cache_dir()`` keyed on the files (path, size,
        mtime), the build settings and :data:`VERSION`; a path names the .npz file; False builds."""
        paths = [Path(p) for p in (default_clip_paths() if clip_paths is None else clip_paths)]
        if not paths:
            raise ValueError("no walk clips given (is the mocap folder there? set HSI_SIM_MOCAP)")
        file = None
        if cache is True:
            key = hashlib.sha1(repr((VERSION, mirror, FUTURE, ROOT_SIGMA, CONTACT_HEIGHT.tolist(), CONTACT_SPEED,
                                     [(str(p.resolve()), p.stat().st_size, p.stat().st_mtime_ns) for p in paths])
                                    ).encode()).hexdigest()[:16]
            file = cache_dir() / f"locomotion-{key}.npz"
        elif cache:
            file = Path(cache)
        if file is not None and file.is_file():
            with np.load(file, allow_pickle=False) as data:
                return cls(**{f.name: data[f.name] for f in fields(cls)})
        clips = []
        for p in paths:
            root, local = normalized_pose(load_clip(p))
            clips.append((p.stem, root, local))
            if mirror:
                clips.append((p.stem + MIRRORED, *_mirror(root, local)))
        db = cls._from_clips(clips)
        if file is not None:
            from hsi_sim.episode.record import atomic_write

            file.parent.mkdir(parents=True, exist_ok=True)  # a temporary file of its own: workers may race here
            atomic_write(file, lambda tmp: np.savez(tmp, **{f.name: getattr(db, f.name) for f in fields(cls)}))
        return db

    @classmethod
    def _from_clips(cls, clips: list[tuple[str, np.ndarray, np.ndarray]]) -> "LocomotionDatabase":
        offsets = BodyShape.default().offsets
        parts: dict[str, list[np.ndarray]] = {k: [] for k in (
            "quats", "angvel", "pelvis", "pelvis_vel", "root_vel", "joints", "contacts", "features", "playable",
            "valid")}
        names, starts, idle = [], [0], []
        for name, root, local in clips:
            n = len(root)
            if n < 2:
                continue
            _, joints = forward_kinematics(offsets, root, local)
            yaw = _smooth(np.unwrap(sk.heading(joints)), ROOT_SIGMA)
            rxy = _smooth(joints[:, sk.PELVIS, :2], ROOT_SIGMA)
            origin = np.concatenate([rxy, np.zeros((n, 1))], axis=1)
            to_root = sk.yaw_matrix(-yaw)  # (n, 3, 3)
            rel = np.einsum("nij,nkj->nki", to_root, joints - origin[:, None])
            local = local.copy()
            local[:, 0] = to_root @ local[:, 0]
            quats = continuous_quats(matrix_to_quat(local), axis=0)
            angvel = np.empty((n, sk.NUM_BODY_JOINTS, 3))
            angvel[:-1] = _qlog(_qmul(quats[1:], _qconj(quats[:-1]))) * FPS
            angvel[-1] = angvel[-2]
            root_vel = np.empty((n, 3))
            root_vel[:-1, :2] = _rot2(-yaw[:-1], np.diff(rxy, axis=0)) * FPS
            root_vel[:-1, 2] = np.diff(yaw) * FPS
            root_vel[-1] = root_vel[-2]
            world_vel = np.gradient(joints, axis=0) * FPS
            vel_rel = np.einsum("nij,nkj->nki", to_root, world_vel)
            feats = np.zeros((n, sum(d for d, _ in FEATURE_WEIGHTS.values())))
            future = np.minimum(np.arange(n)[:, None] + np.array(FUTURE), n - 1)  # (n, 3)
            feats[:, 0:6] = _rot2(-yaw[:, None], rxy[future] - rxy[:, None]).reshape(n, 6)
            dyaw = yaw[future] - yaw[:, None]
            feats[:, 6:12] = np.stack([np.cos(dyaw), np.sin(dyaw)], axis=-1).reshape(n, 6)
            feats[:, 12:24] = rel[:, list(sk.FEET)].reshape(n, 12)
            feats[:, 24:36] = vel_rel[:, list(sk.FEET)].reshape(n, 12)
            feats[:, 36:39] = vel_rel[:, sk.PELVIS]
            contacts = foot_contacts(joints)
            speed = np.linalg.norm(root_vel[:, :2], axis=1)
            spin = ndimage.maximum_filter1d((np.abs(root_vel[:, 2]) > MAX_TURN_RATE).astype(np.uint8), FUTURE[-1] + 1,
                                            origin=-(FUTURE[-1] // 2), mode="constant") > 0  # a spin within 30 frames
            playable = (np.arange(n) + FUTURE[-1] < n) & ~spin
            valid = playable & (speed >= MIN_JUMP_SPEED) & (np.arange(n) >= EDGE_FRAMES)
            if contacts[0].all() and np.linalg.norm(world_vel[0, sk.PELVIS, :2]) < 0.1:
                idle.append(starts[-1])
                valid[: int(np.argmax(speed >= START_UP * np.median(speed)))] = False  # the start belongs to the start
            for k, v in (("quats", quats), ("angvel", angvel), ("pelvis", rel[:, sk.PELVIS]),
                         ("pelvis_vel", np.gradient(rel[:, sk.PELVIS], axis=0) * FPS), ("root_vel", root_vel),
                         ("joints", rel), ("contacts", contacts), ("features", feats), ("playable", playable),
                         ("valid", valid)):
                parts[k].append(v)
            names.append(name)
            starts.append(starts[-1] + n)
        if not names:
            raise ValueError("no usable clips (each needs at least two frames)")
        return cls(names=np.array(names), starts=np.array(starts), idle=np.array(idle, dtype=np.int64),
                   **{k: np.concatenate(v) for k, v in parts.items()})

    # -- queries ---------------------------------------------------------------------------------
    def clip_end(self, frame: int) -> int:
        """Last frame index of the clip holding ``frame``."""
        return int(self.starts[self.clip_of[frame] + 1] - 1)

    def costs(self, query: np.ndarray) -> np.ndarray:
        """Squared distance (F,) of the normalized ``query`` (D,) raw features to every frame; inf
        where a frame cannot be jumped to."""
        q = (np.asarray(query, dtype=np.float64) - self.mean) / self.scale
        c = self._norm_sq - 2.0 * (self._norm @ q) + q @ q
        return np.where(self.valid, np.maximum(c, 0.0), np.inf)

    def search(self, query: np.ndarray, current: int | None = None, rng: np.random.Generator | None = None,
               exclude: np.ndarray | None = None) -> int | None:
        """Frame to jump to for ``query``, or None to keep playing ``current``; ``exclude`` (F,) bool
        marks frames not to jump to.

        Near-equal matches are those within ``NEAR`` (relative) of the best cost; the character
        stays on ``current`` when it is one of them and playable. Otherwise the best frame, or with
        ``rng`` the best frame of a random one of the (up to five) clips holding near-equal matches."""
        c = self.costs(query)
        if exclude is not None:
            c[exclude] = np.inf
        best = int(np.argmin(c))
        limit = c[best] * (1.0 + NEAR) + 1e-3
        if current is not None and self.playable[current]:
            q = (np.asarray(query, dtype=np.float64) - self.mean) / self.scale
            if np.sum((self._norm[current] - q) ** 2) <= limit:
                return None
        if rng is None:
            return best
        per_clip = np.minimum.reduceat(c, self.starts[:-1])
        near = np.flatnonzero(per_clip <= limit)
        near = near[np.argsort(per_clip[near])][:5]
        k = int(near[rng.integers(len(near))])
        a, b = self.starts[k], self.starts[k + 1]
        return int(a + np.argmin(c[a:b]))

    def sample(self, tau: np.ndarray) -> dict[str, np.ndarray]:
        """Pose and root motion at fractional frame times ``tau`` (...) (within their clips):
        quats, angvel, pelvis, pelvis_vel, root_vel; quaternions by nlerp, the rest linearly."""
        tau = np.asarray(tau, dtype=np.float64)
        i = np.floor(tau).astype(np.int64)
        j = np.minimum(i + 1, self.starts[self.clip_of[i] + 1] - 1)
        f = (tau - i)[..., None]
        out = {"quats": _nlerp(self.quats[i], self.quats[j], f[..., None])}
        for k in ("angvel", "pelvis", "pelvis_vel", "root_vel"):
            a, b = getattr(self, k)[i], getattr(self, k)[j]
            out[k] = a + (f[..., None] if a.ndim > f.ndim else f) * (b - a)
        return out


# -- the path ---------------------------------------------------------------------------------------
class _Route:
    """A polyline path (K, 2) by arc length s (m), optionally extended past its goal."""

    STEP = 0.02  # m, spacing of the dense samples used for projection

    def __init__(self, path: np.ndarray, extend: float = 0.0) -> None:
        pts = np.asarray(path, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] < 2 or not np.all(np.isfinite(pts)):
            raise ValueError(f"path must be finite points (K, 2) in metres, got shape {pts.shape}")
        pts = pts[:, :2]
        keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-6])
        pts = pts[keep]
        if len(pts) < 2:
            raise ValueError("path needs at least two distinct points")
        self.goal = pts[-1].copy()
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        self.goal_s = float(seg.sum())
        if extend > 0:
            pts = np.vstack([pts, pts[-1] + extend * (pts[-1] - pts[-2]) / seg[-1]])
        self.pts = pts
        self.s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        self.length = float(self.s[-1])
        self.dense_s = np.append(np.arange(0.0, self.length, self.STEP), self.length)
        self.dense = self.point(self.dense_s)
        seg = np.clip(np.searchsorted(self.s, self.dense_s, side="right") - 1, 0, len(pts) - 2)
        self.tangent = normalize(np.diff(pts, axis=0))[seg]

    def point(self, s: np.ndarray) -> np.ndarray:
        s = np.clip(s, 0.0, self.length)
        return np.stack([np.interp(s, self.s, self.pts[:, 0]), np.interp(s, self.s, self.pts[:, 1])], axis=-1)

    def direction(self, s: np.ndarray, chord: float | None = None) -> np.ndarray:
        """Unit direction (..., 2) of the chord from s - chord to s + chord (default ``CHORD``; rounds
        corners)."""
        chord = CHORD if chord is None else chord
        return normalize(self.point(np.asarray(s) + chord) - self.point(np.asarray(s) - chord))

    def project(self, xy: np.ndarray, s: float, yaw: float | None = None) -> float:
        """Arc length of the path point nearest ``xy`` among those from s - 0.1 to s + 1.0 m; with a
        facing ``yaw``, distances count ``ALIGN`` m^2 x (1 - cos) of the angle between the facing and
        the path there, so after a sharp corner whose second leg runs back past the first, a
        character walking along the second leg is placed on it."""
        a = np.searchsorted(self.dense_s, s - 0.1)
        b = np.searchsorted(self.dense_s, s + 1.0) + 1
        cost = np.sum((self.dense[a:b] - xy) ** 2, axis=1)
        if yaw is not None:
            cost += ALIGN * (1.0 - self.tangent[a:b] @ np.array([np.cos(yaw), np.sin(yaw)]))
        return float(self.dense_s[a + int(np.argmin(cost))])


# -- synthesis --------------------------------------------------------------------------------------
def _trajectory_features(route: _Route, s: float, xy: np.ndarray, yaw: float, speed: float, end_s: float) -> np.ndarray:
    """Desired future root positions (6,) and facings (6,) from the path, in the character's frame:
    the points ``speed * k / 30`` m on from arc length ``s`` (held at ``end_s`` or at ``s`` if past it)."""
    sk_ = np.minimum(s + speed * np.array(FUTURE) / FPS, max(end_s, s))
    pos = _rot2(-yaw, route.point(sk_) - xy)
    d = route.direction(sk_)
    rel = np.arctan2(d[:, 1], d[:, 0]) - yaw
    return np.concatenate([pos.ravel(), np.stack([np.cos(rel), np.sin(rel)], axis=-1).ravel()])


def _standing_frames(db: LocomotionDatabase) -> np.ndarray:
    """Frames usable as standing poses: starts of clips that begin standing, else the slowest frame."""
    if len(db.idle):
        return db.idle
    return np.array([int(np.argmin(np.linalg.norm(db.root_vel[:, :2], axis=1)))])


def _hermite(p0: np.ndarray, m0: np.ndarray, p1: np.ndarray, u: float) -> np.ndarray:
    """Cubic Hermite from p0 (tangent m0, per unit u) to p1 (zero tangent) at u in [0, 1]."""
    return (2 * u ** 3 - 3 * u ** 2 + 1) * p0 + (u ** 3 - 2 * u ** 2 + u) * m0 + (3 * u ** 2 - 2 * u ** 3) * p1


def _smoothstep(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


@dataclass
class _Transition:
    """A jump at ``frame``: pose offsets (source minus destination) and their rates, decaying after it."""

    frame: int
    rot: np.ndarray  # (22, 3) rotation-vector offsets of the local rotations
    rot_vel: np.ndarray  # (22, 3) rad/s
    pelvis: np.ndarray  # (3,) m, pelvis position in the root frame
    pelvis_vel: np.ndarray  # (3,) m/s

    def at(self, frame: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        t = (frame - self.frame) / FPS
        return (*_spring(self.rot, self.rot_vel, t), *_spring(self.pelvis, self.pelvis_vel, t))


@dataclass
class _Stop:
    """The planned stop: planted foot, standing pose, root positions (m) and timing (frames)."""

    side: int  # planted foot: 0 left, 1 right
    stand: int  # database frame of the standing pose
    pred: np.ndarray  # (2,) root of the standing pose whose front foot is the planted one
    final: np.ndarray  # (2,) root at the end: pred moved toward the goal by at most PULL_MAX
    frames: float  # duration
    frame0: int  # first frame of the stop
    xy0: np.ndarray  # (2,) root at frame0
    vel0: np.ndarray  # (2,) root velocity at frame0, m/s
    alpha0: float  # playback rate at frame0


class _Walker:
    """The motion-matching loop of :func:`synthesize_walk`: its state and one method per step."""

    def __init__(self, db: LocomotionDatabase, route: _Route, speed: float, yaw: float,
                 rng: np.random.Generator | None, stop_at_end: bool) -> None:
        self.db, self.route, self.speed, self.rng, self.stop_at_end = db, route, speed, rng, stop_at_end
        self.standing = _standing_frames(db)
        self.tau = float(self.standing[rng.integers(len(self.standing))] if rng is not None else self.standing[0])
        self.xy, self.yaw = route.point(0.0), yaw
        self.s, self.alpha, self.stride, self.last_step = 0.0, 1.0, 1.0, False
        self.was_down = np.ones(2, dtype=bool)
        zero22, self._zero3 = np.zeros((sk.NUM_BODY_JOINTS, 3)), np.zeros(3)
        self.transitions = [_Transition(0, zero22, zero22, self._zero3, self._zero3)]
        self.root_off, self.root_off_frame = self._zero3, 0
        self.stop: _Stop | None = None
        self.used = [int(db.clip_of[int(self.tau)])]
        self.recent = np.full(len(db.quats), -1)  # output frame until which a database frame is not jumped to
        self.rows: list[tuple[float, ...]] = []  # per frame: tau, x, y, yaw, standing weight, standing frame

    def run(self, max_frames: int) -> None:
        for t in range(max_frames):
            i, cur = int(round(self.tau)), self.db.sample(self.tau)
            due = t >= START_FRAMES and (t - START_FRAMES) % SEARCH_EVERY == 0
            if self.stop is None and due and (not self.last_step or not self.db.playable[i]):
                i, cur = self._match(t, i, cur)
            if self.stop_at_end and self.stop is None and t >= START_FRAMES:
                self._approach(t, i, cur)
            self._record(t)
            if not self._advance(t, i, cur):
                break
        if self.stop is not None:
            self.rows += [(self.tau, *self.xy, self.yaw, 1.0, self.stop.stand)] * HOLD_FRAMES

    # -- helpers -----------------------------------------------------------------------------------
    def _target_speed(self) -> float:
        if not self.stop_at_end:
            return self.speed
        return self.speed * float(np.clip((self.route.goal_s - self.s) / SLOW_DISTANCE, SLOW_FACTOR, 1.0))

    def _rate(self, sample: dict[str, np.ndarray]) -> np.ndarray:
        """Root velocity (vx, vy, yaw rate) played from a database sample: time warp and stride."""
        return sample["root_vel"] * np.array([self.alpha * self.stride, self.alpha * self.stride, self.alpha])

    def _root_offset(self, t: int) -> np.ndarray:
        return _spring(self.root_off, self._zero3, (t - self.root_off_frame) / FPS)[0]

    def _travel(self, i: int, side: int) -> float:
        """Root travel (m, stride 1) from frame ``i`` to the next heel strike of ``side`` in its clip."""
        db = self.db
        c = db.contacts[i: db.clip_end(i) + 1, side]
        onsets = np.flatnonzero(c[1:] & ~c[:-1])
        speed = np.linalg.norm(db.root_vel[i:, :2], axis=1)
        travel = speed[: onsets[0] + 1].sum() / FPS if len(onsets) else 0.55 * speed[0]
        return max(float(travel), 0.05)

    # -- the steps of one frame ----------------------------------------------------------------------
    def _match(self, t: int, i: int, cur: dict[str, np.ndarray]) -> tuple[int, dict[str, np.ndarray]]:
        """Query the database; on a jump, start an inertialization and play the new frame."""
        query = self.db.features[i].copy()
        end_s = self.route.goal_s if self.stop_at_end else self.route.length
        v = self._target_speed()
        natural = v / float(np.clip(v / self.db.typical_speed, *WARP_RANGE))  # the warp makes up the rest
        query[:12] = _trajectory_features(self.route, self.s, self.xy, self.yaw, natural, end_s)
        best = self.db.search(query, current=i, rng=self.rng, exclude=self.recent > t)
        if best is None:
            return i, cur
        dst = self.db.sample(float(best))
        rot, rot_vel, pelvis, pelvis_vel = self.transitions[-1].at(t)
        src = _qmul(_qexp(rot), cur["quats"])
        a = self.alpha
        self.transitions.append(_Transition(
            t, _qlog(_qmul(src, _qconj(dst["quats"]))), (cur["angvel"] - dst["angvel"]) * a + rot_vel,
            cur["pelvis"] + pelvis - dst["pelvis"], (cur["pelvis_vel"] - dst["pelvis_vel"]) * a + pelvis_vel))
        self.root_off, self.root_off_frame = self._rate(cur) - self._rate(dst) + self._root_offset(t), t
        self.tau = float(best)
        if int(self.db.clip_of[best]) not in self.used:
            self.used.append(int(self.db.clip_of[best]))
        return best, dst

    def _approach(self, t: int, i: int, cur: dict[str, np.ndarray]) -> None:
        """Stride control and the stop, from ``APPROACH`` m before the goal.

        At each heel strike (an ankle down that was not in the frame before, also across a jump,
        that stays down ``STRIKE_HOLD`` frames in its clip and is ``STRIKE_AHEAD`` m ahead of the
        root), the planted foot as the front foot of the standing pose puts the root at ``pred``.
        With the path left from ``pred`` = ratio x the root's travel to the other foot's next strike:
        walk k more steps with the stride scaled by ratio / k within ``STRIDE_RANGE`` (k giving the
        stride nearest 1), else one clipped step if that ends nearer (overshooting by at most half
        the shortfall of stopping now), else stop now. The last step plays on without jumps. Past
        the goal by ``OVERSHOOT`` m, stop on a foot whose heel is down (any foot after twice that)."""
        db, route = self.db, self.route
        past = self.s - route.goal_s
        if past < -APPROACH:
            return
        down = db.contacts[i, :2]
        ahead = db.joints[i, list(sk.ANKLES), 0]
        stays = db.contacts[i: min(i + STRIKE_HOLD, db.clip_end(i) + 1), :2].all(axis=0)
        strikes = [side for side in (0, 1) if stays[side] and not self.was_down[side] and ahead[side] > STRIKE_AHEAD]
        if strikes:
            side = max(strikes, key=lambda k: ahead[k])
        elif (past >= OVERSHOOT and down.any()) or past >= 2 * OVERSHOOT:
            side = int(np.argmax(ahead + 10.0 * down))
        else:
            return
        ankle, other = sk.ANKLES[side], sk.ANKLES[1 - side]
        stand = int(self.standing[np.argmax(db.joints[self.standing, ankle, 0] - db.joints[self.standing, other, 0])])
        pred = self.xy + _rot2(self.yaw, db.joints[i, ankle, :2] - db.joints[stand, ankle, :2])
        if strikes and past < OVERSHOOT:
            ratio = (route.goal_s - route.project(pred, self.s)) / self._travel(i, 1 - side)
            feasible = [k for k in range(1, 10) if STRIDE_RANGE[0] <= ratio / k <= STRIDE_RANGE[1]]
            if feasible:
                k = min(feasible, key=lambda k: abs(np.log(ratio / k)))
                self.stride, self.last_step = ratio / k, k == 1
                return
            step = float(np.clip(ratio, *STRIDE_RANGE))
            if (step < ratio and ratio - step < ratio) or (step > ratio and step - ratio < 0.5 * ratio):
                self.stride, self.last_step = step, True
                return
        miss = route.goal - pred
        final = pred + miss * min(1.0, PULL_MAX / max(float(np.linalg.norm(miss)), 1e-9))
        vel = self._rate(cur) + self._root_offset(t)
        speed = float(np.linalg.norm(vel[:2]))
        seconds = float(np.clip(2.0 * np.linalg.norm(final - self.xy) / max(speed, 0.2), 0.5, 1.2))
        self.stop = _Stop(side, stand, pred, final, seconds * FPS, t, self.xy.copy(), _rot2(self.yaw, vel[:2]),
                          self.alpha)

    def _record(self, t: int) -> None:
        db, i = self.db, int(round(self.tau))
        clip = int(db.clip_of[i])
        for c in {clip, int(db.twin[clip])}:
            k = int(db.starts[c]) + i - int(db.starts[clip])
            window = slice(max(k - RECENT_WINDOW, db.starts[c]), min(k + RECENT_WINDOW + 1, db.starts[c + 1]))
            self.recent[window] = t + RECENT_FRAMES
        w, stand = 0.0, -1
        if self.stop is not None:
            w, stand = float(_smoothstep((t - self.stop.frame0) / (0.9 * self.stop.frames))), self.stop.stand
        self.rows.append((self.tau, *self.xy, self.yaw, w, stand))

    def _advance(self, t: int, i: int, cur: dict[str, np.ndarray]) -> bool:
        """Move the state on to frame t + 1; False when the walk is over."""
        route = self.route
        if not self.stop_at_end and (np.linalg.norm(self.xy - route.goal) < ARRIVE_RADIUS or self.s >= route.goal_s):
            return False
        if self.stop is not None:
            stop = self.stop
            u = min((t + 1 - stop.frame0) / stop.frames, 1.0)
            self.xy = _hermite(stop.xy0, stop.vel0 * stop.frames / FPS, stop.final, u)
            self.alpha = stop.alpha0 * (1.0 - u)
            if u >= 1.0:
                return False
        else:
            if t >= START_FRAMES:
                v_db = float(np.linalg.norm(cur["root_vel"][:2])) * self.stride
                self.alpha = float(np.clip(self._target_speed() / max(v_db, 0.3), *WARP_RANGE))
            vel = self._rate(cur) + self._root_offset(t)
            self.xy = self.xy + _rot2(self.yaw, vel[:2]) / FPS
            self.yaw = self.yaw + vel[2] / FPS
            if t >= START_FRAMES:
                self.xy, self.yaw = _correct(route, self.s, self.xy, self.yaw)
            self.s = route.project(self.xy, self.s, self.yaw)
        self.was_down = self.db.contacts[i, :2]
        self.tau = min(self.tau + self.alpha, float(self.db.clip_end(i)))
        return True


def synthesize_walk(db: LocomotionDatabase, path: np.ndarray, speed: float = 1.1, start_heading: float | None = None,
                    rng: np.random.Generator | None = None, stop_at_end: bool = True) -> MotionPiece:
    """Walk from ``path[0]`` along the polyline ``path`` (K, 2) m at ``speed`` m/s (0.6..1.6).

    Starts standing, facing ``start_heading`` (rad; default the path's first direction). With
    ``stop_at_end`` the character stops and stands at the goal; without, the piece ends at the first
    frame within 0.15 m of the goal, still walking. ``rng`` varies the choice among near-equal
    matches, the standing start and the speed (x0.95..1.05); None is deterministic.
    Events: ``start_walk`` (first frame a foot leaves the floor), ``arrive`` (first frame the
    pelvis is within 0.15 m of the goal, else the nearest frame)."""
    if not SPEED_RANGE[0] <= speed <= SPEED_RANGE[1]:
        raise ValueError(f"speed {speed} m/s outside {SPEED_RANGE[0]}..{SPEED_RANGE[1]} m/s")
    route = _Route(path, extend=2.0)
    if rng is not None:
        speed *= rng.uniform(0.95, 1.05)
    d0 = route.direction(0.25, chord=0.25)
    yaw = float(np.arctan2(d0[1], d0[0]) if start_heading is None else start_heading)
    walker = _Walker(db, route, speed, yaw, rng, stop_at_end)
    walker.run(int((route.goal_s / (0.5 * speed) + 6.0) * FPS))
    rows = np.array(walker.rows)
    joints, world, contacts, heights = _compose(db, rows[:, 0], rows[:, 1:3], rows[:, 3], rows[:, 4],
                                                rows[:, 5].astype(np.int64), walker.transitions)
    if walker.stop is not None:
        joints, contacts = _last_step(joints, contacts, walker.stop, len(rows) - HOLD_FRAMES)
    joints = lock_feet(joints, world, contacts, heights)
    return MotionPiece(joints=joints, motion_type="walk", events=_events(joints, contacts, route.goal),
                       source=", ".join(str(db.names[k]) for k in walker.used))


def _last_step(joints: np.ndarray, contacts: np.ndarray, stop: _Stop, hold: int) -> tuple[np.ndarray, np.ndarray]:
    """Feet of the stop (frames from ``stop.frame0``; standing from frame ``hold`` on).

    The planted foot stays down: its ankle from the heel strike on, its toe from its first contact
    after it. The other foot steps: its ankle and toe go from where they are at the heel strike to
    their places in the standing pose moved on by the pull (``final - pred``, so the two feet share
    the stagger), along a smoothstep with a sine lift (0.07 m ankle, 0.05 m toe), from 5 % to 75 %
    of the stop, and stay down from then on."""
    joints, contacts = joints.copy(), contacts.copy()
    t0, side = stop.frame0, stop.side
    contacts[t0:, side] = True
    toe_down = np.flatnonzero(contacts[t0:, side + 2] | foot_contacts(joints)[t0:, side + 2])
    if len(toe_down):
        contacts[t0 + toe_down[0]:, side + 2] = True
    contacts[hold:] = True
    ankle, toe = sk.ANKLES[1 - side], sk.TOES[1 - side]
    pull = np.append(stop.final - stop.pred, 0.0)
    n = hold - t0
    u = np.arange(n + 1) / stop.frames
    s = np.clip((u - 0.05) / 0.7, 0.0, 1.0)
    land = t0 + int(np.argmax(s >= 1.0)) if np.any(s >= 1.0) else hold
    for joint, lift in ((ankle, 0.07), (toe, 0.05)):
        a, b = joints[t0, joint], joints[hold, joint] + pull
        path = a + _smoothstep(s)[:, None] * (b - a)
        path[:, 2] += lift * np.sin(np.pi * s)
        joints[t0: hold + 1, joint] = path
        joints[hold + 1:, joint] = b
    contacts[t0 + 1: land, [1 - side, 3 - side]] = False
    contacts[land:, [1 - side, 3 - side]] = True
    return joints, contacts


def _correct(route: _Route, s: float, xy: np.ndarray, yaw: float) -> tuple[np.ndarray, float]:
    """Gentle pull of the root toward the path (sideways only) and of the facing toward its direction."""
    tangent = route.direction(s, chord=_Route.STEP)
    err = xy - route.point(s)
    lateral = err - (err @ tangent) * tangent
    step = lateral * (1.0 - np.exp(-1.0 / (FPS * PATH_TAU)))
    step *= min(1.0, PATH_STEP / max(float(np.linalg.norm(step)), 1e-12))
    d = route.direction(s + 0.2)
    turn = _wrap(np.arctan2(d[1], d[0]) - yaw) * (1.0 - np.exp(-1.0 / (FPS * YAW_TAU)))
    return xy - step, yaw + float(np.clip(turn, -YAW_STEP, YAW_STEP))


def _slerp(a: np.ndarray, b: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Quaternions (..., 4) from a to b by fractions ``w`` (broadcast to (..., 1))."""
    return _qmul(_qexp(w * _qlog(_qmul(b, _qconj(a)))), a)


def _place(quats: np.ndarray, pelvis: np.ndarray, xys: np.ndarray, yaws: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Body rotations (N, 22, 3, 3) and joints (N, 28, 3) of root-frame poses (local quaternions
    (N, 22, 4), pelvis (N, 3)) placed at roots (N, 2) with headings (N,), default humanoid's FK."""
    local = quat_to_matrix(quats)
    turn = sk.yaw_matrix(yaws)
    local[:, 0] = turn @ local[:, 0]
    root = np.concatenate([xys, np.zeros((len(xys), 1))], axis=1) + np.einsum("nij,nj->ni", turn, pelvis)
    return forward_kinematics(BodyShape.default().offsets, root, local)


def _compose(db: LocomotionDatabase, taus: np.ndarray, xys: np.ndarray, yaws: np.ndarray, stand_w: np.ndarray,
             stand_f: np.ndarray, transitions: list[_Transition]
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """World joints (N, 28, 3), body rotations (N, 22, 3, 3), database contacts (N, 4) and the
    foot joint heights (N, 4) of the played pose without offsets, for the played frames: database
    pose + inertialization offsets, blended into the standing pose by ``stand_w``, placed at the
    root (xy, yaw), run through the default humanoid's FK. Each foot (ankle and toe together) is
    lifted where an offset would put a joint below its height in the played pose: a decaying
    offset must not drag a swinging foot along the floor."""
    n = len(taus)
    cur = db.sample(taus)
    starts = np.array([tr.frame for tr in transitions])
    k = np.searchsorted(starts, np.arange(n), side="right") - 1
    dt = (np.arange(n) - starts[k]) / FPS
    rot = np.stack([tr.rot for tr in transitions])[k]
    rot_vel = np.stack([tr.rot_vel for tr in transitions])[k]
    off, _ = _spring(rot, rot_vel, dt[:, None, None])
    pel_off, _ = _spring(np.stack([tr.pelvis for tr in transitions])[k],
                         np.stack([tr.pelvis_vel for tr in transitions])[k], dt[:, None])
    q = _qmul(_qexp(off), cur["quats"])
    pelvis = cur["pelvis"] + pel_off
    blend = stand_w > 0
    if blend.any():
        w = stand_w[blend]
        for arr in (q, cur["quats"]):
            arr[blend] = _slerp(arr[blend], db.quats[stand_f[blend]], w[:, None, None])
        for arr in (pelvis, cur["pelvis"]):
            arr[blend] += w[:, None] * (db.pelvis[stand_f[blend]] - arr[blend])
    world, joints = _place(q, pelvis, xys, yaws)
    _, plain = _place(cur["quats"], cur["pelvis"], xys, yaws)
    heights = plain[:, list(sk.FEET), 2]
    for ankle, toe in zip(sk.ANKLES, sk.TOES):
        lift = np.maximum(plain[:, [ankle, toe], 2] - joints[:, [ankle, toe], 2], 0.0).max(axis=1)
        joints[:, [ankle, toe], 2] += lift[:, None]
    return joints, world, db.contacts[np.round(taus).astype(np.int64)].copy(), heights


# -- foot locking -----------------------------------------------------------------------------------
def _lock_offsets(pos: np.ndarray, contact: np.ndarray, height: np.ndarray,
                  ramp: int = LOCK_RAMP) -> tuple[np.ndarray, np.ndarray]:
    """Moves (N, 3) that pin a joint path ``pos`` (N, 3) where each contact run begins (mean of the
    run's first ``LOCK_SETTLE`` frames, the height taken from ``height`` (N,)), eased in and out over
    ``ramp`` frames around the run (smoothstep weights; overlapping runs share by weight), and the
    total weight (N,) in [0, 1]."""
    n = len(pos)
    total = np.zeros(n)
    acc = np.zeros((n, 3))
    t = np.arange(n)
    for a, b in _runs(contact):
        first = slice(a, min(b, a + LOCK_SETTLE))
        lock = np.append(pos[first, :2].mean(axis=0), height[first].mean())
        gap = np.maximum(a - t, t - (b - 1))  # frames outside the run (<= 0 inside)
        w = np.where(gap <= 0, 1.0, _smoothstep(1.0 - gap / (ramp + 1.0)))
        total += w
        acc += w[:, None] * (lock - pos)
    return acc / np.maximum(total, 1.0)[:, None], np.minimum(total, 1.0)


def _two_bone(hip: np.ndarray, target: np.ndarray, pole: np.ndarray, upper: float, lower: float
              ) -> tuple[np.ndarray, np.ndarray]:
    """Knee and ankle (N, 3) reaching ``target`` from ``hip`` with bone lengths ``upper``, ``lower``;
    the knee in the plane of hip, target and ``pole`` (a direction), on the pole's side. Targets out
    of reach are pulled in along the hip-target line."""
    d = target - hip
    dist = np.linalg.norm(d, axis=1, keepdims=True)
    u = d / np.maximum(dist, 1e-9)
    c = np.clip(dist, abs(upper - lower) + 1e-4, (upper + lower) * (1.0 - 1e-4))
    perp = normalize(pole - np.sum(pole * u, axis=1, keepdims=True) * u)
    x = (upper ** 2 - lower ** 2 + c ** 2) / (2.0 * c)
    y = np.sqrt(np.maximum(upper ** 2 - x ** 2, 0.0))
    return hip + x * u + y * perp, hip + c * u


def lock_feet(joints: np.ndarray, world: np.ndarray, contacts: np.ndarray, heights: np.ndarray | None = None
              ) -> np.ndarray:
    """Joints (N, 28, 3) with feet pinned where ``contacts`` (N, 4; sk.FEET order) are set, at the
    contact heights ``heights`` (N, 4) (default the joints' own).

    Ankle and toe targets: their own pinning moves (:func:`_lock_offsets`), and where only one of
    the two is pinned the other follows its move by the remaining weight, so the foot rolls about a
    planted heel or toe. Where an ankle target is beyond ``REACH`` of its hip, the body above the
    legs is lowered by the height that brings it in reach (max over the legs, widened by 3 frames
    each way and smoothed, sigma 2 frames). Legs by two-bone IK from the hips; knee pole = the
    knee's own offset from the hip-ankle line plus 0.1 of the thigh's forward axis (``world``
    rotations (N, 22, 3, 3)) for straight legs; the toe at its target height, toward the target
    horizontally, at the foot length from the ankle (so a planted toe stays on the floor)."""
    out = joints.copy()
    heights = joints[:, list(sk.FEET), 2] if heights is None else heights
    lengths = BodyShape.default().bone_lengths()
    legs = ((1, 4, 7, 10), (2, 5, 8, 11))
    targets, drop = [], np.zeros(len(joints))
    for side, (hip, knee, ankle, toe) in enumerate(legs):
        da, wa = _lock_offsets(joints[:, ankle], contacts[:, side], heights[:, side])
        dt, wt = _lock_offsets(joints[:, toe], contacts[:, side + 2], heights[:, side + 2])
        target_a = joints[:, ankle] + da + (1.0 - wa)[:, None] * dt
        target_t = joints[:, toe] + dt + (1.0 - wt)[:, None] * da
        targets.append((target_a, target_t))
        reach = REACH * (lengths[knee] + lengths[ankle])
        across = np.linalg.norm(target_a[:, :2] - joints[:, hip, :2], axis=1)
        height = joints[:, hip, 2] - target_a[:, 2]
        drop = np.maximum(drop, height - np.sqrt(np.maximum(reach ** 2 - across ** 2, 0.0)))
    drop = ndimage.gaussian_filter1d(ndimage.maximum_filter1d(np.maximum(drop, 0.0), 7), 2.0)
    leg_joints = [j for leg in legs for j in leg[1:]]
    body = np.setdiff1d(np.arange(sk.NUM_JOINTS), leg_joints)
    out[:, body, 2] -= drop[:, None]
    for (hip, knee, ankle, toe), (target_a, target_t) in zip(legs, targets):
        h, k0, a0 = out[:, hip], joints[:, knee], joints[:, ankle]
        u0 = normalize(a0 - joints[:, hip])
        bend = (k0 - joints[:, hip]) - np.sum((k0 - joints[:, hip]) * u0, axis=1, keepdims=True) * u0
        pole = bend + 0.1 * lengths[knee] * world[:, hip, :, 0]
        out[:, knee], out[:, ankle] = _two_bone(h, target_a, pole, lengths[knee], lengths[ankle])
        rise = np.clip(target_t[:, 2] - out[:, ankle, 2], -lengths[toe], lengths[toe])
        along = normalize(target_t[:, :2] - out[:, ankle, :2]) * np.sqrt(lengths[toe] ** 2 - rise ** 2)[:, None]
        out[:, toe] = out[:, ankle] + np.concatenate([along, rise[:, None]], axis=1)
    return out


def _events(joints: np.ndarray, contacts: np.ndarray, goal: np.ndarray) -> dict[str, int]:
    """``start_walk``: first frame a foot joint leaves the floor; ``arrive``: first frame the pelvis is
    within ``ARRIVE_RADIUS`` of the goal (else the nearest frame)."""
    lifted = np.flatnonzero((contacts[:-1] & ~contacts[1:]).any(axis=1))
    dist = np.linalg.norm(joints[:, sk.PELVIS, :2] - goal, axis=1)
    close = np.flatnonzero(dist <= ARRIVE_RADIUS)
    return {"start_walk": int(lifted[0] + 1) if len(lifted) else 0,
            "arrive": int(close[0]) if len(close) else int(np.argmin(dist))}
