"""What a plan is: stages grounded in one scene, the rollout's input.

A :class:`Stage` carries what a corpus segment annotates (``corpus.format.Segment``): the stage
kind (one of ``vocabulary.stages.STAGES``), the corpus motion type, the text the model is given,
and the world-frame goals the model is conditioned on — ``pelvis_goal`` (x, y) m for locomotion
(the spot to walk to) and seat / bed interactions (the sit or lie target), ``hand_goal`` (x, y, z)
m of the index finger for reach (the grasp point) and release (where the object goes) — plus
what the rollout needs to act in MuJoCo (the target body, the hand, the anchor)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hsi_sim.vocabulary.stages import STAGES


@dataclass
class Stage:
    kind: str  # locomotion | reach | scene_interaction | hand_held | release
    motion_type: str  # the corpus's motion type (walk, carry, sit_down, pick_up, put_down, drink, wave_right_hand ...)
    text: str  # the sentence given to the model for this stage
    target: str | None = None  # scene body the stage is about (furniture or dynamic object), if any
    pelvis_goal: np.ndarray | None = None  # (2,) world m
    hand_goal: np.ndarray | None = None  # (3,) world m
    hand: str | None = None  # "left" | "right" for reach / release / hand-held with an object
    anchor: str | None = None  # anchor kind used: sit | lie | grasp | place
    support: str | None = None  # release: the furniture the object is put on
    need_scene: bool = True
    anchor_site: str | None = None  # the anchor's site name ("sofa_0:sit_1"): its exact pose for the rollout
    arrive_m: float | None = None  # locomotion: arrival tolerance (m); None: the rollout's default
    # (RolloutSettings.arrive_m); the planner tightens it for walks that end within arm's reach of a
    # grasp or place point, as the corpus's walks do (they stop within millimetres of the spot)
    reach_for: np.ndarray | None = None  # locomotion: (3,) world m, where the next stage's hand goes; the walk
    # has also arrived where, within the rollout's radius of its spot, the pelvis is WITHIN_REACH of it

    def __post_init__(self) -> None:
        if self.kind not in STAGES:
            raise ValueError(f"stage kind {self.kind!r} is not one of {', '.join(STAGES)}")
        if self.pelvis_goal is not None:
            self.pelvis_goal = np.asarray(self.pelvis_goal, np.float64).reshape(2)
        if self.hand_goal is not None:
            self.hand_goal = np.asarray(self.hand_goal, np.float64).reshape(3)
        if self.reach_for is not None:
            self.reach_for = np.asarray(self.reach_for, np.float64).reshape(3)

    def as_json(self) -> dict:
        out = {k: getattr(self, k) for k in ("kind", "motion_type", "text", "target", "hand", "anchor", "support",
                                              "need_scene", "anchor_site", "arrive_m")}
        out["pelvis_goal"] = None if self.pelvis_goal is None else [float(v) for v in self.pelvis_goal]
        out["hand_goal"] = None if self.hand_goal is None else [float(v) for v in self.hand_goal]
        if self.reach_for is not None:
            out["reach_for"] = [float(v) for v in self.reach_for]
        return out


@dataclass
class CharacterState:
    """What the planner must know of the character when an instruction arrives."""

    pelvis_xy: np.ndarray  # (2,) world m
    heading: float = 0.0  # rad
    posture: str = "standing"  # standing | sitting | lying
    held: str | None = None  # dynamic object in a hand
    hand: str | None = None  # the hand holding it
    seat: str | None = None  # furniture sat or lain on


@dataclass
class Plan:
    """The stages for one instruction, and the character's expected state after the last one
    (``final_state``: posture, held object, position), from which a next instruction plans."""

    instruction: str
    stages: list[Stage] = field(default_factory=list)
    final_state: CharacterState | None = None

    def as_json(self) -> dict:
        return {"instruction": self.instruction, "stages": [s.as_json() for s in self.stages]}
