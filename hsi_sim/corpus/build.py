"""Corpus generation: multi-stage, text-annotated sequences composed from motion pieces in scenes.

One sequence (1-3 minutes) is a random tour of one scene: from a free spot the character does a
chain of activities chosen from what the scene affords, each a few stages:

- sit: walk to the front of a seat, sit down (CMU 113_15 adapted), maybe an in-place action
  while seated is skipped, stand up;
- lie: walk beside a bed or sofa, lie down, get up;
- fetch: walk to a movable object, pick it up (CMU 111_18 with arm IK), maybe use it in place
  (drink, read, phone call, ...), carry it to a support surface of other furniture, put it down;
- gesture: an in-place action without an object (wave, raise a hand, bow, point, stretch, ...);
- stroll: walk to a random free spot.

Walking is motion matching on real clips along the scene's shortest paths
(:mod:`hsi_sim.corpus.locomotion`); the other stages come from :mod:`hsi_sim.corpus.interactions`.
A new piece starts from the previous piece's last pose: its first frames are blended onto it
(decaying offset over ``BLEND_S``). Every stage becomes a :class:`Segment` with paraphrased
texts (:mod:`hsi_sim.vocabulary.texts`), its key frame, hand contact frames, object and goals.
A held object rides its hand rigidly (T_obj = T_hand T_hand(grasp)^-1 T_obj(grasp)).
"""

from __future__ import annotations

import importlib
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from hsi_sim import skeleton as sk
from hsi_sim.corpus.clearance import scene_sdf, skin_depth
from hsi_sim.corpus.clip import FPS, MotionPiece
from hsi_sim.corpus.format import Corpus, Segment, Sequence
from hsi_sim.corpus.seating import leg_clearance, lie_room, sit_target
from hsi_sim.errors import UserError
from hsi_sim.rotations import matrix_to_quat, normalize, quat_to_matrix
from hsi_sim.scene import Scene, load_scene
from hsi_sim.vocabulary.actions import (GESTURE_CLEARANCE, GESTURES, HAND_HELD_ACTIONS, PLAN_CLEARANCE, TEXT_KEY,
                                        TURN_BEFORE_WALK)
from hsi_sim.vocabulary.grasp import hand_transform
from hsi_sim.vocabulary.texts import sample_texts

if TYPE_CHECKING:
    from hsi_sim.corpus.locomotion import LocomotionDatabase


class _OnFirstUse:
    """A module imported when one of its names is first used: importing this module (its corpus
    builder) does not import the synthesis behind it (~0.1 s)."""

    def __init__(self, name: str) -> None:
        self._name = name

    def __getattr__(self, attr: str):
        return getattr(importlib.import_module(self._name), attr)


act = _OnFirstUse("hsi_sim.corpus.interactions")
_locomotion = _OnFirstUse("hsi_sim.corpus.locomotion")
_settle = _OnFirstUse("hsi_sim.corpus.settle")

BLEND_S = 0.5
WALK_TRIES = 3
OFF_FLOOR = 0.05
IN_PLACE_M, IN_PLACE_S = 1.0, 12.0
MAX_FAILURES = 40  # consecutive activities that could not be placed before a sequence ends early  # share of a walk's frames (away from its ends) the pelvis may spend off that map
#: smallest ankle distances (m) in front of the hips tried when sitting (act.SEATED_FOOT_MIN first)
SEAT_FOOT_STEPS = (0.22, 0.29, 0.36, 0.43)
SEAT_CATEGORIES = ("sofa", "armchair", "chair", "office_chair", "stool", "bar_stool", "bed")
#: the activities of a sequence and how often each is drawn (a default build)
ACTIVITIES = ("sit", "lie", "fetch", "touch", "gesture", "idle", "stroll")
ACTIVITY_P = (0.28, 0.1, 0.3, 0.08, 0.14, 0.02, 0.08)
#: a focused build (``focus``): the activity that yields each motion type of the corpus
FOCUS_ACTIVITY = {"sit_down": "sit", "stand_up": "sit", "lie_down": "lie", "get_up": "lie", "reach": "touch",
                  "pick_up": "fetch", "put_down": "fetch", "carry": "fetch", **{m: "fetch" for m in HAND_HELD_ACTIONS},
                  **{m: "gesture" for m in GESTURES}, "idle": "idle", "walk": "stroll", "turn": "stroll"}
#: share of the draws that go to the focused activities (the rest: the others, in ACTIVITY_P's proportions)
FOCUS_SHARE = 0.85
#: focused sits: the walk ends SEAT_AROUND m from the anchor, within SEAT_ANGLE of its facing, with a free way
#: (SEAT_WAY m of clearance at the heights SEAT_WAY_Z: shins, hips, a table top, chest) to the stance
#: SEAT_STANCE m in front of the sit target (seating.sit_target)
SEAT_AROUND, SEAT_ANGLE, SEAT_WAY, SEAT_STANCE = (0.45, 0.9), math.radians(75.0), 0.08, 0.35
SEAT_WAY_Z = (0.3, 0.55, 0.8, 1.05)
#: focused sits with a seat turn (``--seat-turn``): no turn on the spot smaller than this (rad)
SEAT_TURN_MIN = math.radians(15.0)
#: focused sits: the deepest the seated shins and feet may be inside the furniture (m; else the sit is not taken)
SEAT_LEGS_IN = 0.03
#: focused lies: the walk ends up to LIE_ALONG m along the bed from beside the anchor
LIE_ALONG = 0.4
#: focused reaches: targets REACH_Z m high (grasp points, points of support surfaces, or, FACE_SHARE of the
#: time, a point on the side of the furniture FACE_Z m high); the walk ends REACH_AWAY m from the target
REACH_Z, FACE_Z, FACE_SHARE, REACH_AWAY = (0.3, 1.5), (0.4, 1.5), 0.3, (0.4, 1.0)
#: focused reaches: the deepest skin depth (clearance.skin_depth, m summed over the skin points, on every
#: 3rd frame before settling) a reach may have; deeper ones (the body leaning into a counter to get at the
#: middle of an island, ...) are not taken
REACH_DEPTH = 5.0


def focus_motions(focus) -> tuple[str, ...] | None:
    """``focus`` (motion types) checked and deduplicated in FOCUS_ACTIVITY's order; None for none;
    a UserError naming the known motion types for an unknown one."""
    if not focus:
        return None
    known = tuple(FOCUS_ACTIVITY)
    bad = [m for m in focus if m not in FOCUS_ACTIVITY]
    if bad:
        raise UserError(f"unknown motion type {', '.join(map(repr, bad))} for --focus; known: {', '.join(sorted(known))}")
    return tuple(m for m in known if m in set(focus))


