"""Settle: take a synthesized joint sequence out of the static scene with a smooth root offset.

The synthesizers place motion by anchors and floor maps, not by the furniture's shape, so bodies
end up a few centimetres inside seats, beds, shelves and tables. :func:`settle` measures that
on the humanoid's 10,475 skin points (:mod:`hsi_sim.checks.surface`, the metric's own points)
against the scene's signed distance s(x) (:func:`hsi_sim.checks.metrics.scene_sdf`, walls
included, floor not) and moves the body by one offset d_t (3,) per frame (m):

1. Skin points x_n(t) of the default humanoid fitted to the joints, only on frames where some
   bone sample lies within ``REACH`` of the furniture (elsewhere no skin point can be inside).
2. Per solved frame, Gauss-Newton on E(d) = sum_n max(0, tau - s(x_n + w_n d))^2 + mu d^T C d:
   each step solves (sum_v w^2 g g^T + mu C) delta = sum_v w g (tau - s) - mu C d over the
   points v with s < tau (g = grad s by central differences, |g| ~ 1). w_n is how much a point
   moves with the root (1 on the trunk, less down a locked leg or arm, 0 on a locked foot or
   hand); C = diag(1, 1, c_z) with c_z large while standing (pelvis high: feet on the floor
   cannot rise, so standing bodies are moved sideways) and 1 when seated or lying (lift onto
   the cushion).
3. Temporal filter: the per-frame offsets are dilated sign-aware over +-``HOLD`` frames (max of
   the positive parts, min of the negative) and smoothed by a Gaussian (``SIGMA`` frames), so
   the offset is held over a contact and eases in and out; three rounds (solve from the
   smoothed offset, filter again) fill what the blur took off a peak.
4. Applied with locks (:func:`apply_offset`): joints move by d_t; a foot on the floor
   (weight 1 while in contact, eased over ~0.1 s) keeps its ankle and toe and the leg is
   re-solved by two-bone IK (knee toward its old side); a hand on an object (from grasp to
   release, around a touch) keeps its wrist and fingers and the arm is re-solved likewise.
   Bone lengths are kept exactly. A pelvis that would leave a locked foot out of reach is
   lowered until the leg reaches (knee bends by a few degrees).

numpy in, numpy out; the scene enters as its occupancy grid and bounds.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import ndimage

from hsi_sim import skeleton as sk
from hsi_sim.checks.metrics import scene_sdf
from hsi_sim.scene.occupancy import OccupancyGrid

J = sk.INDEX
#: target clearance tau (m) of skin points from the furniture
CLEARANCE = 0.004
#: largest offset (m) the settle may apply
MAX_OFFSET = 0.12
#: regularization mu of the offset (in units of one fully violated point)
MU = 1.0
#: vertical cost c_z while standing (pelvis above STAND_Z), 1 below SEAT_Z, log-blended between
STAND_COST, STAND_Z, SEAT_Z = 1e4, 0.82, 0.70
#: temporal filter: hold (frames each side) and Gaussian sigma (frames)
HOLD, SIGMA = 8, 5.0
ROUNDS, ITERATIONS = 3, 5
#: foot contact heights (m) of the ankle and toe joints; hand lock margin (frames) around a touch
ANKLE_CONTACT, TOE_CONTACT = 0.11, 0.06
TOUCH_HOLD = 8
#: skin points farther than NEAR (m) from the furniture enter the solve one in two (speed)
NEAR = 0.03
#: a foot is freed (slides with the body) where its leg's shin and foot are this deep (depth sum, m)
FREE_DEPTH = 0.02
#: arms: a locked hand stays while shoulder-wrist is within this share of the arm's length
ARM_REACH = 0.98
#: legs: pelvis lowered so that hip-ankle stays within this share of the leg's length
LEG_REACH = 0.995

LEGS = {s: (J[f"{s}_hip"], J[f"{s}_knee"], J[f"{s}_ankle"], (J[f"{s}_ankle"], J[f"{s}_foot"])) for s in ("left", "right")}
ARMS = {s: (J[f"{s}_shoulder"], J[f"{s}_elbow"], J[f"{s}_wrist"], (J[f"{s}_wrist"], J[f"{s}_index1"], J[f"{s}_ring1"]))
        for s in ("left", "right")}
#: how much a skin point of each body moves with the root when its limb is locked (1 if free)
_LOCKED_SHARE = {J["left_hip"]: 0.6, J["right_hip"]: 0.6, J["left_knee"]: 0.25, J["right_knee"]: 0.25,
                 J["left_ankle"]: 0.0, J["right_ankle"]: 0.0, J["left_foot"]: 0.0, J["right_foot"]: 0.0,
                 J["left_shoulder"]: 0.6, J["right_shoulder"]: 0.6, J["left_elbow"]: 0.25, J["right_elbow"]: 0.25,
                 J["left_wrist"]: 0.0, J["right_wrist"]: 0.0}
_LEG_BODIES = {"left": (J["left_hip"], J["left_knee"], J["left_ankle"], J["left_foot"]),
               "right": (J["right_hip"], J["right_knee"], J["right_ankle"], J["right_foot"])}
_ARM_BODIES = {"left": (J["left_shoulder"], J["left_elbow"], J["left_wrist"]),
               "right": (J["right_shoulder"], J["right_elbow"], J["right_wrist"])}
_BONE_SAMPLES = np.linspace(0.0, 1.0, 5)


@dataclass(frozen=True)
class Settled:
    """Result of :func:`settle`: ``joints`` (T, 28, 3) m, ``offset`` (T, 3) m applied to the
    root, ``solved`` (T,) frames whose skin was near the furniture."""

    joints: np.ndarray
    offset: np.ndarray
    solved: np.ndarray


@lru_cache(maxsize=1)
def _skin():
    """(retargeter, surface points, sample body (K,), reach R (22,)): R_b = largest distance (m)
    of a skin point of body b from b's own bone samples in the rest pose, so where all of them
    are farther than R_b from the furniture none of b's skin is inside it."""
    from hsi_sim.checks.surface import sample_surface
    from hsi_sim.corpus.keyposes import _retargeter

    r = _retargeter()
    surface = sample_surface(r.humanoid)
    rest = r.humanoid.shape.rest
    samples = _bone_points(rest[None])[0]
    owner = _sample_bodies()
    reach = np.zeros(sk.NUM_BODY_JOINTS)
    for b in range(sk.NUM_BODY_JOINTS):
        x = surface.local[surface.body == b] + rest[b]
        if len(x):
            reach[b] = np.linalg.norm(x[:, None] - samples[owner == b][None], axis=-1).min(axis=1).max()
    return r, surface, reach


