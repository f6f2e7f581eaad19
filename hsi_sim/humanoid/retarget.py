"""Retargeting 28 joint positions to humanoid qpos: analytic initialization plus refinement.

1. Scale fit (:func:`fit_shape`): each bone's length is the median over the sequence of the
   distance between its two joints (left and right averaged); the humanoid is rebuilt with
   those lengths.
2. Analytic initialization, body by body down the tree, vectorized over frames:
   - bodies with two or more child joints (pelvis, spine3, head, wrists): the rotation that best
     maps the rest child directions onto the observed ones (Wahba's problem, SVD);
   - hips and shoulders: the smallest rotation from the parent-carried rest bone direction to
     the observed one, then a twist about the bone that puts the knee / elbow hinge axis normal
     to the plane of the limb (weighted down smoothly as the bend falls from 35 to 12 degrees,
     so noise near a straight limb, where the plane is undefined, cannot flip it);
   - other single-child bodies: smallest rotation from the parent-carried direction (no twist
     of their own); leaf bodies (toes) keep the parent's orientation;
   - twist sharing: a single-child body may turn about its own bone without moving any joint, so
     the twist of the wrist (about the forearm), ankle (about the shin), head (about the neck)
     and chest (about the spine) relative to their parent is shared with the bodies below them
     (forearm pronation, tibial rotation, a spine that twists along its length).
3. Refinement: damped least squares (Levenberg-Marquardt) on all 28 joint positions with the
   Gauss-Newton terms of :func:`hsi_sim.humanoid.kinematics.normal_equations`; every step is
   projected onto the cone joint limits, and a body the projection stopped is held (damped by
   ``AT_LIMIT_DAMPING``) in the steps after, so the bodies free to move take up the error (a
   straight arm whose collar hits its limit is reached by the spine, not left 9 cm short).
   Damping keeps unobservable twists where step 2 put them, so twist stays continuous from
   frame to frame.
Errors are Euclidean distances per joint, metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hsi_sim import skeleton as sk
from hsi_sim.humanoid.kinematics import forward_kinematics, normal_equations
from hsi_sim.humanoid.model import Humanoid
from hsi_sim.humanoid.shape import BodyShape
from hsi_sim.threads import frame_slices, thread_map
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from hsi_sim.rotations import (axis_angle, clamp_angle, continuous_quats, exp_map, matrix_to_quat, normalize,
                               quat_to_matrix, rotation_angle, rotation_between, wahba)

#: bodies whose knee/elbow hinge fixes their twist: body -> (child, grandchild, rest hinge axis)
_HINGED = {
    sk.INDEX["left_hip"]: (sk.INDEX["left_knee"], sk.INDEX["left_ankle"], (0.0, 1.0, 0.0)),
    sk.INDEX["right_hip"]: (sk.INDEX["right_knee"], sk.INDEX["right_ankle"], (0.0, 1.0, 0.0)),
    sk.INDEX["left_shoulder"]: (sk.INDEX["left_elbow"], sk.INDEX["left_wrist"], (0.0, 0.0, -1.0)),
    sk.INDEX["right_shoulder"]: (sk.INDEX["right_elbow"], sk.INDEX["right_wrist"], (0.0, 0.0, 1.0)),
}
#: twist shared up the chain: end body -> ((chain body, fraction of the end's twist it takes), ...)
_TWIST_SHARE = {
    sk.INDEX["spine3"]: ((sk.INDEX["spine2"], 2.0 / 3.0), (sk.INDEX["spine1"], 1.0 / 3.0)),
    sk.INDEX["head"]: ((sk.INDEX["neck"], 0.5),),
    sk.INDEX["left_wrist"]: ((sk.INDEX["left_elbow"], 1.0),),
    sk.INDEX["right_wrist"]: ((sk.INDEX["right_elbow"], 1.0),),
    sk.INDEX["left_ankle"]: ((sk.INDEX["left_knee"], 0.5),),
    sk.INDEX["right_ankle"]: ((sk.INDEX["right_knee"], 0.5),),
}


def _smoothstep(x: np.ndarray, lo: float, hi: float) -> np.ndarray:
    t = np.clip((x - lo) / (hi - lo), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


@dataclass
class RetargetResult:
    """qpos (N, nq), fitted joints (N, 28, 3) and per-joint error (N, 28) in metres."""

    qpos: np.ndarray
    joints: np.ndarray
    error: np.ndarray
    humanoid: Humanoid

    @property
    def mean_error_mm(self) -> float:
        return float(self.error.mean() * 1000.0)

    def per_joint_error_mm(self) -> dict[str, float]:
        """Mean error of each joint over the sequence, millimetres."""
        return {n: float(e) for n, e in zip(sk.NAMES, self.error.mean(axis=0) * 1000.0)}


def noise_level(joints: np.ndarray) -> float:
    """Estimated joint noise (m, per axis) of a sequence (N, 28, 3) from bone-length jitter."""
    lengths = sk.bone_lengths(joints)
    if lengths.shape[0] < 3:
        return 0.0
    return float(np.median(lengths.std(axis=0)) / np.sqrt(2.0))


def smooth_rotations(local: np.ndarray, sigma_frames: float) -> np.ndarray:
    """Gaussian smoothing over time (axis 0) of rotations (N, B, 3, 3) by sign-aligned quaternions."""
    if sigma_frames <= 0 or local.shape[0] < 3:
        return local
    q = continuous_quats(matrix_to_quat(local), axis=0)
    q = gaussian_filter1d(q, sigma_frames, axis=0, mode="nearest")
    return quat_to_matrix(q / np.linalg.norm(q, axis=-1, keepdims=True))


def fit_shape(joints: np.ndarray, base: BodyShape | None = None, rigid_parts: bool = True) -> BodyShape:
    """Body shape fitted to a joint sequence (N, 28, 3).

    Bone lengths: per-bone medians over frames, left and right averaged. With ``rigid_parts``,
    the child offsets of each body with several child joints (pelvis: hips and spine; chest:
    neck and collars; head: eyes; hands: index and ring) are fitted as a rigid set
    (generalized Procrustes: per-frame Wahba rotations, then the mean offsets in the body frame,
    three rounds), turned back onto the base shape's directions, and mirrored left/right; the
    ankle -> toe bone gets the pitch of the data's flat-standing feet (so soles meet the floor)."""
    joints = sk.check_joints(joints).reshape(-1, sk.NUM_JOINTS, 3)
    base = base or BodyShape.default()
    parents = np.array(sk.PARENTS[1:])
    lengths = np.zeros(sk.NUM_JOINTS)
    lengths[1:] = np.median(np.linalg.norm(joints[:, 1:] - joints[:, parents], axis=-1), axis=0)
    mirror = np.array(sk.MIRROR)
    lengths = 0.5 * (lengths + lengths[mirror])
    if np.any(lengths[1:] < 1e-3):
        raise ValueError("some bones have zero length in the joint data (coincident joints); check the joint order")
    shape = base.with_bone_lengths(lengths)
    if not rigid_parts:
        return shape
    offsets = shape.offsets
    for b in range(sk.NUM_BODY_JOINTS):
        kids = list(sk.children(b))
        if len(kids) < 2:
            continue
        observed = joints[:, kids] - joints[:, b, None]  # (N, K, 3)
        est = offsets[kids]
        for _ in range(3):
            rot = wahba(normalize(est), normalize(observed), np.ones(len(kids)))
            est = np.einsum("nji,nkj->ki", rot, observed) / len(observed)  # mean of R^T v
        est = est @ wahba(offsets[kids], est[None], np.ones(len(kids)))[0]  # undo the frame's drift
        offsets[kids] = est
    _fit_foot_pitch(joints, offsets)
    flip = np.array([1.0, -1.0, 1.0])
    offsets = 0.5 * (offsets + offsets[mirror] * flip)
    return shape.with_offsets(offsets)