def activity_weights(focus: tuple[str, ...] | None, afforded: set[str]) -> np.ndarray:
    """Draw probabilities over ACTIVITIES: ACTIVITY_P without a focus; with one, FOCUS_SHARE spread
    evenly over the focused activities the scene affords and the rest over its other activities in
    ACTIVITY_P's proportions (ACTIVITY_P over what it affords when it affords no focused one)."""
    base = np.array(ACTIVITY_P) * [k in afforded for k in ACTIVITIES]
    if focus is None:
        return np.array(ACTIVITY_P)
    wanted = np.array([k in {FOCUS_ACTIVITY[m] for m in focus} for k in ACTIVITIES]) & (base > 0)
    if not wanted.any():
        return base / base.sum()
    rest = np.where(wanted, 0.0, base)
    share = FOCUS_SHARE if rest.sum() > 0 else 1.0
    p = np.where(wanted, share / wanted.sum(), 0.0)
    if rest.sum() > 0:
        p += (1.0 - share) * rest / rest.sum()
    return p


def _yaw(pose: np.ndarray) -> float:
    return float(sk.heading(pose))


def blend_onto(last: np.ndarray, joints: np.ndarray) -> np.ndarray:
    """``joints`` (N, 28, 3) made to continue from ``last`` (28, 3) without a jump: over BLEND_S
    seconds the difference between ``last`` and the first frame fades out (raised cosine), for the
    pelvis position and for each bone's direction (unit vectors, renormalized); bones keep the
    lengths of ``joints``, so the body does not stretch while it blends."""
    out = np.array(joints, dtype=np.float64)
    n = min(len(out), int(BLEND_S * FPS))
    w = 0.5 * (1.0 + np.cos(np.linspace(0.0, np.pi, n)))[:, None]
    parents = sk.PARENTS
    blended = out[:n].copy()
    blended[:, 0] += w * (last[0] - out[0, 0])
    for j in range(1, sk.NUM_JOINTS):
        bone = out[:n, j] - out[:n, parents[j]]
        length = np.linalg.norm(bone, axis=1, keepdims=True)
        first = normalize(out[0, j] - out[0, parents[j]])
        direction = normalize(normalize(bone) + w * (normalize(last[j] - last[parents[j]]) - first))
        blended[:, j] = blended[:, parents[j]] + length * direction
    out[:n] = blended
    return out


def _pose_to_matrix(pose7: np.ndarray) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = quat_to_matrix(pose7[3:])
    m[:3, 3] = pose7[:3]
    return m


def _matrix_to_pose(m: np.ndarray) -> np.ndarray:
    return np.concatenate([m[..., :3, 3], matrix_to_quat(m[..., :3, :3])], axis=-1)


@dataclass
class _Held:
    name: str
    hand: str
    grip: np.ndarray  # object pose in the hand frame (4, 4)