def _sample_bodies() -> np.ndarray:
    """The body (K,) each of :func:`_bone_points`' samples belongs to (a bone's parent body)."""
    bones = np.repeat(np.array(sk.PARENTS[1:]), len(_BONE_SAMPLES))
    return np.concatenate([bones, np.arange(sk.NUM_BODY_JOINTS)])


def _bone_points(joints: np.ndarray) -> np.ndarray:
    """Points (T, K, 3) along every bone (5 per bone, ends included), then the 22 body joints,
    of joints (T, 28, 3)."""
    parents = np.array(sk.PARENTS[1:])
    a, b = joints[:, parents], joints[:, 1:]
    pts = a[:, :, None] + _BONE_SAMPLES[None, None, :, None] * (b - a)[:, :, None]
    return np.concatenate([pts.reshape(len(joints), -1, 3), joints[:, :sk.NUM_BODY_JOINTS]], axis=1)


def foot_locks(joints: np.ndarray) -> np.ndarray:
    """Lock weights (T, 2) (left, right) of the feet: 1 while the ankle is below ANKLE_CONTACT or
    the toe below TOE_CONTACT (m), eased to 0 over ~2 frames outside (min(1, 2 G_2 * contact))."""
    out = np.empty((len(joints), 2))
    for k, side in enumerate(("left", "right")):
        ankle, toe = J[f"{side}_ankle"], J[f"{side}_foot"]
        contact = (joints[:, ankle, 2] < ANKLE_CONTACT) | (joints[:, toe, 2] < TOE_CONTACT)
        out[:, k] = np.minimum(1.0, 2.0 * ndimage.gaussian_filter1d(contact.astype(float), 2.0, mode="nearest"))
    return out