def _fit_foot_pitch(joints: np.ndarray, offsets: np.ndarray) -> None:
    """Give the ankle -> toe bone the pitch it has when the foot stands flat in the data.

    Stance frames: the toe joint within 1 cm of its 5th-percentile height. The rest pitch is
    the median over them of asin((z_ankle - z_toe) / length), so the humanoid's sole (built
    flat in the rest pose) lies flat on the floor when the clip's foot does. In place."""
    drops = []
    for ankle, toe in zip(sk.ANKLES, sk.TOES):
        z_toe, z_ankle = joints[:, toe, 2], joints[:, ankle, 2]
        stance = z_toe <= np.percentile(z_toe, 5) + 0.01
        drops.append(np.median(z_ankle[stance] - z_toe[stance]) / np.linalg.norm(offsets[toe]))
    drop = float(np.clip(np.mean(drops), 0.0, 0.95))  # one pitch for both feet (they are mirrored)
    for toe in sk.TOES:
        length = float(np.linalg.norm(offsets[toe]))
        horizontal = offsets[toe, :2] / max(np.linalg.norm(offsets[toe, :2]), 1e-9)
        offsets[toe] = np.r_[horizontal * length * np.sqrt(1.0 - drop ** 2), -length * drop]


class Retargeter:
    """Fits humanoid qpos to joint positions for one humanoid shape."""

    #: smoothing (frames) per metre of estimated noise, and its cap
    FRAMES_PER_NOISE = 1.0 / 0.003
    MAX_SMOOTH_FRAMES = 3.0
    #: how far (rad) the refinement may move a rotation from its smoothed start per metre of noise
    PRIOR_RAD = 0.15
    #: damping (m^2/rad^2) of a body's rotation once a refinement step has hit its joint limit: held there
    AT_LIMIT_DAMPING = 1e3

    def __init__(self, humanoid: Humanoid | None = None, iterations: int = 2, damping: float = 1e-3,
                 smoothing: float | None = None) -> None:
        """``smoothing``: Gaussian sigma in frames for the initial rotations; None = from the noise."""
        self.humanoid = humanoid or Humanoid()
        self.smoothing = smoothing
        self.iterations = int(iterations)
        self.damping = float(damping)
        off = self.humanoid.shape.offsets
        self._offsets = off
        self._hinge_rest = {}
        for b, (c, _, axis) in _HINGED.items():
            bone = normalize(off[c])
            h = np.asarray(axis) - np.dot(axis, bone) * bone
            self._hinge_rest[b] = normalize(h)

    # -- step 2 -----------------------------------------------------------------------------
    def initialize(self, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Analytic root positions (N, 3) and local rotations (N, 22, 3, 3)."""
        n = targets.shape[0]
        off = self._offsets
        world = np.empty((n, sk.NUM_BODY_JOINTS, 3, 3))
        for b in range(sk.NUM_BODY_JOINTS):
            kids = sk.children(b)
            parent_rot = np.broadcast_to(np.eye(3), (n, 3, 3)) if b == 0 else world[:, sk.PARENTS[b]]
            if len(kids) >= 2:
                obs = normalize(targets[:, kids] - targets[:, b, None])
                world[:, b] = wahba(normalize(off[list(kids)]), obs, np.ones(len(kids)))
            elif len(kids) == 1:
                c = kids[0]
                carried = normalize(parent_rot @ off[c])
                bone = normalize(targets[:, c] - targets[:, b])
                rot = rotation_between(carried, bone) @ parent_rot
                if b in _HINGED:
                    rot = self._hinge_twist(rot, bone, targets, b)
                world[:, b] = rot
            else:
                world[:, b] = parent_rot
        self._share_twist(world)
        local = world.copy()
        parents = np.array(sk.PARENTS[1: sk.NUM_BODY_JOINTS])
        local[:, 1:] = np.swapaxes(world[:, parents], -1, -2) @ world[:, 1:]
        local = clamp_angle(local, self.humanoid.limits[None, :])
        return targets[:, 0].copy(), local

    def _share_twist(self, world: np.ndarray) -> None:
        """Move part of each end body's twist into the bone rotations of the bodies above it (in place)."""
        for end, chain in _TWIST_SHARE.items():
            parent = sk.PARENTS[end]
            axis = normalize(self._offsets[end])
            q = matrix_to_quat(np.swapaxes(world[:, parent], -1, -2) @ world[:, end])
            twist = 2.0 * np.arctan2(q[:, 1:] @ axis, q[:, 0])
            twist = (twist + np.pi) % (2.0 * np.pi) - np.pi
            for body, fraction in chain:
                kid = next(c for c in sk.children(body))
                bone = normalize(world[:, body] @ self._offsets[kid])
                world[:, body] = axis_angle(bone, fraction * twist) @ world[:, body]

    def _hinge_twist(self, rot: np.ndarray, bone: np.ndarray, targets: np.ndarray, b: int) -> np.ndarray:
        """Twist ``rot`` about ``bone`` so the rest hinge axis lies along the limb-plane normal."""
        c, g, _ = _HINGED[b]
        lower = normalize(targets[:, g] - targets[:, c])
        normal = np.cross(bone, lower)
        sin_bend = np.linalg.norm(normal, axis=-1)
        normal = normal / np.maximum(sin_bend, 1e-12)[:, None]
        hinge = rot @ self._hinge_rest[b]
        phi = np.arctan2(np.sum(np.cross(hinge, normal) * bone, axis=-1), np.sum(hinge * normal, axis=-1))
        weight = _smoothstep(sin_bend, np.sin(np.deg2rad(12.0)), np.sin(np.deg2rad(35.0)))
        return axis_angle(bone, phi * weight) @ rot

    # -- step 3 -----------------------------------------------------------------------------
    def refine(self, targets: np.ndarray, root: np.ndarray, local: np.ndarray,
               prior: float = 0.0, weights: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Damped least-squares iterations on joint positions, projected on the joint limits (a body
        stopped there is held, ``AT_LIMIT_DAMPING``, in the later steps of this call).

        ``prior`` (m^2/rad^2) weighs a pull of every local rotation back to its starting value;
        ``weights`` (N, 28) weigh the joints (1 when None): minimizes
        sum_k w_k |p_k - x_k|^2 + prior * sum_b |log(L_b0^T L_b)|^2."""
        n = targets.shape[0]
        start = local
        eye = self.damping * np.eye(3 + 3 * sk.NUM_BODY_JOINTS)
        eye[3:, 3:] += prior * np.eye(3 * sk.NUM_BODY_JOINTS)
        limits = self.humanoid.limits[None, :]
        held = np.zeros((n, sk.NUM_BODY_JOINTS), bool)  # bodies a step has pushed past their limit
        rows = np.arange(3, 3 + 3 * sk.NUM_BODY_JOINTS)
        for _ in range(self.iterations):
            world, joints = forward_kinematics(self._offsets, root, local)
            hess, grad = normal_equations(joints, targets - joints, weights)
            hess[:, rows, rows] += np.repeat(held, 3, axis=1) * self.AT_LIMIT_DAMPING
            if prior > 0:
                # a world rotation w_b changes only L_b (L_b <- L_b exp(R_b^T w_b)); the pull to L_b0
                # is w_b = R_b log(L_b^T L_b0)
                back = Rotation.from_matrix((np.swapaxes(local, -1, -2) @ start).reshape(-1, 3, 3)).as_rotvec()
                grad[:, 3:] += prior * np.einsum("nbij,nbj->nbi", world, back.reshape(n, -1, 3)).reshape(n, -1)
            step = np.linalg.solve(hess + eye, grad[..., None])[..., 0]
            root = root + step[:, :3]
            w = step[:, 3:].reshape(n, sk.NUM_BODY_JOINTS, 3)
            # a world rotation w of body b's subtree: R_b <- exp(w) R_b, i.e. L_b <- L_b exp(R_b^T w)
            body_w = np.einsum("nbji,nbj->nbi", world, w)
            local = local @ exp_map(body_w)
            held |= rotation_angle(local) > limits
            local = clamp_angle(local, limits)
        return root, local

    def solve(self, targets: np.ndarray, weights: np.ndarray | None = None, rounds: int = 0,
              workers: int = 1) -> RetargetResult:
        """qpos for joint positions (N, 28, 3) (or one pose (28, 3)), with per-joint errors.

        ``weights`` (N, 28): how much each joint counts in the refinement (e.g. a hand that holds or
        touches something, so the played hand is where the generated one is); ``rounds`` more
        refinement passes after the first (each ``iterations`` steps). ``workers`` > 1 refines
        chunks of frames on that many threads (the refinement is per frame: the same result)."""
        targets = sk.check_joints(targets, "joint targets")
        targets = targets.reshape(-1, sk.NUM_JOINTS, 3)
        root, local = self.initialize(targets)
        noise = noise_level(targets)
        sigma = self.smoothing
        if sigma is None:
            sigma = min(self.MAX_SMOOTH_FRAMES, noise * self.FRAMES_PER_NOISE)
        local = smooth_rotations(local, sigma)
        if weights is not None:
            weights = np.broadcast_to(np.asarray(weights, np.float64), targets.shape[:2])

        def refined(frames: slice) -> tuple[np.ndarray, np.ndarray]:
            r, l = root[frames], local[frames]
            for _ in range(1 + int(rounds)):
                r, l = self.refine(targets[frames], r, l, prior=(noise / self.PRIOR_RAD) ** 2,
                                   weights=None if weights is None else weights[frames])
            return r, l

        parts = thread_map(refined, frame_slices(len(targets), workers), workers)
        root, local = np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
        _, fitted = forward_kinematics(self._offsets, root, local)
        qpos = self.humanoid.pose_to_qpos(root, local)
        return RetargetResult(qpos, fitted, np.linalg.norm(fitted - targets, axis=-1), self.humanoid)


def retarget(joints: np.ndarray, fit_scale: bool = True, iterations: int = 2) -> RetargetResult:
    """Fit a humanoid (rebuilt to the sequence's bone lengths when ``fit_scale``) to joints (N, 28, 3)."""
    joints = sk.check_joints(joints)
    humanoid = Humanoid(fit_shape(joints)) if fit_scale else Humanoid()
    return Retargeter(humanoid, iterations=iterations).solve(joints)