@dataclass
class SequenceBuilder:
    """Builds one sequence in one scene (state: frames so far, held object, object poses)."""

    scene: Scene
    db: LocomotionDatabase
    rng: np.random.Generator
    text_split: str = "train"
    pieces: list[np.ndarray] = field(default_factory=list)
    segments: list[Segment] = field(default_factory=list)
    object_tracks: dict[str, list[tuple[int, np.ndarray]]] = field(default_factory=dict)
    held: _Held | None = None
    settle_motion: bool = True  # take the finished sequence out of the furniture (corpus/settle.py)
    clear_reaches: bool = True  # reaches, pick-ups and put-downs see the scene's SDF (corpus/clearance.py)
    focus: tuple[str, ...] | None = None  # motion types to favour (focus_motions), with varied approaches
    lie_side: dict[str, float] = field(default_factory=dict)  # focused lies: the side of each bed used last
    seated_hold: tuple[float, float] | None = None  # seconds seated at a sit-down's end (None: act.SEATED_HOLD)
    seat_angle: float = SEAT_ANGLE  # focused sits: the widest angle (rad) off the seat's facing a walk may end at
    seat_turn: float = 0.0  # focused sits: the share that turn on the spot to a random heading before sitting

    def __post_init__(self) -> None:
        data = self.scene.make_data()
        m = self.scene.model
        self.object_pose = {o.name: np.concatenate([data.xpos[o.body_id], data.xquat[o.body_id]])
                            for o in self.scene.index.dynamic_objects}
        self.object_base = {o.name: float(data.xpos[o.body_id][2] - o.aabb[0, 2]) for o in self.scene.index.dynamic_objects}
        self.nav = self.scene.walkable()
        self.plan = self.scene.walkable(PLAN_CLEARANCE)  # paths keep farther from furniture than needed
        # reaches choose stance, elbow and carry position against the scene (corpus/clearance.py)
        self.sdf = scene_sdf(self.scene.grid(), self.scene.index.bounds) if self.clear_reaches else None
        del m

    # -- frames ------------------------------------------------------------------------------------
    @property
    def frames(self) -> int:
        return sum(len(p) for p in self.pieces)

    @property
    def pose(self) -> np.ndarray:
        return self.pieces[-1][-1]

    def start(self, xy: np.ndarray, yaw: float) -> None:
        self.pieces.append(act.rest_pose((float(xy[0]), float(xy[1])), yaw)[None])

    def _append(self, piece: MotionPiece) -> int:
        """Blend ``piece`` onto the current pose and append it (its first frame replaces none:
        frame 0 of the piece follows the last frame); returns the frame index of its frame 0."""
        joints = blend_onto(self.pose, piece.joints)
        first = self.frames
        self.pieces.append(joints)
        if self.held is not None:  # the held object rides the hand
            if piece.object_pose is not None and piece.object_name == self.held.name:
                track = piece.object_pose
            else:
                track = _matrix_to_pose(hand_transform(joints, self.held.hand) @ self.held.grip)
            self.object_tracks.setdefault(self.held.name, []).append((first, track))
            self.object_pose[self.held.name] = track[-1]
        return first

    def _segment(self, first: int, piece: MotionPiece, stage: str, texts: list[str], key: str | None = None,
                 **extra) -> None:
        end = first + piece.frames
        key_frame = first + piece.events[key] if key and key in piece.events else None
        self.segments.append(Segment(0, first, end, stage, piece.motion_type, texts, key_frame=key_frame,
                                     end_range=key_frame if stage in ("locomotion", "scene_interaction") else None,
                                     **extra))

    def _texts(self, motion: str, obj: str | None = None, dest: str | None = None) -> list[str]:
        return sample_texts(TEXT_KEY.get(motion, motion), self.rng, obj, dest, count=3, split=self.text_split)

    # -- stages ------------------------------------------------------------------------------------
    def walk_to(self, goal: np.ndarray, category: str | None, dest: str | None = None) -> bool:
        """Walk along the shortest path to ``goal`` (x, y); False when it is too near, unreachable,
        or every try strays off the walkable floor (the pelvis off the 0.25 m-clearance map in more
        than OFF_FLOOR of the frames more than 0.5 m from both ends: the body would brush through
        furniture)."""
        here = self.pose[sk.PELVIS, :2]
        try:
            path = self.plan.shortest_path(here, np.asarray(goal)[:2], snap=0.6)
        except UserError:
            return False
        if np.linalg.norm(np.diff(path, axis=0), axis=1).sum() < 0.6:
            return False
        direction = path[1] - path[0]
        want = float(np.arctan2(direction[1], direction[0]))
        turn = (want - _yaw(self.pose) + np.pi) % (2 * np.pi) - np.pi
        for _ in range(WALK_TRIES):
            start_yaw = _yaw(self.pose) if abs(turn) < TURN_BEFORE_WALK else want
            piece = _locomotion.synthesize_walk(self.db, path, speed=float(self.rng.uniform(0.8, 1.4)),
                                    start_heading=start_yaw, rng=self.rng)
            if self._stays_on_floor(piece.joints[:, sk.PELVIS, :2], path[0], path[-1]):
                break
        else:
            return False
        if abs(turn) >= TURN_BEFORE_WALK:  # face the way first: a pivot on the spot, its own stage
            pivot = MotionPiece(self._pivot(turn), "turn", {"turned": self._last_pivot - 1}, source="procedural")
            first = self._append(pivot)
            self._segment(first, pivot, "locomotion", self._texts("turn"), "turned")
        first = self._append(piece)
        if self.held is not None:
            texts = self._texts("carry", self.scene.object(self.held.name).category, category)
            piece.motion_type = "carry"
        else:
            texts = self._texts("walk", category) if category else self._texts("walk_free")
        self._segment(first, piece, "locomotion", texts, "arrive", pelvis_goal=[float(path[-1][0]), float(path[-1][1])])
        return True

    def _pivot(self, turn: float) -> np.ndarray:
        """The current pose turned by ``turn`` rad about the pelvis's vertical axis, at up to
        180 deg/s with eased timing (feet pivot with the body): frames (K, 28, 3)."""
        k = max(8, int(abs(turn) / np.pi * FPS))
        t = np.linspace(0.0, 1.0, k)
        angles = turn * t * t * (3.0 - 2.0 * t)
        centre = np.array([*self.pose[sk.PELVIS, :2], 0.0])
        self._last_pivot = k
        return (self.pose - centre) @ np.transpose(sk.yaw_matrix(angles), (0, 2, 1)) + centre

    def _in_place(self, piece: MotionPiece) -> bool:
        """An interaction piece that keeps its feet near where it started (pelvis within
        IN_PLACE_M, at most IN_PLACE_S long); longer stepping means its target was out of reach."""
        travel = np.linalg.norm(piece.joints[:, sk.PELVIS, :2] - self.pose[sk.PELVIS, :2], axis=1).max()
        return bool(travel <= IN_PLACE_M and piece.frames <= IN_PLACE_S * FPS)

    def _stays_on_floor(self, pelvis: np.ndarray, start: np.ndarray, end: np.ndarray) -> bool:
        away = (np.linalg.norm(pelvis - start, axis=1) > 0.5) & (np.linalg.norm(pelvis - end, axis=1) > 0.5)
        return bool(np.mean(~self.nav.is_walkable(pelvis[away])) <= OFF_FLOOR) if away.any() else True

    def _approach(self, target: np.ndarray, lo: float, hi: float, toward: np.ndarray | None = None) -> np.ndarray | None:
        """A spot ``lo``..``hi`` m from ``target`` (x, y) on the planning map (PLAN_CLEARANCE from
        furniture, so arms swinging on the last steps stay clear of it); with ``toward`` (a unit
        direction (2,)), within 60 degrees of it as seen from the target."""
        cells = np.argwhere(self.plan.walkable)
        xy = self.plan.to_xy(cells)
        d = np.linalg.norm(xy - target[:2], axis=1)
        near = (d >= lo) & (d <= hi)
        if toward is not None:
            near &= (xy - target[:2]) @ np.asarray(toward)[:2] >= 0.5 * d
        ok = np.flatnonzero(near)
        return None if len(ok) == 0 else xy[self.rng.choice(ok)]

    def sit(self, name: str) -> bool:
        obj = self.scene.object(name)
        anchors = [a for a in obj.anchors if a.kind == "sit"]
        if not anchors:
            return False
        a = anchors[self.rng.integers(len(anchors))]
        spot = self._seat_approach(a) if self.focus is not None else None
        if spot is None:
            front = a.pos[:2] + 0.6 * np.array([math.cos(a.facing), math.sin(a.facing)])
            spot = front if self.nav.is_walkable(front) else self.nav.nearest_walkable(front, 0.4)
        if spot is None or not self.walk_to(spot, obj.category):
            return False
        if self.focus is not None and self.seat_turn > 0.0 and self.rng.random() < self.seat_turn:
            self._turn_on_spot(float(self.rng.uniform(-math.pi, math.pi)))
        seat = float(a.pos[2] - act.SIT_ABOVE)
        target = sit_target(self.scene.grid(), self.scene.index.bounds, a.pos, a.facing)  # deep seats: sit forward
        down = self._sit_clear_of_seat(target, a.facing, seat)
        if self.focus is not None and not self._seated_well(down):
            return False
        first = self._append(down)
        self._segment(first, down, "scene_interaction", self._texts("sit_down", obj.category), "seated",
                      object=name, pelvis_goal=[float(target[0]), float(target[1])])
        up = act.stand_up(self.pose, self.rng)
        first = self._append(up)
        self._segment(first, up, "scene_interaction", self._texts("stand_up", obj.category), "stand", object=name)
        return True

    def _turn_on_spot(self, yaw: float) -> None:
        """Step round on the spot to face ``yaw`` (rad; ``interactions.turn``), a turn segment of its own,
        so that the sit-down after it starts at a heading its walk did not choose (the rollout's walks
        end at any heading beside a seat); nothing under SEAT_TURN_MIN."""
        if abs((yaw - _yaw(self.pose) + math.pi) % (2 * math.pi) - math.pi) < SEAT_TURN_MIN:
            return
        piece = act.turn(self.pose, yaw, self.rng)
        first = self._append(piece)
        self._segment(first, piece, "locomotion", self._texts("turn"), "turned")

    def _seat_approach(self, a) -> np.ndarray | None:
        """Focused sits: a spot on the walkable map SEAT_AROUND m from sit anchor ``a``, within
        ``seat_angle`` (SEAT_ANGLE unless the build sets it) of its facing (so seats are approached
        from the side as well as from the front; up to 180 degrees: from beside and behind as well),
        from which the way to the seated stance is clear of the furniture (SEAT_WAY at the heights
        SEAT_WAY_Z, over the first 80 % of it); None when there is none."""
        u = np.array([math.cos(a.facing), math.sin(a.facing)])
        xy = self.nav.to_xy(np.argwhere(self.nav.walkable))
        rel = xy - a.pos[:2]
        d = np.linalg.norm(rel, axis=1)
        ok = np.flatnonzero((d >= SEAT_AROUND[0]) & (d <= SEAT_AROUND[1]) & (rel @ u >= math.cos(self.seat_angle) * d))
        if len(ok) == 0:
            return None
        if self.sdf is None:
            return xy[self.rng.choice(ok)]
        target = sit_target(self.scene.grid(), self.scene.index.bounds, a.pos, a.facing)  # as sit() will
        stance = target[:2] + SEAT_STANCE * u
        t = np.linspace(0.0, 0.8, 9)
        for i in self.rng.permutation(ok)[:24]:
            way = xy[i] + t[:, None] * (stance - xy[i])
            pts = np.array([[*w, z] for w in way for z in SEAT_WAY_Z])
            if float(self.sdf(pts).min()) >= SEAT_WAY:
                return xy[i]
        return None

    def _seated_well(self, down: MotionPiece) -> bool:
        """Focused sits: the seated legs at most SEAT_LEGS_IN m inside the furniture (leg_clearance),
        and the feet, where the body will stand up, within 0.6 m of the planning map (so the
        walk after it can start)."""
        seated = down.joints[down.events["seated"]]
        if leg_clearance(seated, self.scene.grid(), self.scene.index.bounds) < -SEAT_LEGS_IN:
            return False
        return self.plan.nearest_walkable(seated[list(sk.ANKLES), :2].mean(axis=0), 0.6) is not None

    def _sit_clear_of_seat(self, anchor: np.ndarray, facing: float, seat: float) -> MotionPiece:
        """sit_down with the feet far enough forward that the seated shins and feet miss the
        seat's front (SEAT_FOOT_STEPS tried in order, the first with leg_clearance >= 0 kept,
        else the clearest); every try uses the same random stream."""
        seed = int(self.rng.integers(2 ** 62))
        best, best_gap = None, -np.inf
        for foot_min in SEAT_FOOT_STEPS:
            down = act.sit_down(self.pose, anchor, facing, seat, np.random.default_rng(seed), foot_min=foot_min,
                                hold=self.seated_hold or act.SEATED_HOLD)
            gap = leg_clearance(down.joints[down.events["seated"]], self.scene.grid(), self.scene.index.bounds)
            if gap > best_gap:
                best, best_gap = down, gap
            if gap >= 0.0:
                break
        return best

    def lie(self, name: str) -> bool:
        obj = self.scene.object(name)
        anchors = [a for a in obj.anchors if a.kind == "lie"]
        if not anchors:
            return False
        a = anchors[0]
        side = np.array([-math.sin(a.facing), math.cos(a.facing)])
        if self.focus is not None:  # the other side than last time first, and somewhere along the bed
            last = self.lie_side.get(name)
            order = self.rng.permutation([1.0, -1.0]) if last is None else [-last, last]
            along = float(self.rng.uniform(-LIE_ALONG, LIE_ALONG)) * np.array([math.cos(a.facing), math.sin(a.facing)])
            for s in order:
                spot = self.nav.nearest_walkable(a.pos[:2] + s * 0.85 * side + along, 0.4)
                if spot is not None:
                    self.lie_side[name] = float(s)
                    break
            else:
                return False
        else:
            for s in self.rng.permutation([1.0, -1.0]):
                spot = self.nav.nearest_walkable(a.pos[:2] + s * 0.85 * side, 0.4)
                if spot is not None:
                    break
            else:
                return False
        if not self.walk_to(spot, obj.category):
            return False
        surface = float(a.pos[2] - act.SIT_ABOVE)
        room = lie_room(self.scene.grid(), self.scene.index.bounds, a.pos, a.facing, surface)  # a sofa's arm
        down = act.lie_down(self.pose, a.pos, a.facing, surface, self.rng, room=room)
        first = self._append(down)
        self._segment(first, down, "scene_interaction", self._texts("lie_down", obj.category), "lying",
                      object=name, pelvis_goal=[float(a.pos[0]), float(a.pos[1])])
        up = act.get_up(self.pose, surface, self.rng, toward=spot, room=room)
        first = self._append(up)
        self._segment(first, up, "scene_interaction", self._texts("get_up", obj.category), "stand", object=name)
        return True

    def fetch(self, name: str) -> bool:
        obj = self.scene.object(name)
        grasp = next((a for a in obj.anchors if a.kind == "grasp"), None)
        if grasp is None or self.held is not None:
            return False
        # the grasp point where the object is now (it may have been moved earlier in the sequence)
        pose = self.object_pose[name]
        target = quat_to_matrix(pose[3:]) @ self.scene.model.site_pos[grasp.site_id] + pose[:3]
        spot = self._approach(target, 0.45, 0.75)
        if spot is None or not self.walk_to(spot, obj.category):
            return False
        hand = "right" if self.rng.random() < 0.75 else "left"
        pick = act.pick_up(self.pose, self.object_pose[name], target, hand, self.rng, object_name=name,
                           sdf=self.sdf)
        if not self._in_place(pick):
            return False
        contact = pick.events.get(f"contact_{hand}")
        before = self.frames
        self.held = None
        first = self._append(pick)
        self.object_tracks.setdefault(name, []).append((first, pick.object_pose))
        self.object_pose[name] = pick.object_pose[-1]
        grip = np.linalg.inv(hand_transform(pick.joints[-1:], hand)[0]) @ _pose_to_matrix(pick.object_pose[-1])
        self.held = _Held(name, hand, grip)
        extra = {f"{hand}_hand": before + contact} if contact is not None else {}
        self._segment(first, pick, "reach", self._texts("pick_up", obj.category), f"contact_{hand}", object=name,
                      hand_goal=[float(v) for v in target], **extra)
        uses = [m for m, cats in HAND_HELD_ACTIONS.items() if obj.category in cats and m in act.ACTIONS]
        wanted = [m for m in uses if m in (self.focus or ())]
        if wanted:
            self.action(self.rng.choice(wanted), obj.category)
        elif uses and self.rng.random() < 0.7:
            self.action(self.rng.choice(uses), obj.category)
        self.put_away()
        return True

    def put_away(self) -> bool:
        """Carry the held object to a support surface of other furniture and put it down."""
        if self.held is None:
            return False
        name, hand = self.held.name, self.held.hand
        obj = self.scene.object(name)
        places = [(o, a) for o in self.scene.index.objects.values() if not o.dynamic
                  for a in o.anchors if a.kind == "place" and o.name != self._support_of(name)]
        if not places:
            return False
        furniture, place = places[self.rng.integers(len(places))]
        spot = self._approach(place.pos, 0.45, 0.75)
        if spot is None or not self.walk_to(spot, furniture.category):
            return False
        # the point of the surface nearest to where the character stands, a little inside its edge
        c, s_ = math.cos(place.facing), math.sin(place.facing)
        d = self.pose[sk.PELVIS, :2] - place.pos[:2]
        local = np.clip([c * d[0] + s_ * d[1], -s_ * d[0] + c * d[1]], -0.7 * place.size[:2], 0.7 * place.size[:2])
        local = local + self.rng.uniform(-0.05, 0.05, size=2)
        target = np.array([place.pos[0] + c * local[0] - s_ * local[1], place.pos[1] + s_ * local[0] + c * local[1],
                           place.pos[2] + self.object_base[name] + 0.002])
        put = act.put_down(self.pose, self.object_pose[name], target, hand, self.rng, object_name=name,
                            sdf=self.sdf)
        if not self._in_place(put):
            return False
        release = put.events.get(f"release_{hand}")
        before = self.frames
        first = self._append(put)
        self.held = None
        extra = {f"{hand}_hand": before + release} if release is not None else {}
        self._segment(first, put, "release", self._texts("put_down", obj.category, furniture.category),
                      f"release_{hand}", object=name, hand_goal=[float(v) for v in target], **extra)
        return True

    def action(self, motion: str, category: str | None = None) -> None:
        held = None
        if self.held is not None:
            held = act.HeldObject(self.held.name, self.object_pose[self.held.name], self.held.hand)
        piece = act.ACTIONS[motion](self.pose, self.rng, held_object=held)
        first = self._append(piece)
        self._segment(first, piece, "hand_held", self._texts(motion, category), None,
                      object=self.held.name if self.held else None, need_scene=False)

    def _support_of(self, name: str) -> str | None:
        """The furniture an object stands on at load time (its place anchor box contains it)."""
        p = self.object_pose[name][:3]
        for o in self.scene.index.objects.values():
            if not o.dynamic and np.all(p >= o.aabb[0] - 0.02) and np.all(p[:2] <= o.aabb[1][:2] + 0.02):
                return o.name
        return None

    def touch(self, name: str) -> bool:
        """Walk up to a piece of furniture and put a hand on its top (a reach without a grasp);
        focused, see :meth:`_reach_target` (also movable objects) and REACH_AWAY."""
        obj = self.scene.object(name)
        if self.focus is not None:
            found = self._reach_target(obj)
            if found is None:
                return False
            target, toward = found
            away = float(self.rng.uniform(*REACH_AWAY))
            spot = self._approach(target, max(REACH_AWAY[0], away - 0.08), away + 0.08, toward)
            if spot is None:
                spot = self._approach(target, 0.45, 0.7, toward)
        else:
            top = np.array([*(0.5 * (obj.aabb[0, :2] + obj.aabb[1, :2])), obj.aabb[1, 2]])
            places = [a for a in obj.anchors if a.kind == "place"]
            target = places[self.rng.integers(len(places))].pos.copy() if places else top
            if not 0.3 <= target[2] <= 1.5:
                return False
            spot = self._approach(target, 0.45, 0.7)
        if spot is None or not self.walk_to(spot, obj.category):
            return False
        hand = "right" if self.rng.random() < 0.6 else "left"
        if self.focus is None:
            target[2] += 0.01
        piece = act.reach(self.pose, target, hand, self.rng, sdf=self.sdf)
        if not self._in_place(piece):
            return False
        if self.focus is not None and self.sdf is not None and skin_depth(piece.joints[::3], self.sdf).max() > REACH_DEPTH:
            return False
        before = self.frames
        first = self._append(piece)
        contact = piece.events.get(f"contact_{hand}")
        extra = {f"{hand}_hand": before + contact} if contact is not None else {}
        self._segment(first, piece, "reach", self._texts("reach", obj.category), f"contact_{hand}", object=name,
                      hand_goal=[float(v) for v in target], **extra)
        return True

    def _reach_target(self, obj) -> tuple[np.ndarray, np.ndarray | None] | None:
        """Focused reaches: (target (3,), the side to stand on (2,) or None) for ``obj``: a movable
        object's grasp point where it is now; else, FACE_SHARE of the time or when it has no support
        surface REACH_Z m high, a point on its side FACE_Z m high (:meth:`_face_point`), else a random
        point of such a surface (within 70 % of its half sizes, 1 cm above). None if none fits."""
        if obj.dynamic:
            grasp = next((a for a in obj.anchors if a.kind == "grasp"), None)
            if grasp is None:
                return None
            pose = self.object_pose[obj.name]
            target = quat_to_matrix(pose[3:]) @ self.scene.model.site_pos[grasp.site_id] + pose[:3]
            return (target, None) if REACH_Z[0] <= target[2] <= REACH_Z[1] else None
        places = [a for a in obj.anchors if a.kind == "place" and REACH_Z[0] <= a.pos[2] + 0.01 <= REACH_Z[1]]
        if not places or self.rng.random() < FACE_SHARE:
            return self._face_point(obj)
        place = places[self.rng.integers(len(places))]
        c, s_ = math.cos(place.facing), math.sin(place.facing)
        local = self.rng.uniform(-0.7, 0.7, size=2) * place.size[:2]
        target = np.array([place.pos[0] + c * local[0] - s_ * local[1], place.pos[1] + s_ * local[0] + c * local[1],
                           place.pos[2] + 0.01])
        return target, None

    def _face_point(self, obj, tries: int = 8) -> tuple[np.ndarray, np.ndarray] | None:
        """A point 1 cm outside the side of ``obj`` at a height drawn in FACE_Z (below its top): the
        first point inside the furniture on a horizontal line from 0.3 m outside its footprint
        toward its centre, in a random direction, kept when it lies within the object's box (not a
        wall or a neighbour); returns it and the outward direction. None after ``tries`` misses."""
        if self.sdf is None:
            return None
        lo, hi = obj.aabb
        top = min(FACE_Z[1], float(hi[2]) - 0.03)
        if top < FACE_Z[0]:
            return None
        centre = 0.5 * (lo[:2] + hi[:2])
        reach = 0.5 * float(np.linalg.norm(hi[:2] - lo[:2])) + 0.3
        r = np.arange(reach, -0.005, -0.01)
        for _ in range(tries):
            z, phi = float(self.rng.uniform(FACE_Z[0], top)), float(self.rng.uniform(-math.pi, math.pi))
            u = np.array([math.cos(phi), math.sin(phi)])
            pts = np.column_stack([centre + r[:, None] * u, np.full(len(r), z)])
            inside = np.flatnonzero(self.sdf(pts) <= 0.005)
            if len(inside) == 0 or inside[0] == 0:
                continue
            hit = pts[inside[0]]
            if np.all(hit[:2] >= lo[:2] - 0.02) and np.all(hit[:2] <= hi[:2] + 0.02):
                return np.array([*(hit[:2] + 0.01 * u), z]), u
        return None

    def idle(self) -> bool:
        """Stand for 1.5-4 s (breathing, a slow head drift)."""
        from hsi_sim.corpus.keyposes import breathe, fit_pose

        n = int(self.rng.uniform(1.5, 4.0) * FPS)
        piece = MotionPiece(breathe(fit_pose(self.pose).repeat(n), self.rng).joints(), "idle", source="procedural")
        first = self._append(piece)
        self._segment(first, piece, "hand_held", self._texts("idle"), None, need_scene=False)
        return True

    def gesture(self) -> bool:
        """An in-place action without an object, where there is room for it: the pelvis on the
        GESTURE_CLEARANCE map (walking to a spot of it first when needed)."""
        room = self.scene.walkable(GESTURE_CLEARANCE)
        if not room.is_walkable(self.pose[sk.PELVIS, :2]):
            cells = np.argwhere(room.walkable)
            if len(cells) == 0:
                return False
            spot = room.to_xy(cells[self.rng.integers(len(cells))])
            if not self.walk_to(spot, None) or not room.is_walkable(self.pose[sk.PELVIS, :2]):
                return False
        choices = [g for g in GESTURES if g in act.ACTIONS]
        choices = [g for g in choices if g in (self.focus or ())] or choices
        self.action(str(self.rng.choice(choices)))
        return True

    def hand_intervals(self, frames: int) -> dict[str, list[tuple[int, int]]]:
        """Per hand, the frame ranges it must stay where it is while the body settles: from a
        grasp's contact to the release (the sequence's end if never released), and TOUCH_HOLD
        frames around a touch's contact."""
        out: dict[str, list[tuple[int, int]]] = {"left": [], "right": []}
        for k, g in enumerate(self.segments):
            for side in ("left", "right"):
                contact = getattr(g, f"{side}_hand")
                if g.stage != "reach" or contact is None:
                    continue
                if g.object and self.scene.object(g.object).dynamic and g.motion_type != "reach":  # a grasp
                    release = next((getattr(r, f"{side}_hand") for r in self.segments[k + 1:]
                                    if r.stage == "release" and r.object == g.object
                                    and getattr(r, f"{side}_hand") is not None), frames - 1)
                    out[side].append((contact, release))
                else:
                    out[side].append((contact - _settle.TOUCH_HOLD, contact + _settle.TOUCH_HOLD))
        return out

    # -- the whole sequence ------------------------------------------------------------------------
    def build(self, seconds: float) -> tuple[Sequence, list[Segment]]:
        cells = np.argwhere(self.nav.walkable)
        if len(cells) == 0:
            raise UserError(f"scene {self.scene.name} has no walkable floor")
        self.start(self.nav.to_xy(cells[self.rng.integers(len(cells))]), float(self.rng.uniform(-math.pi, math.pi)))
        seats = [o.name for o in self.scene.index.objects.values() if any(a.kind == "sit" for a in o.anchors)]
        beds = [o.name for o in self.scene.index.objects.values() if any(a.kind == "lie" for a in o.anchors)]
        movable = [o.name for o in self.scene.index.dynamic_objects if any(a.kind == "grasp" for a in o.anchors)]
        furniture = [o.name for o in self.scene.index.objects.values() if not o.dynamic]
        touchable = furniture
        p = list(ACTIVITY_P)
        if self.focus is not None:
            p = list(activity_weights(self.focus, affordances(self.scene)))
            used = {c for m in self.focus if m in HAND_HELD_ACTIONS for c in HAND_HELD_ACTIONS[m]}
            movable = [n for n in movable if self.scene.object(n).category in used] or movable
            touchable = furniture + [o.name for o in self.scene.index.dynamic_objects if any(a.kind == "grasp" for a in o.anchors)]
        failures = 0
        while self.frames < seconds * FPS and failures < MAX_FAILURES:
            if self.held is not None:  # whatever is in the hand is put down before anything else
                failures = 0 if self.put_away() else failures + 1
                continue
            kind = self.rng.choice(list(ACTIVITIES), p=p)
            ok = False
            if kind == "sit" and seats:
                ok = self.sit(self.rng.choice(seats))
            elif kind == "lie" and beds:
                ok = self.lie(self.rng.choice(beds))
            elif kind == "fetch" and movable:
                ok = self.fetch(self.rng.choice(movable))
            elif kind == "touch" and touchable:
                ok = self.touch(self.rng.choice(touchable))
            elif kind == "idle":
                ok = self.idle()
            elif kind == "gesture":
                ok = self.gesture()
            elif kind == "stroll":
                spot = self._approach(self.pose[sk.PELVIS, :2], 1.5, 4.0)
                ok = spot is not None and self.walk_to(spot, None)
            failures = 0 if ok else failures + 1
        joints = np.concatenate(self.pieces)
        if self.settle_motion:
            joints = _settle.settle(joints, self.scene.grid(), self.scene.index.bounds, self.hand_intervals(len(joints))).joints
        names = sorted(str(n) for n in self.object_tracks)
        pose = None
        if names:
            pose = np.zeros((len(joints), len(names), 7))
            for k, name in enumerate(names):
                start_pose = self.object_tracks[name][0][1][0]
                pose[:, k] = start_pose
                for first, track in self.object_tracks[name]:
                    pose[first: first + len(track), k] = track
                    pose[first + len(track):, k] = track[-1]
        return Sequence("", self.scene.name, joints, names, pose), self.segments


