"""Hand-penetration guidance: in the last denoising steps, push hand joints out of furniture.

For each predicted hand joint p (wrists, index and ring knuckles, fingertips sites) with scene
signed distance d(p) < 0 (``checks.metrics.scene_sdf``: static scene and walls, m), move it by
−d(p) · n(p) + ``margin`` · n(p), n = ∇d / |∇d| (central differences, h = 2 cm): onto the surface
along the outward normal (DESIGN.md's rule, with the SDF gradient as the mean outward normal of
the nearest surface). Works on the sampler's normalized x0 prediction of one window whose
canonical frame is (``origin``, ``yaw``)."""

from __future__ import annotations

from typing import Self

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from hsi_sim import skeleton as sk
from hsi_sim.checks.metrics import scene_sdf
from hsi_sim.scene.occupancy import OccupancyGrid

HAND_JOINTS = tuple(sk.INDEX[n] for n in ("left_wrist", "right_wrist", "left_index1", "right_index1",
                                          "left_ring1", "right_ring1"))


def sdf_and_normal(grid: OccupancyGrid, bounds: np.ndarray, p: np.ndarray, h: float = 0.02
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Scene signed distance d (n,) m and unit outward normals (n, 3) (∇d by central differences,
    step ``h`` m) at world points p (n, 3)."""
    d = scene_sdf(grid, bounds, p)
    grad = np.stack([(scene_sdf(grid, bounds, p + o) - scene_sdf(grid, bounds, p - o)) / (2 * h)
                     for o in np.eye(3) * h], axis=-1)
    norm = np.linalg.norm(grad, axis=-1, keepdims=True)
    return d, np.where(norm > 1e-9, grad / np.maximum(norm, 1e-9), 0.0)


class _WindowEdit:
    """What every guide shares: the sampler's normalized x0 (B, W, 28 · 3) <-> canonical joints (B, W, 28, 3) m."""

    def __init__(self, mean: np.ndarray, std: np.ndarray) -> None:
        self.mean, self.std = np.asarray(mean, np.float32), np.asarray(std, np.float32)

    def _motion(self, x0: torch.Tensor) -> np.ndarray:
        b, w, _ = x0.shape
        return x0.detach().numpy().reshape(b, w, sk.NUM_JOINTS, 3) * self.std + self.mean

    def _x0(self, motion: np.ndarray, like: torch.Tensor) -> torch.Tensor:
        return torch.as_tensor(((motion - self.mean) / self.std).reshape(like.shape), dtype=like.dtype)


class _SceneEdit(_WindowEdit):
    """A guide that reads the scene: its occupancy grid and bounds, and the canonical frame (origin,
    yaw) of the window about to be sampled, set by :meth:`frame`."""

    def __init__(self, grid: OccupancyGrid, bounds: np.ndarray, mean: np.ndarray, std: np.ndarray) -> None:
        super().__init__(mean, std)
        self.grid, self.bounds = grid, np.asarray(bounds, np.float64)
        self.origin, self.yaw = np.zeros(3), 0.0

    def frame(self, origin: np.ndarray, yaw: float) -> Self:
        """Set the canonical frame of the window about to be sampled."""
        self.origin, self.yaw = np.asarray(origin, np.float64), float(yaw)
        return self


def smooth_keeping_peaks(raw: np.ndarray, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """(Gaussian-smoothed ``raw`` over its first axis (σ = ``sigma`` frames), the kernel's frame
    indices): per-frame values (F,) or vectors (F, c) eased in and out over the window."""
    k = np.arange(len(raw))
    kernel = np.exp(-0.5 * ((k[:, None] - k[None, :]) / sigma) ** 2)
    return (kernel / kernel.sum(axis=1, keepdims=True)) @ raw, k


class HandGuidance(_SceneEdit):
    def __init__(self, grid: OccupancyGrid, bounds: np.ndarray, mean: np.ndarray, std: np.ndarray,
                 margin: float = 0.005, step: float = 0.02) -> None:
        super().__init__(grid, bounds, mean, std)
        self.margin, self.h = float(margin), float(step)
        self.moved = 0  # hand joints moved so far (a count for the episode record)

    def sdf_and_normal(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """d (n,) and unit outward normals (n, 3) at world points (n, 3)."""
        return sdf_and_normal(self.grid, self.bounds, p, self.h)

    def __call__(self, x0: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        b, w, _ = x0.shape
        motion = self._motion(x0)
        hands = motion[:, :, HAND_JOINTS]  # (b, w, k, 3) canonical
        world = sk.from_frame(hands.reshape(b, 1, -1, 3), np.broadcast_to(self.origin, (b, 3)), np.full(b, self.yaw))
        flat = world.reshape(-1, 3)
        d, n = self.sdf_and_normal(flat)
        inside = d < 0
        if not inside.any():
            return x0
        self.moved += int(inside.sum())
        flat = flat + np.where(inside[:, None], (self.margin - d)[:, None] * n, 0.0)
        back = sk.to_frame(flat.reshape(b, 1, -1, 3), np.broadcast_to(self.origin, (b, 3)), np.full(b, self.yaw))[:, 0]
        motion[:, :, HAND_JOINTS] = back.reshape(b, w, len(HAND_JOINTS), 3)
        return self._x0(motion, x0)


HAND_CHAINS = {side: tuple(sk.INDEX[f"{side}_{n}"] for n in ("wrist", "index1", "ring1"))
               + tuple(j for j, name in enumerate(sk.NAMES) if name.startswith(f"{side}_") and "finger" in name)
               for side in ("left", "right")}


def _descendants(j: int) -> list[int]:
    out, todo = [], list(sk.children(j))
    while todo:
        c = todo.pop()
        out.append(c)
        todo.extend(sk.children(c))
    return sorted(out)


UPPER_BODY = tuple(_descendants(sk.INDEX["spine1"]))  # what a lean turns about spine1
MAX_LEAN = 0.6  # rad: the most a reach leans the upper body


def arm_reach(pose: np.ndarray, side: str, knuckle: np.ndarray, reach: float = 0.98) -> np.ndarray:
    """``pose`` (28, 3) with the ``side`` index knuckle moved to ``knuckle`` (3,) the way a body
    does it, keeping every bone length: the hand moves rigidly (wrist, knuckles, fingers); when the
    wrist would be farther from the shoulder than ``reach`` · (upper arm + forearm), the upper body
    leans towards it first (a rotation about spine1 about the horizontal axis across the way, at
    most ``MAX_LEAN``); then a two-bone IK places the elbow in the plane of shoulder, wrist and the
    old elbow. A knuckle out of reach even so is left as near as the arm gets."""
    out = np.asarray(pose, np.float64).copy()
    s_, e_, w_ = (sk.INDEX[f"{side}_{n}"] for n in ("shoulder", "elbow", "wrist"))
    hand = list(HAND_CHAINS[side])
    k_ = sk.INDEX[f"{side}_index1"]
    upper = float(np.linalg.norm(out[e_] - out[s_]))
    fore = float(np.linalg.norm(out[w_] - out[e_]))
    wrist = np.asarray(knuckle, np.float64) - (out[k_] - out[w_])
    # lean the upper body when the wrist is out of the arm's reach
    pivot = out[sk.INDEX["spine1"]].copy()
    for _ in range(8):
        gap = float(np.linalg.norm(wrist - out[s_])) - reach * (upper + fore)
        way = wrist[:2] - pivot[:2]
        if gap <= 1e-4 or np.linalg.norm(way) < 1e-6:
            break
        axis = np.cross([0.0, 0.0, 1.0], np.r_[way / np.linalg.norm(way), 0.0])
        radius = float(np.linalg.norm(out[s_] - pivot))
        angle = min(gap / max(radius, 1e-6), MAX_LEAN - _lean(pose, out))
        if angle <= 1e-6:
            break
        r = Rotation.from_rotvec(axis / np.linalg.norm(axis) * angle).as_matrix()
        idx = list(UPPER_BODY)
        out[idx] = (out[idx] - pivot) @ r.T + pivot
        wrist = np.asarray(knuckle, np.float64) - (out[k_] - out[w_])
    wrist, elbow = two_bone(out[s_], wrist, out[e_], upper, fore)  # shoulder fixed
    out[hand] += wrist - out[w_]
    out[e_] = elbow
    return out


def two_bone(base: np.ndarray, end: np.ndarray, mid_old: np.ndarray, upper: float, lower: float
             ) -> tuple[np.ndarray, np.ndarray]:
    """(end, middle joint) (3,), (3,) of a chain base -> middle -> end with bone lengths ``upper``,
    ``lower`` (m): the end as near ``end`` as the chain reaches, the middle joint in the plane of base,
    end and ``mid_old`` (the way it bent before)."""
    d_vec = np.asarray(end, np.float64) - base
    d = float(np.linalg.norm(d_vec))
    dirn = d_vec / max(d, 1e-9)
    d_ok = float(np.clip(d, abs(upper - lower) + 1e-4, upper + lower - 1e-4))
    along = (upper ** 2 - lower ** 2 + d_ok ** 2) / (2.0 * d_ok)
    height = float(np.sqrt(max(upper ** 2 - along ** 2, 0.0)))
    pole = mid_old - base
    pole = pole - (pole @ dirn) * dirn
    if np.linalg.norm(pole) < 1e-6:
        pole = np.cross(dirn, [0.0, 0.0, 1.0])
        pole = pole if np.linalg.norm(pole) > 1e-6 else np.array([1.0, 0.0, 0.0])
    pole = pole / np.linalg.norm(pole)
    return base + dirn * d_ok, base + dirn * along + pole * height


def leg_reach(pose: np.ndarray, side: str, ankle: np.ndarray) -> np.ndarray:
    """``pose`` (28, 3) with the ``side`` ankle moved to ``ankle`` (3,) keeping every bone length: the
    foot moves with it rigidly, the hip stays, the knee bends in the plane it bent in (two-bone IK)."""
    out = np.asarray(pose, np.float64).copy()
    h_, k_, a_, f_ = (sk.INDEX[f"{side}_{n}"] for n in ("hip", "knee", "ankle", "foot"))
    thigh, shin = float(np.linalg.norm(out[k_] - out[h_])), float(np.linalg.norm(out[a_] - out[k_]))
    new_ankle, knee = two_bone(out[h_], ankle, out[k_], thigh, shin)
    out[f_] += new_ankle - out[a_]
    out[a_], out[k_] = new_ankle, knee
    return out


def _lean(before: np.ndarray, after: np.ndarray) -> float:
    """The angle (rad) spine1 -> neck turned between two poses."""
    i, n = sk.INDEX["spine1"], sk.INDEX["neck"]
    a, b = before[n] - before[i], after[n] - after[i]
    return float(np.arccos(np.clip(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)), -1.0, 1.0)))


class ReachGuidance(_WindowEdit):
    """Goal guidance for reach and release stages, in the last denoising steps.

    With the predicted index knuckle's closest approach to the ``target`` (world, m) at frame k*
    and distance d* ≤ ``radius``, the hand joints of frame k are moved by w_k (target − p_k*),
    w_k = exp(−((k − k*) / σ)²) (σ = ``sigma`` frames, w = 1 after k* while the stage holds the
    contact), so the predicted reach ends on the target; the arm follows the moved hand with bone
    lengths kept (:func:`arm_reach`: the upper body leans when the target is beyond the arm, a
    two-bone IK bends the elbow). A prediction that does not come within ``radius`` is left alone
    (the stage decides)."""

    def __init__(self, mean: np.ndarray, std: np.ndarray, radius: float = 0.65, sigma: float = 2.0,
                 history: int = 2) -> None:
        super().__init__(mean, std)
        self.radius, self.sigma, self.history = float(radius), float(sigma), int(history)
        self.origin, self.yaw, self.target, self.hand = np.zeros(3), 0.0, None, "right"

    def frame(self, origin: np.ndarray, yaw: float, target: np.ndarray | None, hand: str) -> "ReachGuidance":
        self.origin, self.yaw, self.hand = np.asarray(origin, np.float64), float(yaw), hand
        self.target = None if target is None else sk.to_frame(np.asarray(target, np.float64)[None, None],
                                                              self.origin, self.yaw)[0, 0]
        return self

    def __call__(self, x0: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        if self.target is None:
            return x0
        b, w, _ = x0.shape
        motion = self._motion(x0)
        finger = motion[:, self.history:, sk.INDEX[f"{self.hand}_index1"]]  # (b, w - h, 3) canonical
        d = np.linalg.norm(finger - self.target, axis=-1)
        k = np.argmin(d, axis=1)
        for i in range(b):
            if d[i, k[i]] > self.radius:
                continue
            shift = self.target - finger[i, k[i]]
            frames = np.arange(w - self.history)
            weight = np.where(frames <= k[i], np.exp(-((frames - k[i]) / self.sigma) ** 2),
                              np.exp(-((frames - k[i]) / (3 * self.sigma)) ** 2))
            for f in np.flatnonzero(weight > 1e-3):
                pose = motion[i, self.history + f]
                motion[i, self.history + f] = arm_reach(pose, self.hand, finger[i, f] + weight[f] * shift)
        return self._x0(motion, x0)


#: the body as spheres for BodyGuidance: (joint a, joint b, radius m) centred at the midpoint of a-b
#: (a == b: at the joint) — trunk, head, thighs, knees, shins, feet, upper arms, elbows, forearms
BODY_SPHERES: tuple[tuple[int, int, float], ...] = tuple(
    (sk.INDEX[a], sk.INDEX[b], r) for a, b, r in (
        ("pelvis", "pelvis", 0.11), ("spine1", "spine1", 0.11), ("spine2", "spine2", 0.11),
        ("spine3", "spine3", 0.12), ("neck", "neck", 0.06), ("head", "head", 0.10),
        ("left_hip", "left_knee", 0.075), ("right_hip", "right_knee", 0.075),
        ("left_knee", "left_knee", 0.06), ("right_knee", "right_knee", 0.06),
        ("left_knee", "left_ankle", 0.055), ("right_knee", "right_ankle", 0.055),
        ("left_ankle", "left_foot", 0.045), ("right_ankle", "right_foot", 0.045),
        ("left_shoulder", "left_elbow", 0.05), ("right_shoulder", "right_elbow", 0.05),
        ("left_elbow", "left_elbow", 0.045), ("right_elbow", "right_elbow", 0.045),
        ("left_elbow", "left_wrist", 0.04), ("right_elbow", "right_wrist", 0.04)))


class BodyGuidance(_SceneEdit):
    """Whole-body scene-penetration guidance for standing stages, in the last denoising steps.

    The body is a set of spheres (``BODY_SPHERES``: centre c_i from the predicted joints, radius
    r_i). Each one with depth e_i = r_i − d(c_i) > 0 (scene SDF, floor excluded) asks for the
    horizontal shift (e_i + ``margin``) n_xy / |n_xy|² (n = ∇d / |∇d| there; none when |n_xy| < 0.3);
    frame k moves by their e-weighted mean s_k (at most ``max_step`` m), repeated ``rounds`` times
    from the shifted body; the shifts are
    smoothed over the window (Gaussian, σ = ``sigma`` frames, each one kept at least as large as
    its own) and ramped in over ``ramp`` frames after the history, and every joint of frame k moves
    by s_k: the body steps around furniture instead of through it. Hands are HandGuidance's."""

    def __init__(self, grid: OccupancyGrid, bounds: np.ndarray, mean: np.ndarray, std: np.ndarray,
                 history: int = 2, margin: float = 0.01, sigma: float = 1.5, ramp: int = 3,
                 rounds: int = 4, max_step: float = 0.15) -> None:
        super().__init__(grid, bounds, mean, std)
        self.rounds, self.max_step = int(rounds), float(max_step)
        self.history, self.margin, self.sigma, self.ramp = int(history), float(margin), float(sigma), int(ramp)
        a, b, r = (np.array(v) for v in zip(*BODY_SPHERES))
        self._a, self._b, self._r = a.astype(int), b.astype(int), r.astype(np.float64)
        self.shifted = 0  # frames shifted so far (a count for the episode record)

    def shifts(self, joints: np.ndarray) -> np.ndarray:
        """World horizontal shifts (F, 2) m for world frames ``joints`` (F, 28, 3), before smoothing."""
        centres = 0.5 * (joints[:, self._a] + joints[:, self._b])  # (F, S, 3)
        e = np.maximum(self._r - scene_sdf(self.grid, self.bounds, centres), 0.0)  # (F, S) depths
        if not e.any():
            return np.zeros((len(joints), 2))
        nxy = np.zeros((*centres.shape[:2], 2))
        hit = e > 0
        nxy[hit] = sdf_and_normal(self.grid, self.bounds, centres[hit])[1][:, :2]  # normals where needed
        norm = np.linalg.norm(nxy, axis=-1, keepdims=True)
        # moving along n_xy / |n_xy| raises d at the rate |n_xy|; a near-vertical normal (under a
        # table top) gives no sideways push
        step = np.where(norm > 0.3, nxy / np.maximum(norm, 1e-9) ** 2, 0.0) * (e + self.margin)[..., None]
        # depth-weighted mean over the spheres in: one-sided contact pushes by about the deepest,
        # furniture on both sides (a gap narrower than the body) balances instead of flip-flopping
        w = e / np.maximum(e.sum(axis=1, keepdims=True), 1e-12)
        out = np.einsum("fs,fsc->fc", w, step)
        length = np.linalg.norm(out, axis=1, keepdims=True)
        return out * np.minimum(1.0, self.max_step / np.maximum(length, 1e-9))

    def __call__(self, x0: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        b, w, _ = x0.shape
        motion = self._motion(x0)
        origin, yaw = np.broadcast_to(self.origin, (1, 3)), np.full(1, self.yaw)
        changed = False
        for i in range(b):
            new = motion[i, self.history:]
            world = sk.from_frame(new[None], origin, yaw)[0]
            raw = np.zeros((len(world), 2))
            for _ in range(self.rounds):
                more = self.shifts(world + np.c_[raw, np.zeros(len(raw))][:, None, :])
                if not more.any():
                    break
                raw += more
            if not raw.any():
                continue
            smooth, k = smooth_keeping_peaks(raw, self.sigma)
            big = np.linalg.norm(raw, axis=1) > np.linalg.norm(smooth, axis=1)
            smooth[big] = raw[big]
            smooth *= np.minimum(1.0, (k + 1) / self.ramp)[:, None]
            world[:, :, :2] += smooth[:, None, :]
            motion[i, self.history:] = sk.to_frame(world[None], origin, yaw)[0]
            self.shifted += int((np.linalg.norm(smooth, axis=1) > 1e-6).sum())
            changed = True
        return self._x0(motion, x0) if changed else x0


#: the bodies (skeleton indices) a lying body rests on: pelvis, spine, thighs
LYING_ON = tuple(sk.INDEX[n] for n in ("pelvis", "spine1", "spine2", "spine3", "left_hip", "right_hip"))
#: (limb, side) -> the skin bodies of a lying body's hand and forearm (the forearm's body is the elbow's), or
#: foot and shin (the shin's body is the knee's)
LYING_LIMBS = {(limb, side): tuple(sk.INDEX[f"{side}_{n}"] for n in names)
               for limb, names in (("hand", ("wrist", "elbow")), ("foot", ("foot", "ankle", "knee")))
               for side in ("left", "right")}


class LiftGuidance(_SceneEdit):
    """Lying bodies lifted out of the bed they sink into, in the last denoising steps.

    The trunk's skin: the humanoid's skin points of the pelvis, spine and thighs (``LYING_ON``: what a
    body lies on; a head sinks into a pillow) fitted to the predicted joints
    (:func:`hsi_sim.corpus.clearance.skin_points`, the strict lie rule's own points). A point with
    scene distance d_n < 0 where the surface normal is near vertical (n_z ≥ ``up``: a mattress or a
    cushion, not a headboard) asks frame k to rise by −d_n + ``margin``; frame k rises by w_k · max_n
    of that (at most ``max_lift`` m, ``rounds`` times from the lifted body), w_k = clip((h_up − h_k) /
    (h_up − h_down), 0, 1) from the pelvis height h_k as in :class:`SeatGuidance` (nothing while
    standing), smoothed over the window (Gaussian, σ = ``sigma`` frames, each kept at least as large
    as its own). A vertical shift of the whole frame: the pose and its bone lengths are the model's;
    the trunk comes to rest on the surface, not above it.

    Then the hands and feet (``limbs``): a lying body's hand pressed into the backrest or the sofa's
    arm beside it (its skin up to 8 cm from the hand joints that :class:`HandGuidance` keeps out), a
    foot of knees-up legs sunk into the seat. Per lying frame, limb and side, the deepest skin point of
    the hand and forearm (foot and shin; ``LYING_LIMBS``) with d < 0 moves the index knuckle (the
    ankle) by w_k (``margin`` − d) along the surface normal, the arm (leg) following with its bone
    lengths kept (:func:`arm_reach`, :func:`leg_reach`), ``limb_rounds`` times from the moved pose."""

    def __init__(self, grid: OccupancyGrid, bounds: np.ndarray, mean: np.ndarray, std: np.ndarray,
                 history: int = 2, margin: float = 0.005, up: float = 0.7, max_lift: float = 0.15,
                 rounds: int = 4, sigma: float = 1.5, h_up: float = 0.85, h_down: float = 0.65,
                 limbs: bool = True, limb_rounds: int = 2) -> None:
        super().__init__(grid, bounds, mean, std)
        self.history, self.margin, self.up, self.max_lift = int(history), float(margin), float(up), float(max_lift)
        self.rounds, self.sigma, self.h_up, self.h_down = int(rounds), float(sigma), float(h_up), float(h_down)
        self.limbs, self.limb_rounds = bool(limbs), int(limb_rounds)
        self.lifted = 0  # frames lifted so far (a count for the episode record)
        self.limbs_moved = 0  # hands and feet moved out of the furniture so far (frames × limbs)

    def rise(self, joints: np.ndarray) -> np.ndarray:
        """How far (F,) m world frames ``joints`` (F, 28, 3) must rise for their skin to clear what they lie on."""
        from hsi_sim.corpus.clearance import skin_points  # the skin fit (loads the humanoid on first use)

        points, _ = skin_points(joints, LYING_ON)  # (F, n, 3)
        d = scene_sdf(self.grid, self.bounds, points)
        hit = d < 0.0
        if not hit.any():
            return np.zeros(len(joints))
        nz = np.zeros(d.shape)
        nz[hit] = sdf_and_normal(self.grid, self.bounds, points[hit])[1][:, 2]
        need = np.where(hit & (nz >= self.up), self.margin - d, 0.0)
        return np.minimum(need.max(axis=1), self.max_lift)

    def limb_pushes(self, joints: np.ndarray) -> dict[tuple[str, str], np.ndarray]:
        """(limb, side) -> (F, 3) m: how far world frames ``joints`` (F, 28, 3) must move that hand (or
        foot) for the deepest skin point of it and its forearm (shin) to clear the furniture by
        ``margin`` (0 where clear)."""
        from hsi_sim.corpus.clearance import skin_points

        bodies = sorted({b for mine in LYING_LIMBS.values() for b in mine})
        points, owner = skin_points(joints, bodies)  # (F, n, 3)
        d = scene_sdf(self.grid, self.bounds, points)
        out = {}
        for key, mine in LYING_LIMBS.items():
            cols = np.flatnonzero(np.isin(owner, mine))
            k = cols[np.argmin(d[:, cols], axis=1)]  # (F,) the deepest point of this side
            deepest = d[np.arange(len(d)), k]
            push = np.zeros((len(d), 3))
            hit = deepest < 0.0
            if hit.any():
                normal = sdf_and_normal(self.grid, self.bounds, points[np.flatnonzero(hit), k[hit]])[1]
                push[hit] = (self.margin - deepest[hit])[:, None] * normal
            out[key] = push
        return out

    def __call__(self, x0: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        b, w, _ = x0.shape
        motion = self._motion(x0)
        origin, yaw = np.broadcast_to(self.origin, (1, 3)), np.full(1, self.yaw)
        changed = False
        for i in range(b):
            new = motion[i, self.history:]
            weight = np.clip((self.h_up - new[:, sk.PELVIS, 2]) / (self.h_up - self.h_down), 0.0, 1.0)
            if not weight.any():
                continue
            world = sk.from_frame(new[None], origin, yaw)[0]
            raw = np.zeros(len(world))
            for _ in range(self.rounds):
                more = self.rise(world + np.c_[np.zeros((len(raw), 2)), weight * raw][:, None, :]) * (weight > 0)
                if not more.any():
                    break
                raw = np.minimum(raw + more, self.max_lift)
            if raw.any():
                smooth = np.maximum(smooth_keeping_peaks(raw, self.sigma)[0], raw) * weight
                new[:, :, 2] += smooth[:, None]  # z is z in the canonical frame too
                self.lifted += int((smooth > 1e-6).sum())
                changed = True
            for _ in range(self.limb_rounds if self.limbs else 0):
                world = sk.from_frame(new[None], origin, yaw)[0]
                down = np.flatnonzero(weight > 0)
                pushes = self.limb_pushes(world[down])
                moved = False
                for (limb, side), push in pushes.items():
                    for f, p in zip(down, push):
                        if not p.any():
                            continue
                        if limb == "hand":
                            world[f] = arm_reach(world[f], side, world[f, sk.INDEX[f"{side}_index1"]] + weight[f] * p)
                        else:
                            world[f] = leg_reach(world[f], side, world[f, sk.INDEX[f"{side}_ankle"]] + weight[f] * p)
                        self.limbs_moved += 1
                        moved = True
                if not moved:
                    break
                new = sk.to_frame(world[None], origin, yaw)[0]
                changed = True
            motion[i, self.history:] = new
        return self._x0(motion, x0) if changed else x0


class TurnGuidance(_WindowEdit):
    """Turning on the spot before a walk whose way lies behind, in the last denoising steps.

    The corpus turns like this (``corpus.build``: a pivot about the pelvis's vertical axis at up to
    180 deg/s, smoothstep-eased): frame k of the window's new frames is rotated about the last
    history frame's pelvis so that its heading is ψ_k = ψ_0 + Δ · e(min(1, (k + 1) / K)), Δ the
    turn still to do (canonical), K = max(2, |Δ| / π · fps) frames, e(t) = t² (3 − 2t), and its
    pelvis (x, y) is pinned there: the model gives the pose, the guidance the amount and side."""

    def __init__(self, mean: np.ndarray, std: np.ndarray, history: int = 2, fps: float = 10.0) -> None:
        super().__init__(mean, std)
        self.history, self.fps = int(history), float(fps)
        self.goal = None  # the heading to face, canonical (rad)

    def frame(self, origin: np.ndarray, yaw: float, heading_goal: float | None) -> "TurnGuidance":
        """``heading_goal``: the world heading (rad) to face; the canonical frame's yaw is ``yaw``."""
        self.goal = None if heading_goal is None else float((heading_goal - yaw + np.pi) % (2 * np.pi) - np.pi)
        return self

    def __call__(self, x0: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        if self.goal is None:
            return x0
        motion = self._motion(x0)
        h = self.history
        for i in range(len(motion)):
            pivot = np.r_[motion[i, h - 1, sk.PELVIS, :2], 0.0]
            start = float(sk.heading(motion[i, h - 1]))
            delta = (self.goal - start + np.pi) % (2 * np.pi) - np.pi
            frames = motion[i, h:]
            span = max(2.0, abs(delta) / np.pi * self.fps)
            e = np.minimum(1.0, (np.arange(len(frames)) + 1) / span)
            want = start + delta * e * e * (3.0 - 2.0 * e)
            rot = sk.yaw_matrix(want - sk.heading(frames))  # (F, 3, 3)
            centred = frames - np.c_[frames[:, sk.PELVIS, :2], np.zeros(len(frames))][:, None, :]
            motion[i, h:] = np.einsum("fij,fkj->fki", rot, centred) + pivot
        return self._x0(motion, x0)


def compose(*guides):
    """One guide applying several in order (None entries skipped)."""
    guides = [g for g in guides if g is not None]
    if not guides:
        return None

    def guide(x0: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        for g in guides:
            x0 = g(x0, t)
        return x0
    return guide


class SeatGuidance(_WindowEdit):
    """Goal guidance for sitting and lying down, in the last denoising steps.

    The predicted body of frame k moves horizontally by w_k (g − p_k), p_k the pelvis (x, y), g the
    stage's pelvis goal (world, m), w_k = clip((h_up − h_k) / (h_up − h_down), 0, 1) from the pelvis
    height h_k (standing ``h_up`` 0.85 m, seated / lying ``h_down``): nothing while standing, the
    pelvis onto the goal once down. With a ``facing`` (the anchor's x axis, world rad) the frame also
    turns about its pelvis's vertical axis by w_k · c_k · wrap(facing − ψ_k), ψ_k its heading when
    sitting (``axis`` "heading", c_k = 1) or the yaw of its pelvis→head axis when lying (``axis``
    "body", c_k = (|d_xy| / |d|)² of that axis d: how flat it is): seated facing the seat's front,
    lying along the bed. Lying, the pull onto the goal is w_k · c_k too: a body still sitting upright
    on the edge is left where the model puts it (pinned onto the lie anchor while upright, a model
    stays seated there: v10 in 20 of 30 new-room lies, docs/results.md). Only when the prediction
    comes within ``radius`` of the goal."""

    def __init__(self, mean: np.ndarray, std: np.ndarray, radius: float = 0.5, history: int = 2,
                 h_up: float = 0.85) -> None:
        super().__init__(mean, std)
        self.radius, self.history, self.h_up = float(radius), int(history), float(h_up)
        self.target, self.h_down, self.facing, self.axis = None, 0.6, None, "heading"

    def frame(self, origin: np.ndarray, yaw: float, target: np.ndarray | None, h_down: float,
              facing: float | None = None, axis: str = "heading") -> "SeatGuidance":
        self.h_down, self.axis = float(h_down), axis
        self.facing = None if facing is None else float(facing) - float(yaw)
        self.target = None if target is None else sk.to_frame(
            np.r_[np.asarray(target, np.float64)[:2], 0.0][None, None], np.asarray(origin, np.float64), float(yaw))[0, 0, :2]
        return self

    def _yaw(self, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(yaw of each frame's axis, how much it counts): lying, the pelvis→head axis counts by how
        flat it is (|d_xy| / |d|)² — upright on the bed's edge its yaw is noise or the forward lean."""
        if self.axis == "body":
            d = frames[..., sk.INDEX["head"], :] - frames[..., sk.PELVIS, :]
            flat = np.linalg.norm(d[..., :2], axis=-1) / np.maximum(np.linalg.norm(d, axis=-1), 1e-9)
            return np.arctan2(d[..., 1], d[..., 0]), flat ** 2
        return sk.heading(frames), np.ones(frames.shape[:2])

    def __call__(self, x0: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        if self.target is None:
            return x0
        b, w, _ = x0.shape
        motion = self._motion(x0)
        pelvis = motion[:, self.history:, sk.PELVIS]  # (b, w - h, 3) canonical
        gap = self.target - pelvis[..., :2]
        weight = np.clip((self.h_up - pelvis[..., 2]) / (self.h_up - self.h_down), 0.0, 1.0)
        weight = np.where(np.linalg.norm(gap, axis=-1).min(axis=1, keepdims=True) <= self.radius, weight, 0.0)
        frames = motion[:, self.history:]
        yaw, counts = self._yaw(frames)
        pull = weight * counts if self.axis == "body" else weight  # lying: only as the body goes flat
        if self.facing is not None:
            turn = weight * counts * ((self.facing - yaw + np.pi) % (2 * np.pi) - np.pi)
            centre = np.concatenate([frames[..., sk.PELVIS:sk.PELVIS + 1, :2], np.zeros(frames.shape[:2] + (1, 1))], -1)
            motion[:, self.history:] = np.einsum("bfij,bfkj->bfki", sk.yaw_matrix(turn), frames - centre) + centre
        motion[:, self.history:, :, :2] += (pull[..., None] * gap)[:, :, None, :]
        return self._x0(motion, x0)