def hand_locks(frames: int, intervals: dict[str, list[tuple[int, int]]], ease: float = 5.0) -> np.ndarray:
    """Lock weights (T, 2) (left, right) of the hands: 1 on the frames [a, b] of each interval
    of that hand (an object held, a touch), eased to 0 over ~``ease`` frames outside."""
    out = np.zeros((frames, 2))
    for k, side in enumerate(("left", "right")):
        raw = np.zeros(frames)
        for a, b in intervals.get(side, []):
            raw[max(a, 0): min(b + 1, frames)] = 1.0
        out[:, k] = np.minimum(1.0, 2.0 * ndimage.gaussian_filter1d(raw, ease, mode="nearest"))
    return out


def _vertical_cost(pelvis_z: np.ndarray) -> np.ndarray:
    """c_z (T,): STAND_COST above STAND_Z, 1 below SEAT_Z, log-linear in between."""
    s = np.clip((pelvis_z - SEAT_Z) / (STAND_Z - SEAT_Z), 0.0, 1.0)
    return np.exp(s * np.log(STAND_COST))


def _sdf(grid: OccupancyGrid, bounds: np.ndarray, p: np.ndarray) -> np.ndarray:
    """:func:`hsi_sim.checks.metrics.scene_sdf` of points (n, 3) (same values, fewer copies)."""
    x0, y0, x1, y1 = (float(b) for b in bounds)
    walls = np.minimum(np.minimum(p[:, 0] - x0, x1 - p[:, 0]), np.minimum(p[:, 1] - y0, y1 - p[:, 1]))
    return np.minimum(grid.signed_distance(p), walls)


def _sdf_grad(grid: OccupancyGrid, bounds: np.ndarray, p: np.ndarray, h: float = 0.01) -> np.ndarray:
    """Unit gradients (n, 3) of the scene SDF at points (n, 3), central differences of step h (m)."""
    offsets = np.concatenate([np.eye(3), -np.eye(3)]) * h
    vals = _sdf(grid, bounds, (p[:, None, :] + offsets[None]).reshape(-1, 3)).reshape(-1, 6)
    g = (vals[:, :3] - vals[:, 3:]) / (2 * h)
    return g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-9)


def arm_balls(joints: np.ndarray, hands: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where a locked hand can stay reached: d must lie in the ball of centre c = wrist -
    shoulder (T, 2, 3) and radius r (T, 2) = ARM_REACH x arm length (m) (|shoulder + d - wrist|
    <= r); r = inf for hands that are not locked (weight <= 1/2)."""
    c = np.empty((len(joints), 2, 3))
    r = np.empty((len(joints), 2))
    for k, (sh, el, wr, _) in enumerate(ARMS.values()):
        c[:, k] = joints[:, wr] - joints[:, sh]
        length = np.linalg.norm(joints[:, el] - joints[:, sh], axis=1) + np.linalg.norm(joints[:, wr] - joints[:, el], axis=1)
        r[:, k] = np.where(hands[:, k] > 0.5, np.maximum(ARM_REACH * length, np.linalg.norm(c[:, k], axis=1)), np.inf)
    return c, r


def constrain(d: np.ndarray, centre: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Offsets (F, 3) limited to |d| <= MAX_OFFSET and projected into the arm balls (F, 2, 3),
    (F, 2) of :func:`arm_balls` (alternating projections; exact for one locked hand)."""
    d = d * np.minimum(1.0, MAX_OFFSET / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12))
    for _ in range(3):
        for k in range(2):
            rel = d - centre[:, k]
            n = np.linalg.norm(rel, axis=1, keepdims=True)
            out = n[:, 0] > radius[:, k]
            d[out] = centre[out, k] + rel[out] * (radius[out, k, None] / n[out])
    return d