def affordances(scene: Scene) -> set[str]:
    """The activities of ACTIVITIES that ``scene`` has what they need for (seats, beds, movable
    objects with a grasp point, furniture; gestures, idling and strolls need only floor)."""
    objs = list(scene.index.objects.values())
    out = {"gesture", "idle", "stroll"}
    if any(a.kind == "sit" for o in objs for a in o.anchors):
        out.add("sit")
    if any(a.kind == "lie" for o in objs for a in o.anchors):
        out.add("lie")
    if any(a.kind == "grasp" for o in scene.index.dynamic_objects for a in o.anchors):
        out.add("fetch")
    if any(not o.dynamic for o in objs):
        out.add("touch")
    return out


# -- a whole corpus ------------------------------------------------------------------------------
LICENCE = ("built from Bandai-Namco Research Motion (CC BY-NC 4.0: non-commercial use, attribution) and "
           "CMU Graphics Lab Motion Capture Database clips (mocap.cs.cmu.edu, NSF EIA-0196217); "
           "the corpus and anything trained on it are non-commercial")


def scenes_for(split: str, generated: int, seed: int) -> list[str]:
    """Scene references for a split: the library's scenes of that split, plus ``generated``
    procedural rooms (written once under the cache folder, deterministic by seed and split)."""
    from hsi_sim.paths import cache_dir
    from hsi_sim.scene.generate import generate_scenes
    from hsi_sim.scene.loader import library_manifest

    names = [e["name"] for e in library_manifest() if e["split"] == split]
    if generated > 0:
        folder = cache_dir() / "generated_scenes" / f"{split}_{seed}_{generated}"
        manifest = folder / "manifest.json"
        if not manifest.is_file():
            generate_scenes(generated, seed + (0 if split == "train" else 7919), folder, split=split)
        import json

        names += [str(folder / e["path"]) for e in json.loads(manifest.read_text())]
    if not names:
        raise UserError(f"no scenes for split {split!r}; the library manifest lists none")
    return names


