"""Instruction -> grounded stages in the corpus's conventions (``corpus/build.py``), so the model
sees the texts and goals it was trained on.

Per step (:mod:`hsi_sim.planner.decompose`), with the character standing up first whenever it
sits or lies and the step needs its feet:

- sit on X: walk (locomotion "walk", or "carry" with something in hand) to the spot 0.6 m in
  front of X's sit anchor (the nearest walkable one within 0.4 m, snapped onto the 0.3 m
  planning map within 0.6 m, like ``SequenceBuilder.sit`` / ``walk_to``; of several anchors the
  one whose spot is nearest the character), then scene_interaction sit_down with pelvis_goal =
  ``seating.sit_target`` (the anchor moved forward on deep seats);
- lie on X: walk beside the lie anchor (0.85 m to either side, the nearer), lie_down with
  pelvis_goal = the lie anchor; stand up / get up: stand_up when sitting, get_up when lying;
- pick up X: walk to the planning-map cell 0.45-0.75 m from the grasp point that the character
  walks to soonest (in its connected part of the floor; every spot below is chosen so), reach
  pick_up with hand_goal = the grasp point at the object's current pose, hand = right unless the
  grasp point is more than CLEARLY_LEFT m to the left of the arrival heading; "pick up X and put
  it on Y" takes, of X's kind, the nearest one with room on Y; a walk to a grasp, place or touch
  spot carries the hand goal (``Stage.reach_for``: it may end once that is within reach);
- put X on Y: carry to a cell 0.45-0.75 m from Y's place anchor (the one nearest COMFORT_Z m
  high that has free room for X), release put_down with hand_goal = the free surface point nearest
  the spot (``placing.free_place_point``: X as it rests, at any yaw, goes into nothing there;
  z = surface + the object's base offset + 2 mm); a Y without room gives way to another of its
  kind with room, else a one-line error (clear it first or name another surface); carry X to Y =
  pick up when needed + put (a carry walk only, when Y has no surface); touch X: reach "reach" to X's place anchor (or top) + 1 cm;
- in-place actions with an object (drink, read, use the remote ...): pick the object up if it
  is not in hand, then hand_held (need_scene False); gestures: hand_held, need_scene False, after
  a walk to the nearest spot with GESTURE_CLEARANCE m of free floor when standing without one.

Texts are the first training-split corpus form whose slots are exactly the ones known (else
the first using fewer), filled with the categories' plain words ("walk to the sofa", "put the
cup on the coffee table"). An explicit ``goal`` (x, y, z) m applies to the LAST step that can
take one: the pelvis goal (x, y) of a walk, the hand goal of a pick up, touch or put. Object
poses are the planner's expectation: they start at the scene's initial state (or
``object_poses``) and follow each plan's put-downs, so successive plans chain.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from hsi_sim.corpus.seating import sit_target
from hsi_sim.errors import UserError
from hsi_sim.planner.decompose import Decomposer, Ref, RuleDecomposer, Step
from hsi_sim.planner.grounding import Grounder, footprint_distance, object_list, word
from hsi_sim.planner.placing import free_place_point, scene_object_poses
from hsi_sim.planner.stages import CharacterState, Plan, Stage
from hsi_sim.rotations import quat_to_matrix
from hsi_sim.scene import Scene
from hsi_sim.scene.loader import Anchor, SceneObject
from hsi_sim.vocabulary.actions import (GESTURE_CLEARANCE, GESTURES, HAND_HELD_ACTIONS, PLAN_CLEARANCE,
                                       TEXT_KEY)
from hsi_sim.vocabulary.texts import HELD_OUT_EVERY, TEMPLATES

SEAT_FRONT = 0.6  # m in front of a sit anchor where the walk ends (SequenceBuilder.sit)
SEAT_AROUND = (0.4, 0.9)  # m from a sit anchor when its front is blocked
LIE_SIDE = 0.85  # m beside a lie anchor
LIE_AROUND = (0.45, 1.1)  # m from a lie anchor when both its sides are blocked at LIE_SIDE
APPROACH = (0.45, 0.75)  # m from a grasp point / place anchor (SequenceBuilder.fetch / put_away)
TOUCH_APPROACH = (0.45, 0.7)
NEAR_FURNITURE = (0.3, 0.8)  # m from a footprint when walking to furniture without anchors
ARRIVED = 0.3  # m: no walk when the character is already this close to the spot
REACH_ARRIVE = 0.12  # m: a walk to a grasp / place / touch spot arrives this close to it (Stage.arrive_m)
APPROACH_NEAR = (0.5, 0.62)  # m: the part of APPROACH tried first, so a spot is well within arm's reach
APPROACH_FAR = (0.75, 0.85)  # m: tried when APPROACH has no free floor (the reach guidance leans the body)
CLEARLY_LEFT = 0.25  # m to the left of the heading before the left hand reaches
COMFORT_Z = 0.8  # m: of several place anchors the one nearest this height
STROLL = (1.5, 4.0)  # m: a free walk ends this far away (the corpus's stroll)
GOAL_VERBS = ("walk", "walk_free", "pick_up", "put_down", "carry", "touch")
HAND_Z = (0.0, 2.0)  # m: the heights an explicit hand goal may have (the floor to an outstretched arm)
HAND_BURIED_M = 0.02  # a hand goal deeper than this inside static geometry is refused
#: forms preferred over the first one, where that one is shared with another motion
PREFERRED = {"stand_up": "stand up from the {obj}", "get_up": "get out of the {obj}"}


def stage_text(motion: str, obj: str | None = None, dest: str | None = None) -> str:
    """The corpus sentence for ``motion`` with categories ``obj`` / ``dest`` as plain words: the
    first training form whose slots are exactly those given (else a subset of them)."""
    key = TEXT_KEY.get(motion, motion)
    forms = [f for i, f in enumerate(TEMPLATES[key]) if i % HELD_OUT_EVERY != HELD_OUT_EVERY - 1]
    have = {s for s, c in (("{obj}", obj), ("{dest}", dest)) if c}
    slots = {f: {s for s in ("{obj}", "{dest}") if s in f} for f in forms}
    pick = PREFERRED.get(motion) if PREFERRED.get(motion) in forms and slots[PREFERRED[motion]] == have else None
    pick = pick or next((f for f in forms if slots[f] == have), None) or next((f for f in forms if slots[f] <= have))
    return pick.format(obj=word(obj) if obj else "", dest=word(dest) if dest else "")


def _unit(yaw: float) -> np.ndarray:
    return np.array([math.cos(yaw), math.sin(yaw)])


def _has_place(o: SceneObject) -> bool:
    """Furniture with a place surface (things can be put on it)."""
    return not o.dynamic and any(a.kind == "place" for a in o.anchors)


@dataclass
class _World:
    """What planning one instruction changes: the character and where the objects are."""

    state: CharacterState
    object_pose: dict[str, np.ndarray]  # (7,) world position + quaternion (w, x, y, z)
    last: str | None = None  # the last object named (for "it" with nothing in hand)
    last_place: str | None = None  # the last furniture named (for "there")
    then_on: Ref | None = None  # the step being planned is a pick-up whose object the next step puts there


class Planner:
    """``Planner(scene, decomposer=None)``; :meth:`plan` turns an instruction into a :class:`Plan`.

    ``decomposer``: any :class:`~hsi_sim.planner.decompose.Decomposer` (default: the rule one);
    ``grounder``: a :class:`~hsi_sim.planner.grounding.Grounder` (default: MiniLM embeddings)."""

    def __init__(self, scene: Scene, decomposer: Decomposer | None = None, grounder: Grounder | None = None,
                 make_room: bool = True) -> None:
        self.scene = scene
        self.decomposer = decomposer or RuleDecomposer()
        self.grounder = grounder or Grounder(scene)
        self.make_room = make_room
        self.nav = scene.walkable()
        self.map = scene.walkable(PLAN_CLEARANCE)
        self._labels = ndimage.label(self.map.walkable, structure=np.ones((3, 3)))[0]
        self._map_xy = self.map.to_xy(np.argwhere(self.map.walkable))
        self._map_label = self._labels[self.map.walkable]
        data = scene.make_data()
        self.object_pose: dict[str, np.ndarray] = scene_object_poses(scene, data)
        self._grasp_local: dict[str, np.ndarray] = {}
        for o in scene.index.dynamic_objects:
            pose = self.object_pose[o.name]
            g = next((a for a in o.anchors if a.kind == "grasp"), None)
            if g is not None:  # the grasp point in the object's frame
                self._grasp_local[o.name] = quat_to_matrix(pose[3:]).T @ (g.pos - pose[:3])
        self._initial_pose = {k: v.copy() for k, v in self.object_pose.items()}
        self._scratch = data  # for the free-room search's contact queries
        self._room_memo: dict[tuple, np.ndarray | None] = {}
        self._walk_memo: dict[tuple, np.ndarray] = {}  # the last character position's walking distances

    def set_object_poses(self, poses: dict[str, np.ndarray]) -> None:
        """Where the dynamic objects are now, {name: (7,) position m + quaternion (w, x, y, z)}."""
        for k, v in poses.items():
            if k not in self.object_pose:
                raise UserError(f"{k!r} is not a dynamic object of {self.scene.name}; dynamic objects: "
                                f"{object_list(self.scene, self.object_pose)}")
            self.object_pose[k] = np.asarray(v, np.float64).reshape(7).copy()

    def reset(self) -> None:
        """Objects back where the scene file puts them."""
        self.object_pose = {k: v.copy() for k, v in self._initial_pose.items()}

    # -- the entry point -------------------------------------------------------------------------
    def plan(self, instruction: str, state: CharacterState, goal: np.ndarray | None = None,
             object_poses: dict[str, np.ndarray] | None = None) -> Plan:
        """Stages for ``instruction`` from ``state`` (not modified). Returns a :class:`Plan` whose
        ``final_state`` is the expected state after its last stage (position, heading, posture,
        held object, seat); the planner's object poses advance with the plan's put-downs.
        ``goal`` (x, y[, z]) m overrides the grounding of the last step that takes a goal;
        ``object_poses`` {name: (7,)} replaces the expected poses first (e.g. from the simulation)."""
        if object_poses:
            self.set_object_poses(object_poses)
        steps = self.decomposer.decompose(instruction)
        g = None if goal is None else np.asarray(goal, np.float64).ravel()
        goal_at = None
        if g is not None:
            if g.shape not in ((2,), (3,)):
                raise UserError(f"a goal is (x, y) or (x, y, z) in metres, got {g.tolist()}")
            hits = [i for i, s in enumerate(steps) if s.verb in GOAL_VERBS]
            if not hits:
                raise UserError(f"the goal {g.tolist()} applies to walking, picking up, touching or putting down; "
                                f"{instruction!r} has none of these")
            goal_at = hits[-1]
            if g.shape == (3,) and steps[goal_at].verb not in ("walk", "walk_free"):
                self._check_hand_goal(g)
        st = copy.deepcopy(state)
        st.pelvis_xy = np.asarray(st.pelvis_xy, np.float64).reshape(2)
        world = _World(st, {k: v.copy() for k, v in self.object_pose.items()})
        stages: list[Stage] = []
        for i, step in enumerate(steps):
            nxt = steps[i + 1] if i + 1 < len(steps) and i + 1 != goal_at else None
            world.then_on = (nxt.dest if nxt is not None and nxt.verb == "put_down" and nxt.dest is not None
                             and (nxt.obj is None or nxt.obj.is_pronoun) else None)
            stages += self._step(step, world, g if i == goal_at else None)
        self.object_pose = world.object_pose
        return Plan(instruction, stages, final_state=world.state)

    def _step(self, step: Step, w: _World, goal: np.ndarray | None) -> list[Stage]:
        v = step.verb
        if v == "walk":
            return self._walk(step, w, goal)
        if v == "walk_free":
            return self._walk_free(w, goal)
        if v == "turn":
            w.state.heading = float((w.state.heading + math.pi + math.pi) % (2 * math.pi) - math.pi)
            return [Stage("locomotion", "turn", stage_text("turn"), pelvis_goal=w.state.pelvis_xy.copy())]
        if v == "idle":
            return [Stage("hand_held", "idle", stage_text("idle"), need_scene=False)]
        if v == "sit":
            return self._sit(step, w)
        if v == "lie":
            return self._lie(step, w)
        if v == "stand":
            return self._stand(w)
        if v == "pick_up":
            return self._pick_up(step.obj, w, goal)
        if v == "put_down":
            return self._put(step.obj, step.dest, w, goal)
        if v == "carry":
            return self._carry(step, w, goal)
        if v == "touch":
            return self._touch(step, w, goal)
        if v in GESTURES:
            return self._gesture(v, w)
        return self._hand_held(step, w)

    # -- grounding -------------------------------------------------------------------------------
    def _centre(self, w: _World) -> Callable[[str], np.ndarray]:
        def centre(name: str) -> np.ndarray:
            o = self.scene.index.objects[name]
            if o.dynamic and name in w.object_pose:
                return w.object_pose[name][:2]
            return o.aabb.mean(axis=0)[:2]

        return centre

    def _ground(self, ref: Ref, w: _World, allowed: Callable[[SceneObject], bool] | None, what: str,
                dynamic: bool | None = None) -> str:
        """The object ``ref`` names: "it" = the held object (else the last one named), "there" =
        the last furniture named; otherwise :meth:`Grounder.ground`."""
        if ref.is_pronoun or ref.is_place_pronoun:
            pool = [w.state.held, w.last, w.last_place] if ref.is_pronoun else [w.last_place, w.last]
            for name in pool:
                if name is not None and (allowed is None or allowed(self.scene.index.objects[name])):
                    return name
            raise UserError(f"{ref.words!r} refers to nothing: name the object to {what or 'use'}, "
                            f"e.g. 'the cup'; objects: {object_list(self.scene)}")
        name = self.grounder.ground(ref.words, ref.near, w.state.pelvis_xy, allowed, what, self._centre(w))
        w.last = name
        if not self.scene.index.objects[name].dynamic:
            w.last_place = name
        return name

    def _cat(self, name: str | None) -> str | None:
        return None if name is None else self.scene.index.objects[name].category

    # -- floor spots -----------------------------------------------------------------------------
    def _component(self, xy: np.ndarray) -> int:
        """Label of the part of the planning map the character is on (0 if none within 1 m)."""
        spot = xy if self.map.is_walkable(xy) else self.map.nearest_walkable(xy, 1.0)
        if spot is None:
            return 0
        ij = self.map.to_cell(spot)
        return int(self._labels[ij[0], ij[1]])

    def _spot(self, w: _World, distance: np.ndarray, lo: float, hi: float) -> np.ndarray | None:
        """The planning-map cell with ``lo`` <= distance <= ``hi`` (``distance`` per map cell) the
        character walks to soonest (:meth:`_walk_lengths`; the straight line on a tie, 4 cm steps), on
        its part of the floor; None when there is none."""
        ok = (distance >= lo) & (distance <= hi)
        comp = self._component(w.state.pelvis_xy)
        if comp:
            ok &= self._map_label == comp
        if not ok.any():
            return None
        idx = np.flatnonzero(ok)
        d = np.linalg.norm(self._map_xy[idx] - w.state.pelvis_xy, axis=1)
        walk = np.round(self._walk_lengths(w)[idx] / self.map.cell)
        return self._map_xy[idx[np.lexsort((d, walk))[0]]].copy()

    def _walk_lengths(self, w: _World) -> np.ndarray:
        """Walking distance (m) from the character to each planning-map cell (``_map_xy``'s order), inf
        where none leads; the straight line where the character is off the map (more than 1 m)."""
        key = tuple(np.round(w.state.pelvis_xy, 3))
        if key not in self._walk_memo:
            try:
                field = self.map.walking_distance(w.state.pelvis_xy, snap=1.0)[self.map.walkable]
            except UserError:
                field = np.linalg.norm(self._map_xy - w.state.pelvis_xy, axis=1)
            self._walk_memo = {key: field}
        return self._walk_memo[key]

    def _snap(self, xy: np.ndarray | None, w: _World) -> np.ndarray | None:
        """``xy`` on the planning map (itself, else the nearest cell within 0.6 m: walk_to's snap),
        None when off it or not on the character's part of the floor."""
        if xy is None:
            return None
        spot = xy if self.map.is_walkable(xy) else self.map.nearest_walkable(xy, 0.6)
        if spot is None:
            return None
        comp = self._component(w.state.pelvis_xy)
        return spot if comp == 0 or self._component(spot) == comp else None

    def _reach_spot(self, point: np.ndarray, w: _World, far: bool = False) -> np.ndarray | None:
        """A spot in arm's reach of ``point`` (x, y), nearest the character: APPROACH_NEAR m from
        it, else APPROACH, else (``far``) APPROACH_FAR; None when there is none."""
        distance = np.linalg.norm(self._map_xy - np.asarray(point)[:2], axis=1)
        for band in (APPROACH_NEAR, APPROACH, APPROACH_FAR)[: 3 if far else 2]:
            spot = self._spot(w, distance, *band)
            if spot is not None:
                return spot
        return None

    def _around(self, point: np.ndarray, w: _World, band: tuple[float, float], name: str) -> np.ndarray:
        """A spot ``band`` m from ``point`` (x, y) nearest the character; for APPROACH,
        :meth:`_reach_spot` (a grasp behind a chair at a desk: from a little farther, leaning)."""
        if band == APPROACH:
            spot = self._reach_spot(point, w, far=True)
        else:
            spot = self._spot(w, np.linalg.norm(self._map_xy - np.asarray(point)[:2], axis=1), *band)
        if spot is None:
            raise UserError(self._unreachable(name, f"no free floor {band[0]:.2f}-{band[1]:.2f} m from it"))
        return spot

    def _unreachable(self, name: str, why: str) -> str:
        return f"cannot reach the {word(self._cat(name))} ({name}) in {self.scene.name}: {why}"

    def _seat_spot(self, a: Anchor, w: _World) -> np.ndarray | None:
        """SEAT_FRONT m in front of a sit anchor (the corpus's spot); for a seat tucked under a desk or
        table, where that is not free, the planning-map cell SEAT_AROUND m from the anchor most in
        front of it (largest cosine to the facing, in 0.1 steps; then nearest the character)."""
        front = a.pos[:2] + SEAT_FRONT * _unit(a.facing)
        spot = self._snap(front if self.nav.is_walkable(front) else self.nav.nearest_walkable(front, 0.4), w)
        if spot is not None:
            return spot
        return self._ring_cell(a.pos[:2], SEAT_AROUND, _unit(a.facing), w)

    def _ring_cell(self, centre: np.ndarray, ring: tuple[float, float], direction: np.ndarray, w: _World,
                   either_way: bool = False) -> np.ndarray | None:
        """The planning-map cell ``ring`` (min, max) m from ``centre``, in the character's part of the
        floor, most along ``direction`` (its cosine, or with ``either_way`` its |cosine|, in 0.1 steps;
        then nearest the character); None when the ring has no free cell."""
        rel = self._map_xy - centre
        d = np.linalg.norm(rel, axis=1)
        ok = (d >= ring[0]) & (d <= ring[1])
        comp = self._component(w.state.pelvis_xy)
        if comp:
            ok &= self._map_label == comp
        if not ok.any():
            return None
        idx = np.flatnonzero(ok)
        cos = (rel[idx] @ direction) / d[idx]
        along = np.round(np.abs(cos) if either_way else cos, 1)
        near = np.linalg.norm(self._map_xy[idx] - w.state.pelvis_xy, axis=1)
        return self._map_xy[idx[np.lexsort((near, -along))[0]]].copy()

    def _bed_spots(self, a: Anchor, w: _World) -> list[np.ndarray]:
        """LIE_SIDE m to either side of a lie anchor (the corpus's spots); where neither is free (a sofa
        with a coffee table in front of it), the planning-map cell LIE_AROUND m from the anchor most to
        one side of it (largest |cosine| to the side, in 0.1 steps; then nearest the character)."""
        side = np.array([-math.sin(a.facing), math.cos(a.facing)])
        spots = [self._snap(self.nav.nearest_walkable(a.pos[:2] + s * LIE_SIDE * side, 0.4), w) for s in (1.0, -1.0)]
        spots = [s for s in spots if s is not None]
        if spots:
            return spots
        beside = self._ring_cell(a.pos[:2], LIE_AROUND, side, w, either_way=True)
        return [] if beside is None else [beside]

    def _nearest(self, items, w: _World):
        return min(items, key=lambda it: float(np.linalg.norm(it[1] - w.state.pelvis_xy)))

    # -- stages ----------------------------------------------------------------------------------
    def _walk_stage(self, w: _World, spot: np.ndarray, target: str | None, to_category: str | None,
                    arrive_m: float | None = None, reach_for: np.ndarray | None = None) -> list[Stage]:
        """A locomotion stage to ``spot`` (none when already within ARRIVED m): "carry" texts with
        an object in hand (to the furniture nearest ``spot`` without a destination: every carry
        text of the corpus names one), "walk" texts otherwise ("walk_free" ones without a destination);
        ``arrive_m``: its arrival tolerance (Stage.arrive_m); ``reach_for``: the next stage's hand goal (Stage.reach_for)."""
        here = w.state.pelvis_xy
        if np.linalg.norm(spot - here) < ARRIVED:
            return []
        try:
            path = self.map.shortest_path(here, spot, snap=1.0)
        except UserError:
            what = f"the {word(to_category)} ({target})" if target else f"({spot[0]:.2f}, {spot[1]:.2f})"
            raise UserError(f"cannot reach {what} in {self.scene.name} from ({here[0]:.2f}, {here[1]:.2f}): "
                            "furniture closes every way; choose another target") from None
        held = w.state.held
        if held is not None:  # every carry text names where to: a goal point gets the nearest furniture's word
            dest = to_category or min((o for o in self.scene.index.objects.values() if not o.dynamic),
                                      key=lambda o: footprint_distance(spot, o.aabb)).category
            stage = Stage("locomotion", "carry", stage_text("carry", self._cat(held), dest),
                          target=target, pelvis_goal=spot, arrive_m=arrive_m, reach_for=reach_for)
        else:
            stage = Stage("locomotion", "walk", stage_text("walk", to_category) if to_category else stage_text("walk_free"),
                          target=target, pelvis_goal=spot, arrive_m=arrive_m, reach_for=reach_for)
        d = path[-1] - path[-2] if len(path) >= 2 else spot - here
        if np.linalg.norm(d) > 1e-6:
            w.state.heading = float(math.atan2(d[1], d[0]))
        w.state.pelvis_xy = np.asarray(spot, np.float64).copy()
        return [stage]

    def _stand(self, w: _World) -> list[Stage]:
        """stand_up (sitting) / get_up (lying) as scene_interaction; nothing when standing. The
        character is then expected at the spot it walked to before sitting (or lying) down."""
        st = w.state
        if st.posture == "standing":
            return []
        seat = st.seat
        motion = "get_up" if st.posture == "lying" else "stand_up"
        stage = Stage("scene_interaction", motion, stage_text(motion, self._cat(seat)), target=seat,
                      anchor="lie" if motion == "get_up" else "sit")
        spot = None
        if seat is not None:
            obj = self.scene.index.objects[seat]
            kind = "lie" if motion == "get_up" else "sit"
            anchors = [a for a in obj.anchors if a.kind == kind]
            if anchors:
                a = min(anchors, key=lambda a: float(np.linalg.norm(a.pos[:2] - st.pelvis_xy)))
                stage.anchor_site = a.name
                spots = self._bed_spots(a, w) if kind == "lie" else [self._seat_spot(a, w)]
                spots = [s for s in spots if s is not None]
                spot = min(spots, key=lambda s: float(np.linalg.norm(s - st.pelvis_xy))) if spots else None
        if spot is None:
            spot = self.map.nearest_walkable(st.pelvis_xy, 1.0)
        if spot is not None:
            st.pelvis_xy = spot.copy()
        st.posture, st.seat = "standing", None
        return [stage]

    def _walk(self, step: Step, w: _World, goal: np.ndarray | None) -> list[Stage]:
        stages = self._stand(w)
        if goal is not None:  # the goal says where to go: the phrase need not name an object of the scene
            try:
                name = self._ground(step.obj, w, None, "walk to") if step.obj is not None else None
                category = self._cat(name)
            except UserError:
                name, category = None, step.obj.words  # "walk to the window": the text keeps the user's word
            return stages + self._walk_stage(w, self._goal_xy(goal), name, category)
        name = self._ground(step.obj, w, None, "walk to") if step.obj is not None else None
        return stages + self._walk_stage(w, self._destination(name, w), name, self._cat(name))

    def _walk_free(self, w: _World, goal: np.ndarray | None) -> list[Stage]:
        stages = self._stand(w)
        if goal is not None:
            spot = self._goal_xy(goal)
        else:
            ahead = w.state.pelvis_xy + 2.5 * _unit(w.state.heading)
            d = np.linalg.norm(self._map_xy - w.state.pelvis_xy, axis=1)
            ok = (d >= STROLL[0]) & (d <= STROLL[1])
            comp = self._component(w.state.pelvis_xy)
            ok &= (self._map_label == comp) if comp else True
            if not ok.any():
                raise UserError(f"no free floor {STROLL[0]}-{STROLL[1]} m from the character in {self.scene.name}")
            idx = np.flatnonzero(ok)
            spot = self._map_xy[idx[int(np.argmin(np.linalg.norm(self._map_xy[idx] - ahead, axis=1)))]].copy()
        return stages + self._walk_stage(w, spot, None, None)

    def _check_hand_goal(self, goal: np.ndarray) -> None:
        """An explicit hand goal (x, y, z): inside the room, within the hands' height range and not
        buried in furniture (UserError otherwise)."""
        if not self.scene.index.inside(goal[:2]):
            raise UserError(f"the hand goal {np.round(goal, 2).tolist()} is outside the room {self.scene.name} "
                            f"(bounds {np.round(self.scene.index.bounds, 2).tolist()}); choose a point inside it")
        if not HAND_Z[0] <= goal[2] <= HAND_Z[1]:
            raise UserError(f"the hand goal {np.round(goal, 2).tolist()} is {goal[2]:.2f} m above the floor; the "
                            f"character's hands reach {HAND_Z[0]:g}-{HAND_Z[1]:g} m: choose a height in that range")
        depth = -float(self.scene.grid().signed_distance(goal[None])[0])
        if depth > HAND_BURIED_M:
            inside = [o.name for o in self.scene.index.objects.values() if not o.dynamic
                      and np.all(goal >= o.aabb[0]) and np.all(goal <= o.aabb[1])]
            what = f" ({inside[0]})" if inside else ""
            raise UserError(f"the hand goal {np.round(goal, 2).tolist()} is {depth:.2f} m inside furniture{what}; "
                            "choose a point on or above its surface")

    def _goal_xy(self, goal: np.ndarray) -> np.ndarray:
        """An explicit pelvis goal: inside the room and on the walkable floor (UserError otherwise)."""
        xy = goal[:2].copy()
        if not self.scene.index.inside(xy):
            raise UserError(f"goal ({xy[0]:.2f}, {xy[1]:.2f}) is outside the room {self.scene.name} "
                            f"(bounds {np.round(self.scene.index.bounds, 2).tolist()}); choose a point inside it")
        if not self.nav.is_walkable(xy):
            raise UserError(f"goal ({xy[0]:.2f}, {xy[1]:.2f}) is inside furniture or closer than "
                            f"{self.nav.clearance:.2f} m to an obstacle in {self.scene.name}; choose a free spot")
        return xy

    def _destination(self, name: str, w: _World) -> np.ndarray:
        """Where walking to ``name`` ends, as the corpus walks to it: in front of its nearest seat,
        beside its bed, at a grasp or place approach spot, else 0.3-0.8 m from its footprint."""
        obj = self.scene.index.objects[name]
        seats = [(a, self._seat_spot(a, w)) for a in obj.anchors if a.kind == "sit"]
        seats = [(a, s) for a, s in seats if s is not None]
        if seats:
            return self._nearest(seats, w)[1]
        beds = [(a, s) for a in obj.anchors if a.kind == "lie" for s in self._bed_spots(a, w)]
        if beds:
            return self._nearest(beds, w)[1]
        if obj.dynamic and name in self._grasp_local:
            return self._around(self._grasp_point(name, w), w, APPROACH, name)
        places = [a for a in obj.anchors if a.kind == "place"]
        if places:
            spot = self._place_spot(self._place_anchor(obj, w), w)
            if spot is not None:
                return spot
        spot = self._spot(w, footprint_distance(self._map_xy, obj.aabb), *NEAR_FURNITURE)
        if spot is None:
            raise UserError(self._unreachable(name, "no free floor next to it"))
        return spot

    def _sit(self, step: Step, w: _World) -> list[Stage]:
        sittable = lambda o: any(a.kind == "sit" for a in o.anchors)  # noqa: E731
        name = self._seat_for(step.obj, w, sittable, "sit on")
        if w.state.posture == "sitting" and w.state.seat == name:
            return []
        stages = self._stand(w)
        obj = self.scene.index.objects[name]
        seats = [(a, self._seat_spot(a, w)) for a in obj.anchors if a.kind == "sit"]
        seats = [(a, s) for a, s in seats if s is not None]
        if not seats:
            raise UserError(self._unreachable(name, "no free floor in front of its seat"))
        a, spot = self._nearest(seats, w)
        stages += self._walk_stage(w, spot, name, obj.category)
        target = sit_target(self.scene.grid(), self.scene.index.bounds, a.pos, a.facing)
        stages.append(Stage("scene_interaction", "sit_down", stage_text("sit_down", obj.category), target=name,
                            pelvis_goal=target[:2], anchor="sit", anchor_site=a.name))
        w.state.posture, w.state.seat = "sitting", name
        w.state.pelvis_xy, w.state.heading = target[:2].copy(), float(a.facing)
        return stages

    def _lie(self, step: Step, w: _World) -> list[Stage]:
        lieable = lambda o: any(a.kind == "lie" for a in o.anchors)  # noqa: E731
        name = self._seat_for(step.obj, w, lieable, "lie on")
        if w.state.posture == "lying" and w.state.seat == name:
            return []
        stages = self._stand(w)
        obj = self.scene.index.objects[name]
        beds = [(a, s) for a in obj.anchors if a.kind == "lie" for s in self._bed_spots(a, w)]
        if not beds:
            raise UserError(self._unreachable(name, "no free floor beside it"))
        a, spot = self._nearest(beds, w)
        stages += self._walk_stage(w, spot, name, obj.category)
        stages.append(Stage("scene_interaction", "lie_down", stage_text("lie_down", obj.category), target=name,
                            pelvis_goal=a.pos[:2], anchor="lie", anchor_site=a.name))
        w.state.posture, w.state.seat = "lying", name
        w.state.pelvis_xy, w.state.heading = a.pos[:2].copy(), float(a.facing)
        return stages

    def _seat_for(self, ref: Ref | None, w: _World, allowed: Callable[[SceneObject], bool], what: str) -> str:
        """The named seat / bed; with none named, the last furniture named if it fits, else the nearest."""
        if ref is not None:
            return self._ground(ref, w, allowed, what)
        for name in (w.last_place, w.state.seat):
            if name is not None and allowed(self.scene.index.objects[name]):
                return name
        able = [o for o in self.scene.index.objects.values() if allowed(o)]
        if not able:
            raise UserError(f"there is nothing to {what} in {self.scene.name}; objects: {object_list(self.scene)}")
        return min(able, key=lambda o: footprint_distance(w.state.pelvis_xy, o.aabb)).name

    # -- hands -----------------------------------------------------------------------------------
    def _grasp_point(self, name: str, w: _World) -> np.ndarray:
        """The grasp anchor at the object's current pose: R(q) p_local + t (m)."""
        pose = w.object_pose[name]
        return quat_to_matrix(pose[3:]) @ self._grasp_local[name] + pose[:3]

    def _hand_for(self, w: _World, target: np.ndarray) -> str:
        left = np.array([-math.sin(w.state.heading), math.cos(w.state.heading)])
        return "left" if float(left @ (np.asarray(target)[:2] - w.state.pelvis_xy)) > CLEARLY_LEFT else "right"

    def _pick_up(self, ref: Ref | None, w: _World, goal: np.ndarray | None) -> list[Stage]:
        graspable = lambda o: o.dynamic and o.name in self._grasp_local  # noqa: E731
        if ref is not None:
            name = self._ground(ref, w, graspable, "pick up")
            dest = self._surface_kind(w.then_on, w) if w.then_on is not None and ref.near is None \
                and not ref.is_pronoun else None
            if dest is not None and not self._fits(name, dest, w):
                # "pick up the book and put it on the bed": of its kind, the nearest one that has room there
                same = [o for o in self.scene.index.objects.values() if graspable(o) and o.category == self._cat(name)
                        and self._fits(o.name, dest, w)]
                if same:
                    name = min(same, key=lambda o: footprint_distance(w.state.pelvis_xy, o.aabb)).name
                    w.last = name
        elif goal is not None:
            name = self._nearest_graspable(goal, w)
        else:
            raise UserError("say what to pick up, e.g. 'pick up the cup'")
        st = w.state
        if st.held == name:
            return []
        if st.held is not None:
            raise UserError(f"the character already holds the {word(self._cat(st.held))} ({st.held}); "
                            f"put it down first, e.g. 'put the {word(self._cat(st.held))} on the table'")
        stages = self._stand(w)
        target = goal.copy() if goal is not None and goal.shape == (3,) else self._grasp_point(name, w)
        spot = self._around(target, w, APPROACH, name)
        stages += self._walk_stage(w, spot, name, self._cat(name), REACH_ARRIVE, reach_for=target)
        hand = self._hand_for(w, target)
        stages.append(Stage("reach", "pick_up", stage_text("pick_up", self._cat(name)), target=name, hand_goal=target,
                            hand=hand, anchor="grasp", anchor_site=self.scene.index.objects[name].anchor("grasp").name))
        st.held, st.hand = name, hand
        w.last = name
        return stages

    def _nearest_graspable(self, goal: np.ndarray, w: _World) -> str:
        names = list(self._grasp_local)
        if not names:
            raise UserError(f"{self.scene.name} has no object to pick up")
        d = [float(np.linalg.norm(self._grasp_point(n, w)[: len(goal)] - goal)) for n in names]
        k = int(np.argmin(d))
        if d[k] > 0.3:
            raise UserError(f"no object to pick up within 0.3 m of the goal {np.round(goal, 2).tolist()}; the nearest "
                            f"is {names[k]} ({d[k]:.2f} m away): name the object or move the goal")
        return names[k]

    def _held_for(self, ref: Ref | None, w: _World, what: str, goal: np.ndarray | None = None,
                  allowed: Callable[[SceneObject], bool] | None = None) -> tuple[str, list[Stage]]:
        """The object a put / carry / action is about, picked up first when it is not in hand."""
        st = w.state
        graspable = lambda o: o.dynamic and o.name in self._grasp_local and (allowed is None or allowed(o))  # noqa: E731
        if ref is None or (ref.is_pronoun and (st.held is not None or w.last is None)):
            if st.held is None:
                raise UserError(f"nothing in hand to {what}; pick something up first, e.g. 'pick up the cup'")
            return st.held, []
        name = self._ground(ref, w, graspable, what)
        if st.held == name:
            return name, []
        return name, self._pick_up(Ref(name), w, None)

    def _place_anchor(self, obj: SceneObject, w: _World) -> Anchor:
        return min((a for a in obj.anchors if a.kind == "place"), key=lambda a: self._place_order(a, w))

    @staticmethod
    def _place_order(a: Anchor, w: _World) -> tuple[int, float]:
        """Place anchors are preferred nearest COMFORT_Z high (5 cm steps), then nearest the character."""
        return round(abs(a.pos[2] - COMFORT_Z) / 0.05), float(np.linalg.norm(a.pos[:2] - w.state.pelvis_xy))

    def _place_spot(self, place: Anchor, w: _World) -> np.ndarray | None:
        """A reach spot of the anchor's centre (:meth:`_reach_spot`); for surfaces too big for that,
        0.2-0.6 m from its box."""
        spot = self._reach_spot(place.pos, w)
        if spot is None:
            c, s = math.cos(place.facing), math.sin(place.facing)
            d = self._map_xy - place.pos[:2]
            local = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)
            out = np.linalg.norm(np.maximum(np.abs(local) - place.size[:2], 0.0), axis=1)
            spot = self._spot(w, out, 0.2, 0.6)
        return spot

    def _put(self, ref: Ref | None, dest: Ref | None, w: _World, goal: np.ndarray | None) -> list[Stage]:
        name, stages = self._held_for(ref, w, "put down")
        roomy = lambda o: _has_place(o) and self._room(o, name, w) is not None  # noqa: E731
        if dest is not None:
            support = self._ground(dest, w, _has_place, "put things on")
            if self._room(self.scene.index.objects[support], name, w) is None:  # another of its kind with room
                full, cat = support, self._cat(support)
                try:
                    support = self._ground(dest, w, lambda o: roomy(o) and o.category == cat, "put things on")
                except UserError:
                    raise UserError(f"there is no room for the {word(self._cat(name))} on the {word(cat)} ({full}): "
                                    "it would go into what is there; clear it first or name another surface") from None
        elif goal is not None:
            support = self._support_under(goal, w)
        else:
            able = [o for o in self.scene.index.objects.values() if roomy(o)]
            if not able:
                raise UserError(f"there is no surface with room for the {word(self._cat(name))} in {self.scene.name}")
            support = min(able, key=lambda o: footprint_distance(w.state.pelvis_xy, o.aabb)).name
        sup = self.scene.index.objects[support] if support else None
        if goal is not None and goal.shape == (3,):
            target = goal.copy()
            spot = self._around(target, w, APPROACH, support or name)
            place = None
        else:
            if goal is not None:
                raise UserError("a put-down goal is (x, y, z): where the object's origin goes (a shelf book's middle)")
            # the point on the surface first (the free one nearest the character), then a spot in
            # arm's reach of it; for surfaces too big for that, a spot by the anchor
            place, target = self._room(sup, name, w)
            spot = self._reach_spot(target, w)
            if spot is None:
                spot = self._place_spot(place, w)
            if spot is None:
                raise UserError(self._unreachable(support, "no free floor beside its surface"))
        stages += self._walk_stage(w, spot, support, self._cat(support), REACH_ARRIVE, reach_for=target)
        if place is not None:  # from the spot the free point nearest it (no farther than the first)
            target = self._free_place_point(place, name, w)
            if target is None:
                raise UserError(f"there is no room for the {word(self._cat(name))} on the "
                                f"{word(self._cat(support))} ({support})")
        hand = w.state.hand or "right"
        stages.append(Stage("release", "put_down", stage_text("put_down", self._cat(name), self._cat(support)),
                            target=name, hand_goal=target, hand=hand, anchor="place", support=support,
                            anchor_site=place.name if place is not None else None))
        pose = w.object_pose[name].copy()
        pose[:3] = target
        w.object_pose[name] = pose
        w.state.held, w.state.hand = None, None
        if support:
            w.last_place = support
        return stages

    def _surface_kind(self, dest: Ref, w: _World) -> str | None:
        """The category of the surface ``dest`` names, as grounded from here; None for "there" and when it
        grounds to nothing (the put-down says what is wrong)."""
        if dest.is_pronoun or dest.is_place_pronoun:
            return None
        try:
            return self._cat(self.grounder.ground(dest.words, dest.near, w.state.pelvis_xy, _has_place, "put things on",
                                                  self._centre(w)))
        except UserError:
            return None

    def _fits(self, name: str, kind: str, w: _World) -> bool:
        """Whether ``name`` has room on some surface of category ``kind``."""
        return any(self._room(o, name, w) is not None for o in self.scene.index.objects.values()
                   if _has_place(o) and o.category == kind)

    def _room(self, obj: SceneObject, name: str, w: _World) -> tuple[Anchor, np.ndarray] | None:
        """The place anchor of ``obj`` (the one nearest COMFORT_Z first, :meth:`_place_anchor`'s order) that
        has free room for ``name`` and the point there (:meth:`_free_place_point`); None without room."""
        places = sorted((a for a in obj.anchors if a.kind == "place"), key=lambda a: self._place_order(a, w))
        for a in places:
            p = self._free_place_point(a, name, w)
            if p is not None:
                return a, p
        return None

    def _free_place_point(self, place: Anchor, name: str, w: _World) -> np.ndarray | None:
        """Where ``name``'s place point (its origin; a shelf book's middle) goes on ``place``
        (:func:`placing.free_place_point`: the free point nearest the character, the other objects where
        the plan has left them); None when none is free.
        Memoized per plan state (the search runs MuJoCo's collision detection)."""
        key = (place.name, name, tuple(np.round(w.state.pelvis_xy, 3)),
               tuple(sorted((k, tuple(np.round(v, 4))) for k, v in w.object_pose.items())))
        if key not in self._room_memo:
            self._room_memo[key] = free_place_point(self.scene, place, name, self._initial_pose[name],
                                                    w.object_pose, w.state.pelvis_xy, self._scratch)
        return self._room_memo[key]

    def _support_under(self, goal: np.ndarray, w: _World) -> str | None:
        """The furniture whose place surface is nearest below / around a goal point."""
        best, best_d = None, 0.3
        for o in self.scene.index.objects.values():
            for a in o.anchors:
                if a.kind != "place" or o.dynamic:
                    continue
                c, s = math.cos(a.facing), math.sin(a.facing)
                d = goal[:2] - a.pos[:2]
                out = np.maximum(np.abs([c * d[0] + s * d[1], -s * d[0] + c * d[1]]) - a.size[:2], 0.0)
                dist = float(np.hypot(np.linalg.norm(out), goal[2] - a.pos[2] if len(goal) == 3 else 0.0))
                if dist < best_d:
                    best, best_d = o.name, dist
        return best

    def _carry(self, step: Step, w: _World, goal: np.ndarray | None) -> list[Stage]:
        name, stages = self._held_for(step.obj, w, "carry")
        if step.dest is None:
            raise UserError(f"say where to carry the {word(self._cat(name))}, e.g. 'carry it to the table'")
        dest = self._ground(step.dest, w, None, "carry things to")
        obj = self.scene.index.objects[dest]
        if goal is not None or any(a.kind == "place" for a in obj.anchors):
            return stages + self._put(Ref(name), Ref(dest), w, goal)
        return stages + self._walk_stage(w, self._destination(dest, w), dest, obj.category)

    def _touch(self, step: Step, w: _World, goal: np.ndarray | None) -> list[Stage]:
        if step.obj is None:
            raise UserError("say what to touch, e.g. 'touch the table'")
        name = self._ground(step.obj, w, None, "touch")
        obj = self.scene.index.objects[name]
        stages = self._stand(w)
        anchor = None
        if goal is not None and goal.shape == (3,):
            target = goal.copy()
        elif obj.dynamic and name in self._grasp_local:
            target = self._grasp_point(name, w)
        else:
            places = [a for a in obj.anchors if a.kind == "place"]
            if places:
                a = self._place_anchor(obj, w)
                target, anchor = a.pos.copy(), a
            else:
                target = np.array([*(0.5 * (obj.aabb[0, :2] + obj.aabb[1, :2])), obj.aabb[1, 2]])
            target[2] += 0.01
        if not 0.3 <= target[2] <= 1.5:
            raise UserError(f"the {word(obj.category)} ({name}) is {target[2]:.2f} m high: out of reach for a touch "
                            "(0.3-1.5 m)")
        spot = self._around(target, w, TOUCH_APPROACH, name)
        stages += self._walk_stage(w, spot, name, obj.category, REACH_ARRIVE, reach_for=target)
        stages.append(Stage("reach", "reach", stage_text("reach", obj.category), target=name, hand_goal=target,
                            hand=self._hand_for(w, target), anchor="place" if anchor else None,
                            anchor_site=anchor.name if anchor else None))
        return stages

    def _gesture(self, motion: str, w: _World) -> list[Stage]:
        stages: list[Stage] = []
        st = w.state
        if self.make_room and st.posture == "standing":
            room = self.scene.walkable(GESTURE_CLEARANCE)
            if not room.is_walkable(st.pelvis_xy):
                cells = room.to_xy(np.argwhere(room.walkable))
                comp = self._component(st.pelvis_xy)
                if comp and len(cells):  # the room map lies inside the planning map (same cells, more clearance)
                    cells = cells[self._labels[tuple(self.map.to_cell(cells).T)] == comp]
                if len(cells):
                    spot = cells[int(np.argmin(np.linalg.norm(cells - st.pelvis_xy, axis=1)))]
                    stages += self._walk_stage(w, spot, None, None)
        stages.append(Stage("hand_held", motion, stage_text(motion), need_scene=False))
        return stages

    def _hand_held(self, step: Step, w: _World) -> list[Stage]:
        """An in-place action with an object: the object picked up first when it is not in hand."""
        motion = step.verb
        st = w.state
        obj_ref = step.obj
        if motion == "use":
            if obj_ref is None:
                raise UserError("say what to use, e.g. 'use the remote'")
            graspable = lambda o: o.dynamic and o.name in self._grasp_local  # noqa: E731
            name = st.held if obj_ref.is_pronoun and st.held else self._ground(obj_ref, w, graspable, "use")
            uses = [m for m, cats in HAND_HELD_ACTIONS.items() if self._cat(name) in cats]
            if not uses:
                known = ", ".join(sorted({c for cats in HAND_HELD_ACTIONS.values() for c in cats}))
                raise UserError(f"no action to use the {word(self._cat(name))} ({name}) with; things one can use: {known}")
            motion, obj_ref = uses[0], Ref(name)
        cats = HAND_HELD_ACTIONS[motion]
        suits = lambda o: o.category in cats  # noqa: E731
        what = {"drink": "drink from", "eat": "eat", "read_book": "read", "phone_call": "call on",
                "play_gamepad": "play with", "type_laptop": "type on", "use_remote": "use", "wipe": "wipe with",
                "pour": "pour from"}[motion]
        stages: list[Stage] = []
        if obj_ref is None or (obj_ref.is_pronoun and st.held is None and w.last is None):
            if st.held is not None and self._cat(st.held) in cats:
                name = st.held
            else:
                able = [o for o in self.scene.index.dynamic_objects if suits(o) and o.name in self._grasp_local]
                if not able:
                    raise UserError(f"nothing to {what} in {self.scene.name}: no {', '.join(word(c) for c in cats)}; "
                                    f"objects: {object_list(self.scene)}")
                centre = self._centre(w)
                name = min(able, key=lambda o: float(np.linalg.norm(centre(o.name) - st.pelvis_xy))).name
            obj_ref = Ref(name)
        name, more = self._held_for(obj_ref, w, what, allowed=suits)
        stages += more
        dest = None
        if motion == "wipe" and step.dest is not None:
            dest = self._ground(step.dest, w, lambda o: not o.dynamic, "wipe")
            stages += self._walk_stage(w, self._destination(dest, w), dest, self._cat(dest))
        stages.append(Stage("hand_held", motion, stage_text(motion, self._cat(name) if motion != "wipe" else None,
                                                            self._cat(dest)),
                            target=name, hand=w.state.hand, need_scene=False))
        return stages