def solve_offsets(points: np.ndarray, frame: np.ndarray, weight: np.ndarray, cost_z: np.ndarray, init: np.ndarray,
                  grid: OccupancyGrid, bounds: np.ndarray, centre: np.ndarray, radius: np.ndarray,
                  iterations: int = ITERATIONS) -> np.ndarray:
    """Per-frame offsets (F, 3) minimizing E(d) of the module docstring (step 2), each step
    followed by :func:`constrain`.

    ``points`` (n, 3) skin points near the furniture, ``frame`` (n,) their frame in 0..F-1,
    ``weight`` (n, 3) per-axis w_n (a point moves by w_n * d), ``cost_z`` (F,) c_z, ``init`` (F, 3) the starting offsets,
    ``centre``, ``radius`` the arm balls (F, 2, 3), (F, 2)."""
    d = np.array(init, dtype=np.float64)
    nf = len(d)
    creg = np.zeros((nf, 3, 3))
    creg[:, 0, 0] = creg[:, 1, 1] = MU
    creg[:, 2, 2] = MU * cost_z
    # lazy evaluation: s is 1-Lipschitz, so s(x + w d) >= s(x + w d_e) - w |d - d_e| with d_e the
    # offset at a point's last evaluation; only points whose bound is below tau are evaluated
    s = np.full(len(points), -np.inf)
    d_eval = np.zeros((len(points), 3))
    for _ in range(iterations):
        stale = s - np.linalg.norm(weight * (d[frame] - d_eval), axis=1) < CLEARANCE
        if stale.any():
            d_eval[stale] = d[frame[stale]]
            s[stale] = _sdf(grid, bounds, points[stale] + weight[stale] * d_eval[stale])
        v = stale & (s < CLEARANCE)
        if not v.any():
            break
        p = points[v] + weight[v] * d[frame[v]]
        fv, wv = frame[v], weight[v]
        g = _sdf_grad(grid, bounds, p) * wv
        a = np.zeros((nf, 3, 3))
        np.add.at(a, fv, g[:, :, None] * g[:, None, :])
        b = np.zeros((nf, 3))
        np.add.at(b, fv, g * (CLEARANCE - s[v])[:, None])
        b -= np.einsum("fij,fj->fi", creg, d)
        d = constrain(d + np.linalg.solve(a + creg, b[..., None])[..., 0], centre, radius)
    return d


def smooth_offsets(d: np.ndarray, hold: int = HOLD, sigma: float = SIGMA) -> np.ndarray:
    """Temporal filter (T, 3) of offsets (T, 3): per axis max-filter of the positive part plus
    min-filter of the negative part over 2 hold + 1 frames, then a Gaussian of ``sigma`` frames."""
    size = 2 * hold + 1
    env = (ndimage.maximum_filter1d(np.maximum(d, 0.0), size, axis=0, mode="nearest")
           + ndimage.minimum_filter1d(np.minimum(d, 0.0), size, axis=0, mode="nearest"))
    return ndimage.gaussian_filter1d(env, sigma, axis=0, mode="nearest")


def _two_bone_joints(base: np.ndarray, end: np.ndarray, mid_old: np.ndarray, base_old: np.ndarray,
                     end_old: np.ndarray, l1: float, l2: float) -> np.ndarray:
    """Middle joint (T, 3) of a chain base -> mid -> end with bone lengths l1, l2 (m), bending to
    the side the old middle joint bent to (its offset from the old base-end line)."""
    u = end - base
    dist = np.linalg.norm(u, axis=1)
    u = u / np.maximum(dist, 1e-9)[:, None]
    dist = np.clip(dist, abs(l1 - l2) + 1e-6, (l1 + l2) * (1 - 1e-9))
    axis = end_old - base_old
    axis = axis / np.maximum(np.linalg.norm(axis, axis=1, keepdims=True), 1e-9)
    pole = mid_old - base_old
    pole = pole - np.sum(pole * axis, axis=1, keepdims=True) * axis
    pole = pole - np.sum(pole * u, axis=1, keepdims=True) * u
    n = np.linalg.norm(pole, axis=1, keepdims=True)
    fallback = mid_old - base_old - np.sum((mid_old - base_old) * u, axis=1, keepdims=True) * u
    pole = np.where(n > 1e-6, pole / np.maximum(n, 1e-12), fallback / np.maximum(np.linalg.norm(fallback, axis=1, keepdims=True), 1e-12))
    cos_a = np.clip((l1 * l1 + dist * dist - l2 * l2) / (2 * l1 * dist), -1.0, 1.0)
    sin_a = np.sqrt(1 - cos_a * cos_a)
    return base + l1 * (cos_a[:, None] * u + sin_a[:, None] * pole)