def seated_hold_range(hold) -> tuple[float, float] | None:
    """``hold`` ((lo, hi) seconds seated at the end of each sit-down, or None) checked: 0.5 <= lo <= hi <= 10."""
    if hold is None:
        return None
    lo, hi = (float(v) for v in hold)
    if not 0.5 <= lo <= hi <= 10.0:
        raise UserError(f"--seated-hold {lo:g} {hi:g}: give two numbers of seconds, 0.5 <= LO <= HI <= 10")
    return lo, hi


def seat_approach_angle(degrees, focus: tuple[str, ...] | None) -> float | None:
    """``degrees`` (the widest angle off a seat's facing that a focused sit's walk may end at, or
    None for SEAT_ANGLE) checked: 30-180, and only for a build focused on sit_down."""
    if degrees is None:
        return None
    if not 30.0 <= float(degrees) <= 180.0:
        raise UserError(f"--seat-approach {float(degrees):g}: give the widest angle off the seat's facing, 30-180 degrees")
    if not focus or "sit_down" not in focus:
        raise UserError("--seat-approach shapes focused sits only; add --focus sit_down")
    return float(degrees)


def seat_turn_share(share, focus: tuple[str, ...] | None) -> float | None:
    """``share`` (of focused sits that turn on the spot to a random heading before sitting, or None)
    checked: above 0 and at most 1, and only for a build focused on sit_down."""
    if share is None:
        return None
    if not 0.0 < float(share) <= 1.0:
        raise UserError(f"--seat-turn {float(share):g}: give the share of sits that turn first, above 0 and at most 1")
    if not focus or "sit_down" not in focus:
        raise UserError("--seat-turn shapes focused sits only; add --focus sit_down")
    return float(share)


