"""How well the model alone turns on the spot: the heading it reaches against the one wanted, over turn
windows as the rollout runs them (the corpus's turn text, at most ``TURN_WINDOWS`` windows, stopping
within ``TURNED``), with no locomotion goal (what the corpus's turns carry, and the rollout gives: the
wanted heading as the facing goal, which a generator with relative goals reads and one without ignores)
and with the way as the goal too (0.8 m towards the wanted heading).

    python scripts/diagnose_turns.py [--policy policies/default] [--scene living_room_01] [--seeds 3]

Prints the median |error| and how many turns end within 20° / 45°, for each of the two.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from hsi_sim import skeleton as sk
from hsi_sim.planner.stages import Stage
from hsi_sim.rollout.engine import TURN_WINDOWS, TURNED, RolloutEngine, RolloutSettings, start_pose
from hsi_sim.rollout.policy import load_policy
from hsi_sim.scene import load_scene
from hsi_sim.vocabulary.texts import TEMPLATES

TURNS_DEG = (-150, -90, -60, 60, 90, 150)


def turn_error(engine: RolloutEngine, pose: np.ndarray, want: float, with_goal: bool) -> float:
    """|wanted - reached| heading (degrees) after the rollout's turn windows from ``pose``."""
    state = engine.begin(pose)
    turn = Stage("locomotion", "turn", TEMPLATES["turn"][0], need_scene=True)
    text = engine.policy.text.encode([turn.text])[0]
    progress, off = 0, math.pi
    for _ in range(TURN_WINDOWS):
        here = state.joints10[-1][sk.PELVIS, :2]
        goal = here + 0.8 * np.array([math.cos(want), math.sin(want)]) if with_goal else None
        new10, _ = engine._window(state, turn, text, progress, goal, heading_goal=want)
        progress += (engine.cfg.frames - engine.cfg.history) * engine.step
        state.joints.extend(engine._append(state, new10))
        off = (want - float(sk.heading(state.joints10[-1])) + math.pi) % (2 * math.pi) - math.pi
        if abs(off) < TURNED:
            break
    return abs(math.degrees(off))


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--policy", default="policies/default")
    p.add_argument("--scene", default="living_room_01")
    p.add_argument("--seeds", type=int, default=3)
    args = p.parse_args()
    scene = load_scene(args.scene)
    policy = load_policy(args.policy, guide_steps=2)
    here = scene.walkable(0.25).nearest_walkable(np.array([0.0, 1.0]), 3.0)
    for with_goal in (False, True):
        errors = []
        for seed in range(args.seeds):
            engine = RolloutEngine(scene, policy, RolloutSettings(seed=seed).without_guides())
            heading = 0.3 * seed
            for d in TURNS_DEG:
                errors.append(turn_error(engine, start_pose(policy.start_pose, here, heading), heading + math.radians(d),
                                         with_goal))
        e = np.array(errors)
        print(f"{'the way as the goal' if with_goal else 'facing goal only (as shipped)':30s} median |error| {np.median(e):.0f} deg, "
              f"within 20 deg {(e < 20).sum()}/{len(e)}, within 45 deg {(e < 45).sum()}/{len(e)}")


if __name__ == "__main__":
    main()