def apply_offset(joints: np.ndarray, offset: np.ndarray, feet: np.ndarray, hands: np.ndarray,
                 free: np.ndarray | None = None) -> np.ndarray:
    """Joints (T, 28, 3) moved by ``offset`` (T, 3) m with the feet and hands locked by weights
    ``feet`` / ``hands`` (T, 2) (step 4 of the module docstring). The offset is first lowered
    where a locked foot would be out of the leg's reach."""
    j = np.asarray(joints, dtype=np.float64)
    d = np.array(offset, dtype=np.float64)
    free = np.zeros_like(feet) if free is None else free

    def foot_shift(k: int) -> np.ndarray:  # (1 - c) d + c f (d_x, d_y, 0)
        c, f = feet[:, k, None], free[:, k, None]
        return (1.0 - c) * d + c * f * d * np.array([1.0, 1.0, 0.0])

    for k, (hip, knee, ankle, _) in enumerate(LEGS.values()):
        length = np.linalg.norm(j[:, knee] - j[:, hip], axis=1) + np.linalg.norm(j[:, ankle] - j[:, knee], axis=1)
        reach = np.maximum(np.linalg.norm(j[:, ankle] - j[:, hip], axis=1), LEG_REACH * length)
        rel = j[:, hip] + d - (j[:, ankle] + foot_shift(k))
        h2 = np.sum(rel[:, :2] ** 2, axis=1)
        too_far = np.linalg.norm(rel, axis=1) > reach
        vz = np.sqrt(np.maximum(reach ** 2 - h2, 0.0))
        drop = np.where(too_far & (rel[:, 2] > 0), vz - rel[:, 2], 0.0) * feet[:, k]
        d[:, 2] += np.minimum(drop, 0.0)
    out = j + d[:, None, :]
    for k, (hip, knee, ankle, ends) in enumerate(LEGS.values()):
        keep = foot_shift(k)
        end_new = j[:, ankle] + keep
        l1 = float(np.median(np.linalg.norm(j[:, knee] - j[:, hip], axis=1)))
        l2 = float(np.median(np.linalg.norm(j[:, ankle] - j[:, knee], axis=1)))
        out[:, knee] = _two_bone_joints(out[:, hip], end_new, j[:, knee], j[:, hip], j[:, ankle], l1, l2)
        for e in ends:
            out[:, e] = j[:, e] + keep
    for k, (sh, el, wr, ends) in enumerate(ARMS.values()):
        keep = (1.0 - hands[:, k, None]) * d
        locked = hands[:, k] > 0
        if not locked.any():
            continue
        l1 = float(np.median(np.linalg.norm(j[:, el] - j[:, sh], axis=1)))
        l2 = float(np.median(np.linalg.norm(j[:, wr] - j[:, el], axis=1)))
        end_new = j[locked, wr] + keep[locked]
        elbow = _two_bone_joints(out[locked, sh], end_new, j[locked, el], j[locked, sh], j[locked, wr], l1, l2)
        # where the hand is out of reach the wrist lands at the clamped end: the hand follows it
        wrist = elbow + l2 * _unit(end_new - elbow)
        shift = wrist - j[locked, wr]
        out[locked, el] = elbow
        for e in ends:
            out[locked, e] = j[locked, e] + shift
    return out


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _point_weights(body: np.ndarray, feet: np.ndarray, free: np.ndarray, hands: np.ndarray) -> np.ndarray:
    """Per-axis weights W (n, 3) of skin points on bodies ``body`` (n,) with lock weights
    ``feet``, ``free`` and ``hands`` (n, 2) of their frames: a point moves by W * d. On a limb
    body with share a (_LOCKED_SHARE): arms 1 - h (1 - a); legs, with c the contact and f the
    freed weight, 1 - c (1 - f) (1 - a) in x, y and 1 - c (1 - a) in z (a freed foot slides but
    stays on the floor)."""
    w = np.ones((len(body), 3))
    for k, side in enumerate(("left", "right")):
        for b in _ARM_BODIES[side]:
            m = body == b
            w[m] = (1.0 - hands[m, k] * (1.0 - _LOCKED_SHARE[b]))[:, None]
        for b in _LEG_BODIES[side]:
            m = body == b
            a, c, f = _LOCKED_SHARE[b], feet[m, k], free[m, k]
            w[m, :2] = (1.0 - c * (1.0 - f) * (1.0 - a))[:, None]
            w[m, 2] = 1.0 - c * (1.0 - a)
    return w


def _leg_penetration(x: np.ndarray, s: np.ndarray, body: np.ndarray) -> np.ndarray:
    """Depth sums (F, 2) (m) of each leg's shin and foot skin points, sdf ``s`` (F, N)."""
    depth = np.maximum(-s, 0.0)
    out = np.zeros((len(s), 2))
    for k, side in enumerate(("left", "right")):
        out[:, k] = depth[:, np.isin(body, _LEG_BODIES[side][1:])].sum(axis=1)
    return out