def _source(seed: int, index: int, focus: tuple[str, ...] | None, seated_hold: tuple[float, float] | None = None,
            seat_approach: float | None = None, seat_turn: float | None = None) -> str:
    return (f"hsi-sim corpus build, seed {seed}, sequence {index}" + (f", focus {' '.join(focus)}" if focus else "")
            + (f", seated hold {seated_hold[0]:g}-{seated_hold[1]:g} s" if seated_hold else "")
            + (f", seats approached within {seat_approach:g} deg" if seat_approach else "")
            + (f", {seat_turn:g} of sits turned first" if seat_turn else ""))


def build_one(index: int, scene: str, seed: int, split: str, seconds: tuple[float, float] = (60.0, 180.0),
              focus=None, seated_hold=None, seat_approach=None, seat_turn=None) -> Corpus:
    """Sequence ``index`` (deterministic in (seed, index)) as a one-sequence corpus; ``focus``:
    motion types to favour (:func:`focus_motions`; None: the default mix); ``seated_hold``: (lo, hi)
    seconds seated at the end of each sit-down (None: ``interactions.SEATED_HOLD``);
    ``seat_approach``: the widest angle (deg) off a seat's facing a focused sit's walk ends at
    (:func:`seat_approach_angle`; None: SEAT_ANGLE); ``seat_turn``: the share of focused sits that first
    turn on the spot to a random heading (:func:`seat_turn_share`; None: none)."""
    focus, seated_hold = focus_motions(focus), seated_hold_range(seated_hold)
    seat_approach, seat_turn = seat_approach_angle(seat_approach, focus), seat_turn_share(seat_turn, focus)
    rng = np.random.default_rng([seed, index])
    db = _database()
    builder = SequenceBuilder(load_scene(scene), db, rng, text_split="train" if split == "train" else "all",
                              focus=focus, seated_hold=seated_hold,
                              seat_angle=math.radians(seat_approach) if seat_approach else SEAT_ANGLE,
                              seat_turn=seat_turn or 0.0)
    seq, segs = builder.build(float(rng.uniform(*seconds)))
    seq.name = f"{Path(scene).stem}_{index:05d}"
    seq.scene = scene  # the reference it was loaded by: a library name, or a generated room's path
    seq.source = _source(seed, index, focus, seated_hold, seat_approach, seat_turn)
    return Corpus([seq], segs, {})


