"""The rollout engine: stages in, windows of generated motion out, the humanoid and objects in MuJoCo.

Per window (DESIGN.md's data flow): the canonical frame of the last 2 generated frames (10 fps);
the dual voxels there with the dynamic objects at their current poses; the stage's text with the
progress frame number (42 more per window); the stage goal in the canonical frame (locomotion, as
the policy was trained, ``GeneratorConfig.locomotion_goal``: "path" — the direction to a sub-goal
on the walkable map's path still ahead, ``navigation.steering_point``, length min(path left,
``speed_m``), the path re-planned when the character is ``REPLAN_M`` off it — or "stage" — the
direction to the stage's goal, length min(distance, ``speed_m``)); a walk whose way lies behind
first turns on the spot (``_turn``), as every corpus walk starts facing its path (each turn window
given the way ahead's direction as its facing goal, as the corpus's turns carry the heading they end
in, and sampled from the generator the policy routes turns to), and a sit whose seat faces
``TURN_BEFORE_SIT`` or more away from the heading first turns its back to the seat (``_turn_to``
the seat's facing: the model alone leaves big turns half made); the generator samples the window
(history kept exactly, hand-penetration guidance in the last denoising steps, the standing body of
locomotion / reach / release shifted out of furniture (``guidance.BodyGuidance``), and for reach /
release the predicted hand pulled onto its target there,
``guidance.ReachGuidance``, and for sit / lie down the lowered body onto its pelvis goal,
``guidance.SeatGuidance``); its 14 new frames are appended as they are (the next window's history)
and, fitted to the policy's skeleton (the bone lengths and rigid groups of the training data,
``skeleton.fit_skeleton``; ``RolloutSettings.rigid_skeleton``), upsampled to the output's 30 fps
(between the 10 fps frames the pelvis moves linearly and the bones turn, ``skeleton.blend_poses``):
the output that the stage rules, the held objects and the played body read; the stage scheduler
gives p(stage ends).

Stage ends and success:
- locomotion: the pelvis within ``arrive_m`` of the goal (the stage's own ``arrive_m`` when it is
  tighter: walks to a grasp or place spot), or within the settings' ``arrive_m`` (the strict
  rule's tolerance) when p ≥ threshold, the walk stopped (a window's pelvis moved < ``STALLED_M``,
  or 2 windows came no closer) or the next stage's hand goal is ``WITHIN_REACH`` (``Stage.reach_for``:
  a walk to a grasp, place or touch spot need not find the spot's last centimetres) — the settings'
  radius less ``ARRIVE_SLACK_M``, as the played body is judged. The radius and the reach are tested at
  every generated frame (10 fps), those of the turn on the spot a walk may start with included (a
  short walk the turn already made): the walk ends at the first frame that arrives, the rest of its
  window dropped (the generator walks on through a spot it reached mid-window), but for a carry
  (``WHOLE_WINDOWS``); p and the stall at each window's end;
- reach: a pick-up — either hand's index knuckle at its closest to the grasp point, closer than
  ``grasp_m`` — then p ≥ threshold or one more window; the weld switches on at that frame (a touch,
  of furniture or of a movable object: the closest approach closer than ``touch_m``, the hand moving
  away). The generator is not told which hand to use: the stage's hand is the one that grasped or
  came closest (the planned one on a tie), the one the strict rules judge; guides pull the planned one;
- release: the held object's place point (``ObjectTracker.place_point``: its origin, or the box
  centre of an object laid down) over the place surface (``OVER_SURFACE_M`` inside its edges),
  less than ``place_m`` above and at most ``SUNK_M`` below the place point's height (not inside
  the furniture, as when carried into it from the side), into nothing but its support deeper than
  ``INTO_OTHER_M``, at the first such frame it lands (touches its support, not touching it the frame
  before: a hand lets go when the object is set down), else at its closest to the place point,
  closer than ``place_m`` (at a window's last frame only within ``ON_TARGET_M``) — the weld
  switches off there and MuJoCo takes the object until it rests; then p ≥ threshold or one more window (either fails
  when p ≥ threshold comes ``REACH_PATIENCE`` windows in without its event; a release that ends
  without reaching the place lets the object go where it is);
- scene_interaction / hand_held: p ≥ threshold; sit / lie down, stand / get up succeed by the
  strict rules of ``checks.success`` on the generated joints (seated on the seat point, at the
  anchor's height and facing for the last 1 s; lying along the bed's axis; standing upright) —
  until then they go on past p ≥ threshold (``GO_ON``), up to the length guard. The episode's
  verdict is judged again on the played body when the episode is finished (``rollout.finish``).
A stage that does not end within its length guard (locomotion 10 s + 2 s per path metre, others
``max_stage_s``) is stopped and failed, and the rest of the plan is skipped: never a hang.

Progress caps (issue 12, measured): the progress count goes on to the length guard
(0, 42, ... 420 in a 15 s stage) although the corpus's sit-downs last at most 5.2 s and its
lie-downs 7.6 s, so the last windows of a long sit / lie are generated with progress values the
generator never saw. ``RolloutSettings.progress_cap`` names a table of ``PROGRESS_CAPS``; a sit /
lie down then gives the generator min(progress, cap): "max", the largest progress of its training
windows (sit 153, lie 225), or "in_stage", the largest at which 3 in 4 of those windows still end
inside their own segment (sit 72, lie 153; a sit-down's later windows already show the stand-up
that follows it in every corpus sequence). Neither helps (docs/results.md, "Sit / lie progress
within the corpus's range"): "max" asks for the stand-up's start (guided sit 77 % -> 63 %), "in_stage"
leaves both rows within a trial of the count, and the model alone is turned ~60° from the seat
before its first untrained window. With None (the default) the policy's own ``progress_caps``
(``policy.json``) apply: the shipped policy caps sit-downs at its training corpus's in-stage progress
(126 frames in ``data/corpus/hold_side``, whose sits stay seated 1.5-4 s), so a seated hold is not
generated with the progress at which the corpus's windows show the stand-up that follows;
"off" feeds the count. The stage scheduler, the length guard and ``StageResult.progress`` keep the
count in every case."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import mujoco
import numpy as np
import torch

from hsi_sim import skeleton as sk
from hsi_sim.checks.success import StageJudge
from hsi_sim.conditions.voxels import LOCOMOTION_LOOKAHEAD, DynamicStamp, LocalVoxelizer, as_channels
from hsi_sim.errors import UserError
from hsi_sim.model.denoiser import single_conditions
from hsi_sim.model.generator import MotionGenerator
from hsi_sim.planner.stages import Stage
from hsi_sim.rollout.guidance import (BodyGuidance, HandGuidance, LiftGuidance, ReachGuidance, SeatGuidance,
                                     TurnGuidance, compose)
from hsi_sim.rollout.objects import LEVEL_M, ObjectTracker
from hsi_sim.rollout.policy import Policy
from hsi_sim.scene import Scene
from hsi_sim.scene.navigation import off_path, steering_point
from hsi_sim.vocabulary.actions import OVER_SURFACE_M, TURN_BEFORE_WALK, WITHIN_REACH
from hsi_sim.vocabulary.stages import FACING_GOALS, LOCOMOTION, STAGES
from hsi_sim.vocabulary.texts import TEMPLATES

OUT_FPS = 30.0
SUNK_M = 0.02  # m: a held object is let go at most this far below its resting height at the place point
FINGER = {"left": sk.INDEX["left_index1"], "right": sk.INDEX["right_index1"]}
REACH_PATIENCE = 4  # reach / release: windows before p >= threshold without the grasp / place fails the stage
RULE_WINDOWS = 3  # stage_end "rules": other interactions end after this many windows (4.2 s)
TURN_WINDOWS = 3  # at most this many windows per turn on the spot
TURN_MID_WALK = np.deg2rad(100.0)  # a walk whose way gets this far off the heading turns again
TURN_BEFORE_SIT = np.deg2rad(90.0)  # a sit whose seat faces this far from the heading starts with a turn on the spot
MAX_TURN_WINDOWS = 9  # turning windows per locomotion stage, at most
TURNED = np.deg2rad(20.0)  # facing the way within this ends the turn
ON_TARGET_M = 0.02  # m: a hand this close grasps at once, a held object this close is let go (else: closest approach)
INTO_OTHER_M = 0.005  # m: a held object let go at most this deep in anything but its support
LAY_S = 0.6  # s: an object a put-down lays down (scene.rests) is turned flat in the hand over its first LAY_S
REPLAN_M = 0.4  # m: a walk this far from its path plans a new one from where it is
STALLED_M = 0.05  # m: a locomotion window whose pelvis moved less than this has stopped
REACHED_M = 0.20  # the paper's "time used" threshold for reaching
#: locomotion that ends at a window's end, not at the frame it arrives: a put-down begun mid-stride
#: (every corpus carry ends standing still) tilted, dropped or let go of the object (57 % of 30 against 80 %)
WHOLE_WINDOWS = ("carry",)
ARRIVE_SLACK_M = 0.02  # m: a walk ends this far inside the arrival radius (the played pelvis is judged, not the generated)
BODY_GUIDED = (LOCOMOTION, "reach", "release")  # stages whose body BodyGuidance keeps out of furniture
SEAT_HEIGHTS = {"sit_down": 0.6, "lie_down": 0.65}  # pelvis height (m) from which seat guidance holds fully
GO_ON = ("sit_down", "lie_down", "stand_up", "get_up")  # stages that go on past p >= threshold until their rule holds
#: RolloutSettings.progress_cap -> motion type -> the largest progress (30 fps frames from the stage's start) the
#: generator is given. From the shipped generator's training windows (data/corpus/default as ``hsi-sim train``
#: indexes it, window stride 3), measured by ``.venv/bin/python scripts/corpus_progress.py data/corpus/default
#: --stride 3`` (columns window_max_progress and in_stage_progress; other motion types are there too, unmeasured here)
PROGRESS_CAPS = {"max": {"sit_down": 153, "lie_down": 225}, "in_stage": {"sit_down": 72, "lie_down": 153},
                 "off": {}}


class Cancelled(Exception):
    """Raised by a window hook (``RolloutEngine.window_hook``) to stop the rollout at a window
    boundary: a live session's new instruction interrupting the current one. The stage in progress
    is kept in the state, marked "interrupted", as on Ctrl-C."""


@dataclass
class RolloutSettings:
    seed: int = 0
    arrive_m: float = 0.3
    grasp_m: float = 0.03  # the generated knuckle this close to the grasp point welds (the strict rule's 3 cm)
    touch_m: float = 0.06  # a reach without an object touches when the knuckle comes this close (the strict 6 cm)
    place_m: float = 0.12
    max_stage_s: float = 15.0
    guidance: bool = True
    lookahead_m: float = 1.5
    speed_m: float = LOCOMOTION_LOOKAHEAD  # the user's speed: the locomotion goal's length cap (m per window,
    # 0.1-0.8; the corpus's windows carry min(distance left, 0.8), so a shorter one walks slower)
    max_windows: int | None = None  # overrides every stage's length guard (benchmarks)
    hold_windows: int = 1  # windows the last stage of an episode goes on after it ended (it settles there)
    straight_line: bool = False  # locomotion heads straight for the goal, no path (the scene-blind baseline)
    subgoals: bool | None = None  # steer locomotion by path sub-goals; None: as the policy was trained
    # (GeneratorConfig.locomotion_goal "path"), else by the stage goal (see the docstring)
    reach_guidance: bool = True  # pull the predicted hand onto reach / release targets (guidance.ReachGuidance)
    seat_guidance: bool = True  # pull the sitting / lying body onto its pelvis goal (guidance.SeatGuidance)
    seat_facing: bool = True  # ... and turn it to the anchor's facing (seated) / along its axis (lying)
    body_guidance: bool = True  # shift the standing body out of furniture (guidance.BodyGuidance)
    lift_guidance: bool = True  # lift the lying body out of the bed it sinks into (guidance.LiftGuidance)
    turn_first: bool = True  # turn on the spot before (and during) a walk whose way lies behind, and before a sit
    # whose seat faces away from the heading (RolloutEngine._turn, _turn_to)
    turn_guidance: bool = True  # TurnGuidance sets the amount and side of those turns (else the model alone turns)
    scene_token: bool = True  # False: the model's scene token zeroed in every window (guides still see the scene)
    stage_end: str = "scheduler"  # "scheduler": the learned stage scheduler ends stages (with the rules below);
    # "rules": the ablation without it — walks end by distance only, reach / release in the window of their
    # event (or fail after REACH_PATIENCE windows), other interactions after RULE_WINDOWS windows
    threads: int | None = 1  # torch intra-op threads (batch-1 windows: 1 thread 38 ms, 2 threads 72 ms measured)
    progress_cap: str | None = None  # None: the policy's progress_caps (policy.json); a PROGRESS_CAPS table ("off": none)
    rigid_skeleton: bool = True  # the output's frames fitted to the policy's skeleton (skeleton.fit_skeleton):
    # the output layer that keeps the bones and rigid groups (hands, chest, pelvis, head) of the training data,
    # while the generator's history stays its own frames as sampled; not a guide (it reads no scene and no
    # goal), so the model-alone rows keep it; False: the network's joints as sampled

    def without_guides(self) -> "RolloutSettings":
        """The same settings with every guide off: the model alone (turns on the spot still happen,
        as windows with the turn text, but the model decides how far)."""
        return replace(self, guidance=False, reach_guidance=False, seat_guidance=False, body_guidance=False,
                       turn_guidance=False, lift_guidance=False)


@dataclass
class StageResult:
    stage: Stage
    start: int  # output frame (30 fps) where the stage began
    end: int = -1  # output frame after its last
    windows: int = 0
    success: bool = False
    reason: str = ""
    end_probability: float = 0.0
    grasp_frame: int | None = None
    release_frame: int | None = None
    closest_m: float | None = None  # reach / release: closest hand (object) distance to the goal
    contact_frame: int | None = None  # reach without a grasp: the frame of the closest approach
    reached_frame: int | None = None  # reach without a grasp: first frame within REACHED_M of the goal
    seconds: float = 0.0
    progress: int = 0  # the progress frame number the next window of this stage would get
    held_windows: int = 0  # windows generated after the stage ended (``RolloutEngine.hold``)
    turn_windows: int = 0  # locomotion: windows turning on the spot (``RolloutEngine._turn``)
    arrive_m: float | None = None  # locomotion: the user's arrival tolerance (RolloutSettings.arrive_m), the strict rule's
    drop: dict | None = None  # release: the released object's drop test (``DropResult.to_dict``)
    released_by: str | None = None  # release: "stage" (at the place) or "guard" (let go where it was)
    hand: str | None = None  # the hand the stage used: the planned one, or for a reach the one that reached
    # (the generator is not told which hand; it reaches with either), for a release the one that holds
    closest_by_hand: dict = field(default_factory=dict)  # reach: hand -> [closest m to the goal (grasp point), its
    # frame, first frame within REACHED_M] (RolloutEngine._track_hands)

    def as_json(self) -> dict:
        used = {} if self.hand is None else {"hand": self.hand, "planned_hand": self.stage.hand}
        return {**self.stage.as_json(), **used, "start_frame": self.start, "end_frame": self.end, "windows": self.windows,
                "success": self.success, "reason": self.reason, "end_probability": round(self.end_probability, 4),
                "grasp_frame": self.grasp_frame, "release_frame": self.release_frame,
                "closest_m": None if self.closest_m is None else round(self.closest_m, 4),
                "contact_frame": self.contact_frame, "reached_frame": self.reached_frame,
                "held_windows": self.held_windows, "turn_windows": self.turn_windows,
                "arrive_rule_m": self.arrive_m,
                "drop": self.drop, "released_by": self.released_by, "seconds": round(self.seconds, 3)}


@dataclass
class RolloutState:
    """Everything generated so far (what an interrupted rollout still saves)."""

    joints10: list[np.ndarray]  # (28, 3) world frames at 10 fps
    joints: list[np.ndarray]  # (28, 3) world frames at 30 fps, frame 0 = the start pose
    object_poses: list[dict[str, np.ndarray]]  # per output frame
    stages: list[StageResult] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=lambda: {"conditions_s": 0.0, "diffusion_s": 0.0,
                                                               "scheduler_s": 0.0, "objects_s": 0.0})


def _hands(planned: str | None) -> tuple[str, str]:
    """Both hands, the planned one (right when none) first."""
    first = planned or "right"
    return first, "left" if first == "right" else "right"


def start_pose(pose: np.ndarray, xy: np.ndarray, heading: float) -> np.ndarray:
    """A canonical standing pose (28, 3) (pelvis over the origin, heading 0) placed at ``xy`` facing ``heading``."""
    p = np.asarray(pose, np.float64)
    return sk.from_frame(p[None, None], np.array([xy[0], xy[1], 0.0]), np.asarray(heading))[0, 0]


@dataclass
class Guides:
    """The last-step guides of one generator (built on its motion statistics); None: switched off."""
    hand: HandGuidance | None
    reach: ReachGuidance | None
    seat: SeatGuidance | None
    turn: TurnGuidance
    body: BodyGuidance | None
    lift: LiftGuidance | None


class RolloutEngine:
    def __init__(self, scene: Scene, policy: Policy, settings: RolloutSettings = RolloutSettings()) -> None:
        self.scene, self.policy, self.settings = scene, policy, settings
        if not 0.1 <= settings.speed_m <= LOCOMOTION_LOOKAHEAD:
            raise UserError(f"speed {settings.speed_m:g} m per window is outside 0.1-{LOCOMOTION_LOOKAHEAD:g} "
                            "(what the policy was trained on); choose one in that range")
        if settings.progress_cap is not None and settings.progress_cap not in PROGRESS_CAPS:
            raise UserError(f"progress_cap {settings.progress_cap!r} is not one of {', '.join(PROGRESS_CAPS)} "
                            "(or None: the policy's own)")
        if settings.stage_end not in ("scheduler", "rules"):
            raise UserError(f"stage_end {settings.stage_end!r} is not 'scheduler' or 'rules'")
        if settings.threads is not None:
            torch.set_num_threads(settings.threads)
        self.cfg = policy.generator.cfg
        self.grid = scene.grid()
        self.grid.sdf()  # the scene SDF the guides read, computed here (setup) rather than in the first window
        self.nav = scene.walkable(0.25)
        self.voxelizer = LocalVoxelizer(self.grid, dynamic=DynamicStamp(scene.model))
        self.data = scene.make_data()
        self.objects = ObjectTracker.start(scene, OUT_FPS)
        names = list(self.objects.poses)
        self._adr = dict(zip(names, scene.object_qpos_index(names))) if names else {}
        # the guides work on normalized predictions: one set per generator (its own motion statistics)
        self._guides = {id(g): self._make_guides(g) for g in policy.generators}
        self._anchors = {a.name: a for a in scene.index.anchors}
        self.generator = torch.Generator().manual_seed(settings.seed)
        self.step = int(round(OUT_FPS / self.cfg.fps))
        #: called with the state after every window's frames are appended (a live session publishes
        #: them, pauses, or raises :class:`Cancelled` there); None: nothing
        self.window_hook = None
        self._current: StageResult | None = None
        #: the policy's start pose (28, 3): its bones and rigid groups are the one skeleton of the training data
        self.skeleton = np.asarray(policy.start_pose, np.float64)

    def _make_guides(self, g: MotionGenerator) -> Guides:
        s, h, bounds = self.settings, self.cfg.history, self.scene.index.bounds
        mean, std = g.mean.numpy(), g.std.numpy()
        on = g.sampler.guide_steps > 0
        return Guides(hand=HandGuidance(self.grid, bounds, mean, std) if s.guidance and on else None,
                      reach=ReachGuidance(mean, std, history=h) if s.reach_guidance and on else None,
                      seat=SeatGuidance(mean, std, history=h) if s.seat_guidance and on else None,
                      turn=TurnGuidance(mean, std, history=h, fps=self.cfg.fps),
                      body=BodyGuidance(self.grid, bounds, mean, std, history=h) if s.body_guidance and on else None,
                      lift=LiftGuidance(self.grid, bounds, mean, std, history=h) if s.lift_guidance and on else None)

    def _after_window(self, state: RolloutState) -> None:
        if self.window_hook is not None:
            self.window_hook(state)

    # -- state ----------------------------------------------------------------------------------
    def begin(self, pose: np.ndarray) -> RolloutState:
        """A state standing still in ``pose`` (28, 3), world; refuses a start inside furniture."""
        pelvis = pose[sk.PELVIS, :2]
        if not bool(self.nav.is_walkable(pelvis[None])[0]):
            near = self.nav.nearest_walkable(pelvis, 1.0)
            hint = f"; the nearest free spot is ({near[0]:.2f}, {near[1]:.2f})" if near is not None else ""
            raise UserError(f"the start ({pelvis[0]:.2f}, {pelvis[1]:.2f}) is inside furniture or off the floor of "
                            f"{self.scene.name}{hint}; choose another --start")
        return RolloutState([pose.copy(), pose.copy()], [pose.copy()], [dict(self.objects.poses)])

    def _set_objects(self) -> None:
        for name, pose in self.objects.poses.items():
            self.data.qpos[self._adr[name]] = pose
        mujoco.mj_kinematics(self.scene.model, self.data)

    # -- one window -----------------------------------------------------------------------------
    def _goal_inputs(self, stage: Stage, origin: np.ndarray, yaw: float, subgoal: np.ndarray | None):
        hand, pelvis = np.zeros(3), np.zeros(2)
        has_hand = stage.hand_goal is not None and stage.kind != "hand_held"
        has_pelvis = (stage.pelvis_goal is not None or subgoal is not None) and stage.kind != "hand_held"
        if has_hand:
            hand = sk.to_frame(stage.hand_goal[None, None], origin, yaw)[0, 0]
        if has_pelvis:
            target = subgoal if stage.kind == LOCOMOTION and subgoal is not None else stage.pelvis_goal
            pelvis = sk.to_frame(np.r_[target, 0.0][None, None], origin, yaw)[0, 0, :2]
            dist = float(np.linalg.norm(pelvis))
            if stage.kind == LOCOMOTION and dist > self.settings.speed_m:
                pelvis *= self.settings.speed_m / dist
        return hand, has_hand, pelvis, has_pelvis

    def _window(self, state: RolloutState, stage: Stage, text: np.ndarray, progress: int,
                subgoal: np.ndarray | None, heading_goal: float | None = None) -> tuple[np.ndarray, float]:
        """Sample one window; returns (its 14 new frames (14, 28, 3) world, p(stage ends))."""
        t0 = time.perf_counter()
        hist = np.stack(state.joints10[-self.cfg.history:])
        self._last_joints = state.joints[-1]
        origin, yaw = sk.canonical_transform(hist[None])
        origin, yaw = origin[0], float(yaw[0])
        hand, has_hand, pelvis, has_pelvis = self._goal_inputs(stage, origin, yaw, subgoal)
        goal_xy = (subgoal if stage.kind == LOCOMOTION and subgoal is not None else
                   stage.pelvis_goal if stage.pelvis_goal is not None else
                   stage.hand_goal[:2] if stage.hand_goal is not None else None)
        self._set_objects()
        voxels = as_channels(self.voxelizer.dual(origin[:2], yaw, stage.kind, goal_xy, self.data)).astype(np.float32)
        cond = single_conditions(text, self.model_progress(stage, progress), voxels, STAGES.index(stage.kind), hand,
                                 has_hand, pelvis, has_pelvis, stage.need_scene and self.settings.scene_token,
                                 self._facing_input(stage, yaw, heading_goal))
        t1 = time.perf_counter()
        generator = self.policy.generator_for(stage.kind, stage.motion_type)
        guides = self._guides[id(generator)]
        reach = None
        if guides.reach is not None and stage.kind in ("reach", "release") and stage.hand_goal is not None:
            reach = guides.reach.frame(origin, yaw, self._hand_target(stage), self._guided_hand(stage))
        seat = None
        if guides.seat is not None and stage.motion_type in SEAT_HEIGHTS and stage.pelvis_goal is not None:
            anchor = self._anchors.get(stage.anchor_site or "")
            seat = guides.seat.frame(origin, yaw, stage.pelvis_goal, SEAT_HEIGHTS[stage.motion_type],
                                     None if anchor is None or not self.settings.seat_facing else anchor.facing,
                                     "body" if stage.motion_type == "lie_down" else "heading")
        body = None
        if guides.body is not None and stage.need_scene and stage.kind in BODY_GUIDED:
            body = guides.body.frame(origin, yaw)
        lift = guides.lift.frame(origin, yaw) \
            if guides.lift is not None and stage.need_scene and stage.motion_type == "lie_down" else None
        turn = guides.turn.frame(origin, yaw, heading_goal) \
            if heading_goal is not None and self.settings.turn_guidance else None
        guide = compose(turn, body, guides.hand.frame(origin, yaw) if guides.hand is not None else None, reach, seat,
                        lift)
        canon_hist = sk.to_frame(hist[None], origin[None], np.array([yaw]))
        window = generator.sample(canon_hist, cond, self.generator, guide, stage.kind)[0].astype(np.float64)
        t2 = time.perf_counter()
        p = self.policy.stage_end_probability(window, text, progress)
        t3 = time.perf_counter()
        state.timings["conditions_s"] += t1 - t0
        state.timings["diffusion_s"] += t2 - t1
        state.timings["scheduler_s"] += t3 - t2
        new = sk.from_frame(window[None], origin[None], np.array([yaw]))[0, self.cfg.history:]
        return new, p

    def _facing_input(self, stage: Stage, yaw: float, heading_goal: float | None = None) -> np.ndarray | None:
        """The facing goal (cos, sin) in the window's frame for the motion types of ``FACING_GOALS``: the
        anchor's facing (seated: the seat's front; lying: the bed's pelvis→head axis), or for a turn on
        the spot ``heading_goal`` (rad, world: the way ahead's direction); else None."""
        if stage.motion_type not in FACING_GOALS:
            return None
        anchor = self._anchors.get(stage.anchor_site or "")
        want = float(anchor.facing) if anchor is not None else heading_goal
        if want is None:
            return None
        psi = want - yaw
        return np.array([np.cos(psi), np.sin(psi)])

    def model_progress(self, stage: Stage, progress: int) -> int:
        """The progress the generator is given: the count, capped for the motion types the policy's
        ``progress_caps`` name (``settings.progress_cap`` None), by a ``PROGRESS_CAPS`` table's (its name),
        or not at all ("off"); the module docstring."""
        name = self.settings.progress_cap
        table = self.policy.progress_caps if name is None else PROGRESS_CAPS.get(name, {})
        cap = table.get(stage.motion_type) if stage.kind != LOCOMOTION else None
        return progress if cap is None else min(progress, cap)

    def _guided_hand(self, stage: Stage) -> str:
        """The hand reach guidance pulls: the one holding the object (a release), else the planned one."""
        held = self.objects.held
        return held.hand if held is not None and stage.kind == "release" else stage.hand or "right"

    def _hand_target(self, stage: Stage) -> np.ndarray | None:
        """Where the index knuckle should go: the grasp point (reach, before the grasp), or the place
        point shifted by the knuckle's offset from the held object's place point (release); None once done."""
        tr = self.objects
        if stage.kind == "reach":
            return None if tr.held is not None else stage.hand_goal
        if tr.held is None:
            return None
        last = self._last_joints
        name = tr.held.name
        return stage.hand_goal + (last[FINGER[tr.held.hand]] - tr.place_point(name, tr.poses[name]))

    def _append(self, state: RolloutState, new10: np.ndarray) -> np.ndarray:
        """Append the generator's 10 fps frames (its history, as sampled) and the output's 30 fps frames:
        those frames fitted to the policy's skeleton (``rigid_skeleton``) and upsampled from the last output
        frame (``skeleton.blend_poses`` between them: bones keep their lengths); returns the new output
        frames (K, 28, 3)."""
        emitted = sk.fit_skeleton(new10, self.skeleton) if self.settings.rigid_skeleton else new10
        knots = np.concatenate([state.joints[-1][None], emitted])
        w = (np.arange(1, self.step + 1) / self.step)[None, :, None, None]  # each pair: 1/3, 2/3, then the knot
        fine = sk.blend_poses(knots[:-1, None], knots[1:, None], w).reshape(-1, sk.NUM_JOINTS, 3)
        state.joints10.extend(new10)
        return fine

    # -- stages ---------------------------------------------------------------------------------
    def run_stage(self, state: RolloutState, stage: Stage) -> StageResult:
        s = self.settings
        t_start = time.perf_counter()
        res = StageResult(stage, start=len(state.joints) - 1, hand=stage.hand)
        if stage.kind == "release" and self.objects.held is not None:
            res.hand = self.objects.held.hand
        text = self.policy.text.encode([stage.text])[0]
        path, limit_s = None, s.max_stage_s
        if stage.kind == LOCOMOTION:
            if stage.pelvis_goal is None:
                raise UserError(f"locomotion stage {stage.text!r} has no goal")
            here = state.joints10[-1][sk.PELVIS, :2]
            try:
                path = (np.stack([here, stage.pelvis_goal]) if s.straight_line
                        else self.nav.shortest_path(here, stage.pelvis_goal, snap=0.6))
            except UserError as e:
                res.reason, res.end = f"no path: {e}", len(state.joints) - 1
                return res
            limit_s = 10.0 + 2.0 * float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
        turning = stage.kind == LOCOMOTION and path is not None and not s.straight_line and s.turn_first
        self._current = res  # the stage in progress, kept in the record when interrupted
        turned_there = False  # a turn on the spot that brought the walk within its arrival rule
        if turning:
            there = lambda pose: self._walk_arrived(stage, pose, False)  # noqa: E731
            self._turn(state, stage, path, res, TURN_BEFORE_WALK, there)
            turned_there = res.turn_windows > 0 and there(state.joints10[-1])
        seat = self._anchors.get(stage.anchor_site or "") if stage.motion_type == "sit_down" else None
        if seat is not None and s.turn_first:  # back to the seat first: the sit is left a step back and down
            self._turn_to(state, stage, float(seat.facing), res, TURN_BEFORE_SIT)
        max_windows = max(1, int(np.ceil(limit_s * self.cfg.fps / (self.cfg.frames - self.cfg.history))))
        if s.max_windows is not None:
            max_windows, limit_s = s.max_windows, s.max_windows * (self.cfg.frames - self.cfg.history) / self.cfg.fps
        progress, after_event = 0, None
        best_dist, best_k = np.inf, 0
        for k in range(max_windows):
            if turned_there:  # the turn the walk began with took it there
                dist = float(np.linalg.norm(state.joints[-1][sk.PELVIS, :2] - stage.pelvis_goal))
                res.success, res.reason, res.arrive_m = True, f"arrived ({dist:.2f} m from the goal, turning)", s.arrive_m
                break
            pelvis = state.joints10[-1][sk.PELVIS, :2]
            steer = s.subgoals if s.subgoals is not None else \
                self.policy.generator_for(LOCOMOTION).cfg.locomotion_goal == "path"
            if path is not None and steer and not s.straight_line and k > 0 and off_path(pelvis, path) > REPLAN_M:
                try:  # re-planned from where the character is (the training windows' steering points are);
                    # only when off the path: re-planning every window flips between ways around an obstacle
                    path = self.nav.shortest_path(pelvis, stage.pelvis_goal, snap=0.6)
                except UserError:
                    pass  # off the map for a moment (a corner cut): keep following the last path
            if turning and k > 0 and res.turn_windows < MAX_TURN_WINDOWS:
                self._turn(state, stage, path, res, TURN_MID_WALK)  # the way got behind (an overshoot)
                pelvis = state.joints10[-1][sk.PELVIS, :2]
            subgoal = None if path is None else path[-1] if not steer or s.straight_line else \
                steering_point(self.nav, pelvis, path, s.lookahead_m, s.speed_m)
            new10, p = self._window(state, stage, text, progress, subgoal)
            arrived = False
            if stage.kind == LOCOMOTION and stage.motion_type not in WHOLE_WINDOWS:  # it ends at the frame it arrives
                new10, arrived = first_frames(new10, lambda pose: self._walk_arrived(stage, pose, False))
            res.windows, res.end_probability = res.turn_windows + k + 1, p
            progress += (self.cfg.frames - self.cfg.history) * self.step
            fine = self._append(state, new10)
            t0 = time.perf_counter()
            first = len(state.joints)
            event = self._objects(state, stage, fine, first, res)
            state.timings["objects_s"] += time.perf_counter() - t0
            state.joints.extend(fine)
            self._after_window(state)
            if event and after_event is None:
                after_event = k
            end = p >= self.policy.threshold if s.stage_end == "scheduler" else \
                stage.kind in ("reach", "release") or (stage.kind != LOCOMOTION and k + 1 >= RULE_WINDOWS)
            last = state.joints[-1]
            if stage.kind == LOCOMOTION:
                res.arrive_m = s.arrive_m
                dist = float(np.linalg.norm(last[sk.PELVIS, :2] - stage.pelvis_goal))
                if dist < best_dist - 0.02:
                    best_dist, best_k = dist, k
                stalled = (float(np.linalg.norm(new10[-1, sk.PELVIS, :2] - new10[0, sk.PELVIS, :2])) < STALLED_M
                           or k - best_k >= 2)  # standing still, or 2 windows without getting closer
                if arrived or self._walk_arrived(stage, last, end or stalled):
                    res.success, res.reason = True, f"arrived ({dist:.2f} m from the goal)"
                    break
            elif stage.kind in ("reach", "release"):
                if after_event is not None and (end or k > after_event):
                    res.success = True
                    res.reason = ("placed" if stage.kind == "release" else "grasped" if res.grasp_frame is not None
                                  else f"reached ({res.closest_m:.3f} m)")
                    break
                if end and after_event is None and k >= REACH_PATIENCE:
                    res.reason = f"ended without {'a grasp' if stage.kind == 'reach' else 'reaching the place'}"
                    break
            elif end:
                res.success, res.reason = self._interaction_success(stage, state, res)
                if res.success or stage.motion_type not in GO_ON:
                    break  # sit / lie down / stand / get up go on (to the length guard) until their rule holds:
                    # the scheduler ends them early (seated on the seat's edge, half risen)
        else:
            res.reason = f"length guard: did not end within {limit_s:.0f} s"
        if stage.kind == "release" and self.objects.held is not None and res.release_frame is None:
            rel = self.objects.release(len(state.joints) - 1)  # let go anyway: the object falls where it is
            res.release_frame, res.released_by, res.drop = len(state.joints) - 1, "guard", rel.drop.to_dict()
        res.end, res.progress = len(state.joints), progress
        res.seconds = time.perf_counter() - t_start
        return res

    def _walk_arrived(self, stage: Stage, pose: np.ndarray, settled: bool) -> bool:
        """Whether a walk whose body is at ``pose`` (28, 3) has arrived: within its
        ``arrive_m``, or within the strict rule's radius (less ``ARRIVE_SLACK_M``) when ``settled`` (the
        scheduler ends it, or it stalled) or the next stage's hand goal is ``WITHIN_REACH``."""
        rule_m = self.settings.arrive_m - ARRIVE_SLACK_M  # the strict radius, less what the played body may differ
        arrive = rule_m if stage.arrive_m is None else min(rule_m, stage.arrive_m)
        dist = float(np.linalg.norm(pose[sk.PELVIS, :2] - stage.pelvis_goal))
        reach = float(np.linalg.norm(pose[sk.PELVIS, :2] - stage.reach_for[:2])) if stage.reach_for is not None else np.inf
        within = WITHIN_REACH[0] <= reach <= WITHIN_REACH[1]  # the next stage's hand goal is in reach
        return dist < arrive or ((settled or within) and dist < rule_m)

    def _turn(self, state: RolloutState, stage: Stage, path: np.ndarray, res: StageResult, threshold: float,
              done: Callable[[np.ndarray], bool] | None = None) -> None:
        """Turn on the spot when the way to go is ``threshold`` rad or more off the heading, as the
        corpus does before its walks (their windows all start facing the path; the model alone
        dithers with its goal behind it): :meth:`_turn_to` the way ahead's direction."""
        pelvis = state.joints10[-1][sk.PELVIS, :2]
        ahead = steering_point(self.nav, pelvis, path, self.settings.lookahead_m, self.settings.speed_m) - pelvis
        if float(np.linalg.norm(ahead)) >= 0.1:
            self._turn_to(state, stage, float(np.arctan2(ahead[1], ahead[0])), res, threshold, done)

    def _turn_to(self, state: RolloutState, stage: Stage, want: float, res: StageResult, threshold: float,
                 done: Callable[[np.ndarray], bool] | None = None) -> None:
        """Turn on the spot to face ``want`` (rad, world) when the heading is ``threshold`` rad or more off
        it: windows with the corpus's turn text, ``want`` as their facing goal, and
        ``guidance.TurnGuidance`` (with guides), until the frame (10 fps) facing within ``TURNED`` (at most
        ``TURN_WINDOWS``) or ``done(pose)`` (a walk that has arrived): the rest of that window is dropped
        (every corpus turn is followed by a walk, and so are the generator's turn windows); they count
        towards ``res`` (``res.turn_windows``)."""
        off = lambda pose: abs(float((want - sk.heading(pose) + np.pi) % (2 * np.pi) - np.pi))  # noqa: E731
        if off(state.joints10[-1]) < threshold:
            return
        turn = Stage(LOCOMOTION, "turn", TEMPLATES["turn"][0], hand=stage.hand, need_scene=stage.need_scene)
        text = self.policy.text.encode([turn.text])[0]
        progress = 0
        for _ in range(TURN_WINDOWS):
            new10, _p = self._window(state, turn, text, progress, None, heading_goal=want)
            new10, turned = first_frames(new10, lambda pose: off(pose) < TURNED or (done is not None and done(pose)))
            progress += (self.cfg.frames - self.cfg.history) * self.step
            fine = self._append(state, new10)
            self._objects(state, turn, fine, len(state.joints), res)
            state.joints.extend(fine)
            self._after_window(state)
            res.windows += 1
            res.turn_windows += 1
            if turned:
                break

    def hold(self, state: RolloutState, res: StageResult, windows: int, seated: bool = False) -> None:
        """Go on with an ended stage for ``windows`` windows (same text, goal and progress count), so an
        episode ends settled in its last stage (holding, after a gesture) rather than on its first frame.
        A sit or lie down is not held unless ``seated`` (the hold test of a policy trained on seated
        holds, ``corpus build --seated-hold``): it ended only once seated / lying for 1 s (its strict
        rule), and past that a model trained on the default corpus stands up again — every sit-down
        there is followed by a stand-up within 1.4 s."""
        if res.stage.motion_type in SEAT_HEIGHTS and not seated:
            return
        text = self.policy.text.encode([res.stage.text])[0]
        for _ in range(windows):
            new10 = self._window(state, res.stage, text, res.progress, None)[0]
            fine = self._append(state, new10)
            self._objects(state, res.stage, fine, len(state.joints), res)
            state.joints.extend(fine)
            res.progress += (self.cfg.frames - self.cfg.history) * self.step
            res.held_windows += 1
            res.end = len(state.joints)
            self._after_window(state)
        res.end = len(state.joints)

    def _interaction_success(self, stage: Stage, state: RolloutState, res: StageResult) -> tuple[bool, str]:
        """Sit / lie down / stand up / get up: the strict rules (``checks.success``) on the generated
        joints so far (lying without the skin-depth part, which needs the played body); the
        episode's verdict is judged again on the played body (``rollout.finish``)."""
        if stage.motion_type in ("sit_down", "lie_down", "stand_up", "get_up"):
            judge = StageJudge(self.scene, np.stack(state.joints), None, [], None, OUT_FPS)
            record = {**stage.as_json(), "start_frame": res.start, "end_frame": len(state.joints)}
            return judge.judge(record, self.settings.arrive_m)
        return True, "ended by the scheduler"

    def _objects(self, state: RolloutState, stage: Stage, fine: np.ndarray, first: int, res: StageResult) -> bool:
        """Grasp / release bookkeeping over new output frames ``fine`` (K, 28, 3) starting at frame
        ``first``; appends their object poses. Returns True when the stage's event happened here."""
        tr = self.objects
        event = False
        poses = [dict(tr.poses) for _ in fine]
        grasping = stage.kind == "reach" and stage.motion_type == "pick_up" and stage.target in tr.poses
        if stage.kind == "reach" and not grasping and stage.hand_goal is not None:
            # a reach without a grasp (a touch, also of a movable object): the event is the closest approach
            # to the goal of the hand that comes closest (the planned one on a tie)
            d = self._track_hands(res, fine, first, stage.hand_goal)
            _, res.contact_frame, res.reached_frame = res.closest_by_hand[res.hand]
            event = res.closest_m < self.settings.touch_m and d[res.hand][-1] > res.closest_m + 0.01
            state.object_poses.extend(poses)
            return event
        if grasping and tr.held is None and res.grasp_frame is None:
            # the hand whose knuckle closes on the grasp point (either: the generator chooses), the planned
            # one first
            d = self._track_hands(res, fine, first, tr.grasp_point(stage.target))
            closes = []
            for hand, dh in d.items():
                i = int(np.argmin(dh))
                if dh[i] < self.settings.grasp_m and (i < len(dh) - 1 or dh[i] < ON_TARGET_M):  # closest, or on it
                    closes.append((i, hand))
            if closes:
                i, hand = min(closes, key=lambda c: c[0])  # the earlier grasp (the planned hand on a tie)
                tr.grasp(stage.target, hand, fine[i], first + i)
                res.hand, res.grasp_frame, event = hand, first + i, True
                held = tr.follow(fine[i:])
                for j in range(i, len(fine)):
                    poses[j][stage.target] = held[j - i]
            state.object_poses.extend(poses)
            return event
        if tr.held is not None:
            name = tr.held.name
            held = tr.follow(fine)
            for j in range(len(fine)):
                poses[j][name] = held[j]
            if stage.kind == "release" and stage.hand_goal is not None and res.release_frame is None:
                d = np.linalg.norm(tr.place_point(name, held) - stage.hand_goal, axis=1)
                level = np.clip((LEVEL_M - d) / (LEVEL_M - self.settings.place_m), 0.0, 1.0)
                if name in tr.laid:  # laid down (a shelf book): turned flat over the put-down's first LAY_S
                    since = (first + np.arange(len(fine)) - res.start) / OUT_FPS
                    level = np.maximum(level, np.clip(since / LAY_S, 0.0, 1.0))
                held = np.stack([tr.upright(name, h, float(w)) for h, w in zip(held, level)])
                for j in range(len(fine)):
                    poses[j][name] = held[j]
                tr.poses[name] = held[-1]
                ref = tr.place_point(name, held)  # what goes to the place point, turned
                d = np.linalg.norm(ref - stage.hand_goal, axis=1)
                i = int(np.argmin(d))
                res.closest_m = float(d[i]) if res.closest_m is None else min(res.closest_m, float(d[i]))
                over = self._over_surface(stage, ref[:, :2])
                d = np.where(over, d, np.inf)  # let go only above the surface, not off its edge
                # set down where it first touches its support, over the surface at the place point's
                # height (not a shelf below it), else at the closest approach; never from inside the
                # furniture (carried in from the side) or into another object (a kettle beside the place)
                dz = ref[:, 2] - stage.hand_goal[2]
                d = np.where(dz >= -SUNK_M, d, np.inf)
                before = state.object_poses[-1][name]  # the frame before this window's first
                seen: dict[int, dict[str, float]] = {}  # one contact query per frame (k = -1: that frame before)

                def depths(k: int) -> dict[str, float]:
                    if k not in seen:
                        seen[k] = tr.depths(name, held[k] if k >= 0 else before)
                    return seen[k]

                def on_support(k: int) -> bool:
                    dk = depths(k)
                    return bool(dk) if stage.support is None else stage.support in dk

                def clear(k: int) -> bool:  # not into anything but the support (which it is lifted out of)
                    return all(v <= INTO_OTHER_M for o, v in depths(k).items() if o != stage.support)
                level_with = np.flatnonzero(np.isfinite(d) & (dz < self.settings.place_m))
                touch = next((int(k) for k in level_with if on_support(int(k)) and not on_support(int(k) - 1)
                              and clear(int(k))), None)
                d = np.array([v if v < self.settings.place_m and clear(k) else np.inf for k, v in enumerate(d)])
                i = touch if touch is not None else int(np.argmin(d))
                if touch is not None or (d[i] < self.settings.place_m and (i < len(d) - 1 or d[i] < ON_TARGET_M)):
                    tr.poses[name] = held[i]
                    rel = tr.release(first + i)
                    res.release_frame, event = first + i, True
                    res.released_by, res.drop = "stage", rel.drop.to_dict()
                    path = rel.drop.path
                    for j in range(i, len(fine)):
                        poses[j][name] = path[min(j - i, len(path) - 1)]
        else:
            for rel in tr.releases:  # objects still falling or settling after an earlier release
                path = rel.drop.path
                for j in range(len(fine)):
                    k = first + j - rel.frame
                    if 0 <= k < len(path):
                        poses[j][rel.name] = path[k]
        state.object_poses.extend(poses)
        return event

    @staticmethod
    def _track_hands(res: StageResult, fine: np.ndarray, first: int, goal: np.ndarray) -> dict[str, np.ndarray]:
        """Each hand's index-knuckle distance (K,) m to ``goal`` over the output frames ``fine`` (K, 28, 3)
        from frame ``first``, the planned hand first; updates ``res.closest_by_hand`` (closest, its frame,
        the first frame within REACHED_M) and makes ``res.hand`` / ``res.closest_m`` the closer hand's so far."""
        out = {}
        for hand in _hands(res.stage.hand):
            d = np.linalg.norm(fine[:, FINGER[hand]] - goal, axis=1)
            rec = res.closest_by_hand.setdefault(hand, [np.inf, None, None])
            i = int(np.argmin(d))
            if d[i] < rec[0]:
                rec[0], rec[1] = float(d[i]), first + i
            within = np.flatnonzero(d < REACHED_M)
            if rec[2] is None and len(within):
                rec[2] = first + int(within[0])
            out[hand] = d
        res.hand = min(res.closest_by_hand, key=lambda h: res.closest_by_hand[h][0])
        res.closest_m = res.closest_by_hand[res.hand][0]
        return out

    def _over_surface(self, stage: Stage, xy: np.ndarray) -> np.ndarray:
        """(K,) whether points xy (K, 2) lie over the stage's place surface, ``OVER_SURFACE_M`` in
        from its edges (all True without a place anchor)."""
        support = self.scene.index.objects.get(stage.support) if stage.support else None
        anchor = next((a for a in support.anchors if a.name == stage.anchor_site and a.kind == "place"), None) \
            if support is not None else None
        if anchor is None:
            return np.ones(len(xy), bool)
        c, s_ = np.cos(anchor.facing), np.sin(anchor.facing)
        d = np.asarray(xy) - anchor.pos[:2]
        local = np.stack([c * d[:, 0] + s_ * d[:, 1], -s_ * d[:, 0] + c * d[:, 1]], axis=1)
        return np.all(np.abs(local) <= np.maximum(anchor.size[:2] - OVER_SURFACE_M, 0.0), axis=1)

    def run(self, state: RolloutState, stages: list[Stage], progress=None) -> RolloutState:
        """Run ``stages`` in order from ``state``; a failed stage skips the rest. ``progress(stage_result)``
        is called after each stage. On Ctrl-C (or :class:`Cancelled` from the window hook) the state
        keeps what was generated, the stage in progress marked "interrupted" (re-raised)."""
        for stage in stages:
            self._current = None
            try:
                res = self.run_stage(state, stage)
            except (KeyboardInterrupt, Cancelled):  # keep the stage in progress in the record, marked as such
                if self._current is not None:
                    n = min(len(state.joints), len(state.object_poses))
                    del state.joints[n:], state.object_poses[n:]
                    self._current.end, self._current.reason = n, "interrupted"
                    state.stages.append(self._current)
                raise
            state.stages.append(res)
            if progress is not None:
                progress(res)
            if not res.success:
                break
        return state


def first_frames(window: np.ndarray, stop: Callable[[np.ndarray], bool]) -> tuple[np.ndarray, bool]:
    """A window's frames (K, 28, 3) up to and including the first pose ``stop`` holds for, and whether one
    did (then the stage it belongs to ends there); all of them when none does."""
    for j, pose in enumerate(window):
        if stop(pose):
            return window[: j + 1], True
    return window, False