def settle(joints: np.ndarray, grid: OccupancyGrid, bounds: np.ndarray,
           hand_intervals: dict[str, list[tuple[int, int]]] | None = None, stride: int = 2,
           chunk: int = 256) -> Settled:
    """Joints (T, 28, 3) with their scene penetration removed by a smooth root offset (module
    docstring). ``hand_intervals``: per hand ("left"/"right"), inclusive frame ranges where it
    must stay put (holding an object, touching furniture). Skin is evaluated on every
    ``stride``-th frame (offsets interpolated between)."""
    from hsi_sim.checks.surface import world_points

    retargeter, surface, reach = _skin()
    j = np.asarray(joints, dtype=np.float64)
    t = len(j)
    feet = foot_locks(j)
    hands = hand_locks(t, hand_intervals or {})
    bone_sdf = scene_sdf(grid, bounds, _bone_points(j))
    owner = _sample_bodies()
    body_near = np.stack([bone_sdf[:, owner == b].min(axis=1) for b in range(sk.NUM_BODY_JOINTS)], axis=1)
    body_near = body_near < reach + MAX_OFFSET + CLEARANCE  # (T, 22)
    near = ndimage.binary_dilation(body_near.any(axis=1), iterations=HOLD + int(3 * SIGMA))
    solved = np.zeros(t, dtype=bool)
    solved[::stride] = True
    solved &= near
    idx = np.flatnonzero(solved)
    if len(idx) == 0:
        return Settled(j.copy(), np.zeros((t, 3)), solved)
    # near skin points of the solved frames, in compact form
    pts, frm, bod = [], [], []
    leg_pen = np.zeros((len(idx), 2))
    for a in range(0, len(idx), chunk):
        sel = idx[a: a + chunk]
        res = retargeter.solve(j[sel])
        x = world_points(surface, res.humanoid, res.qpos)
        look = body_near[sel][:, surface.body]
        s = np.full(look.shape, np.inf)
        s[look] = _sdf(grid, bounds, x[look])
        leg_pen[a: a + len(sel)] = _leg_penetration(x, s, surface.body)
        keep = s < MAX_OFFSET + CLEARANCE
        keep[:, 1::2] &= s[:, 1::2] < NEAR  # every other point farther than NEAR is left out
        f, n = np.nonzero(keep)
        pts.append(x[f, n].astype(np.float64))
        frm.append(f + a)
        bod.append(surface.body[n])
    points, frame, body = np.concatenate(pts), np.concatenate(frm), np.concatenate(bod)
    free = free_feet(leg_pen, idx, t)
    weight = _point_weights(body, feet[idx][frame], free[idx][frame], hands[idx][frame])
    cost_z = _vertical_cost(j[idx, sk.PELVIS, 2])
    centre, radius = arm_balls(j, hands)
    full = np.zeros((t, 3))
    d_solved = np.zeros((len(idx), 3))
    for _ in range(ROUNDS):
        d_solved = solve_offsets(points, frame, weight, cost_z, d_solved, grid, bounds, centre[idx], radius[idx])
        raw = np.zeros((t, 3))
        raw[idx] = d_solved
        if stride > 1:  # fill the frames between solved ones
            for ax in range(3):
                raw[:, ax] = np.interp(np.arange(t), idx, d_solved[:, ax], left=0.0, right=0.0) * near
        full = constrain(smooth_offsets(raw), centre, radius)
        d_solved = full[idx]
    return Settled(apply_offset(j, full, feet, hands, free), full, solved)


def free_feet(leg_pen: np.ndarray, idx: np.ndarray, frames: int) -> np.ndarray:
    """Freed weights (T, 2) of the feet: 1 around frames (solved frames ``idx``) whose shin or foot
    is inside the furniture by more than FREE_DEPTH (depth sum, m), held over +-HOLD frames
    and eased like the offset, so such a foot slides out with the body instead of holding it in."""
    raw = np.zeros((frames, 2))
    hit = leg_pen > FREE_DEPTH
    for k in range(2):
        raw[idx[hit[:, k]], k] = 1.0
    size = 2 * HOLD + 1 + 2 * (int(np.max(np.diff(idx))) if len(idx) > 1 else 1)
    env = ndimage.maximum_filter1d(raw, min(size, 2 * HOLD + 5), axis=0)
    return np.minimum(1.0, 2.0 * ndimage.gaussian_filter1d(env, SIGMA, axis=0, mode="nearest"))