_DB: LocomotionDatabase | None = None


def _database() -> LocomotionDatabase:
    global _DB
    if _DB is None:
        _DB = _locomotion.LocomotionDatabase.build()
    return _DB


def _shard(out: Path, index: int) -> Path:
    return out / "shards" / f"{index:05d}"


def _build_shard(args: tuple) -> tuple[int, float]:
    index, scene, seed, split, out, focus, seated_hold, seat_approach, seat_turn = args
    corpus = build_one(index, scene, seed, split, focus=focus, seated_hold=seated_hold, seat_approach=seat_approach,
                       seat_turn=seat_turn)
    corpus.save(_shard(Path(out), index))
    return index, corpus.sequences[0].frames / FPS


def focus_scenes(scenes: list[str], focus: tuple[str, ...], seed: int) -> list[str]:
    """The scene cycle of a focused build: each scene as many times as it affords focused
    activities (focused on sit_down and lie_down: a bedroom twice, a shop not at all; every scene
    once if none affords any), in an order shuffled by ``seed``."""
    wanted = {FOCUS_ACTIVITY[m] for m in focus}
    weights = [len(wanted & affordances(load_scene(ref))) for ref in scenes]
    if not any(weights):
        weights = [1] * len(scenes)
    cycle = [ref for ref, w in zip(scenes, weights) for _ in range(w)]
    return [cycle[i] for i in np.random.default_rng([seed, 1]).permutation(len(cycle))]


def build_corpus(out: str | os.PathLike, split: str = "train", hours: float = 1.0, seed: int = 0, workers: int = 1,
                 generated: int = 8, progress: bool = True, focus=None, seated_hold=None,
                 seat_approach=None, seat_turn=None) -> Corpus:
    """Build sequences until ``hours`` of motion exist (shards under ``out/shards`` are kept, so an
    interrupted build resumes where it stopped), then merge them into ``out`` (index.json +
    arrays.npz). Sequence i uses scene i mod len(scenes) and the random stream (seed, i).

    ``focus`` (motion types, :func:`focus_motions`): favour the activities that make them
    (FOCUS_SHARE of the draws, :func:`activity_weights`) with varied approaches, and cycle through
    the scenes that afford them (:func:`focus_scenes`); the corpus's meta records it.
    ``seated_hold`` ((lo, hi) s, :func:`seated_hold_range`): how long each sit-down stays seated
    before its stand-up (None: the clip's own 0.8-1.4 s). ``seat_approach`` (deg,
    :func:`seat_approach_angle`): focused sits' walks end within it of the seat's facing (None:
    SEAT_ANGLE). ``seat_turn`` (:func:`seat_turn_share`): that share of focused sits turns on the spot
    to a random heading before sitting. Shards of other settings (seed, focus, seated hold, seat approach,
    seat turn) in ``out`` are refused."""
    from concurrent.futures import ProcessPoolExecutor

    from tqdm import tqdm

    if split not in ("train", "eval"):
        raise UserError(f"--split must be train or eval, got {split!r}")
    if hours <= 0 or workers < 1:
        raise UserError("--hours must be positive and --workers at least 1")
    focus, seated_hold = focus_motions(focus), seated_hold_range(seated_hold)
    seat_approach, seat_turn = seat_approach_angle(seat_approach, focus), seat_turn_share(seat_turn, focus)
    out = Path(out)
    try:
        (out / "shards").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot write to {out} ({exc.strerror}); choose another --out") from exc
    scenes = scenes_for(split, generated, seed)
    if focus is not None:
        scenes = focus_scenes(scenes, focus, seed)
    done: dict[int, float] = {}
    for shard in sorted((out / "shards").glob("[0-9]*")):
        if (shard / "index.json").is_file():
            seq = Corpus.load(shard).sequences[0]
            if seq.source != _source(seed, int(shard.name), focus, seated_hold, seat_approach, seat_turn):
                raise UserError(f"{shard} was built by another build ({seq.source}); use another --out or the same settings")
            done[int(shard.name)] = seq.frames / FPS
    target = hours * 3600.0
    bar = tqdm(total=int(target), unit="s", desc=f"corpus {split} (seconds of motion)", disable=not progress)
    bar.update(int(sum(done.values())))
    index = 0
    try:
        with ProcessPoolExecutor(max_workers=workers) if workers > 1 else _Serial() as pool:
            while sum(done.values()) < target:
                batch = []
                while len(batch) < max(workers, 1) * 2:
                    if index not in done:
                        batch.append((index, scenes[index % len(scenes)], seed, split, str(out), focus, seated_hold,
                                      seat_approach, seat_turn))
                    index += 1
                for i, seconds in pool.map(_build_shard, batch):
                    done[i] = seconds
                    bar.update(int(seconds))
                    if sum(done.values()) >= target:
                        break
    finally:
        bar.close()
    return merge_shards(out, split, seed, focus, seated_hold, seat_approach, seat_turn)


class _Serial:
    """``ProcessPoolExecutor``'s map, in this process."""

    def __enter__(self) -> "_Serial":
        return self

    def __exit__(self, *exc) -> None:
        return None

    def map(self, fn, items):
        return map(fn, items)


def merge_shards(out: Path, split: str, seed: int, focus: tuple[str, ...] | None = None,
                 seated_hold: tuple[float, float] | None = None, seat_approach: float | None = None,
                 seat_turn: float | None = None) -> Corpus:
    """All shards under ``out/shards`` as one corpus saved in ``out`` (meta: split, seed, hours,
    licence, and the focus / seated hold / seat approach / seat turn of a build that set them)."""
    sequences, segments = [], []
    for shard in sorted((out / "shards").glob("[0-9]*")):
        if not (shard / "index.json").is_file():
            continue
        part = Corpus.load(shard)
        for seg in part.segments:
            seg.sequence += len(sequences)
        sequences += part.sequences
        segments += part.segments
    corpus = Corpus(sequences, segments, {"split": split, "seed": seed, "hours": 0.0, "licence": LICENCE})
    if focus:
        corpus.meta["focus"] = list(focus)
    if seated_hold:
        corpus.meta["seated_hold_s"] = list(seated_hold)
    if seat_approach:
        corpus.meta["seat_approach_deg"] = seat_approach
    if seat_turn:
        corpus.meta["seat_turn"] = seat_turn
    corpus.meta["hours"] = round(corpus.hours, 4)
    corpus.save(out)
    return corpus
