"""How well the model alone turns on the spot: the heading it reaches against the one wanted, over turn
windows as the rollout runs them (the corpus's turn text, at most ``TURN_WINDOWS`` windows, stopping
within ``TURNED``), with no locomotion goal (what the corpus's turns carry, and the rollout gives: the
wanted heading as the facing goal, which a generator with relative goals reads and one without ignores)
and with the way as the goal too (0.8 m towards the wanted heading).

    python scripts/diagnose_turns.py [--policy policies/default] [--scene living_room_01] [--seeds 3]
        [--corpus data/corpus/eval] [--windows 96] [--probe-motion turn|sit_down] [--probe-only]

Prints the median |error| and how many turns end within 20° / 45°, for each of the two. Then, on the
corpus's own turn windows (its validation window cache, the data's history, the policy's generator for
turns, the model alone), whether the facing goal steers the turn: the window's last heading against
the facing goal given, mirrored (the goal turned the other way, sin -> -sin; judged against the
mirrored goal) and removed. A generator that reads it follows the mirrored goal; one that turns from
its history alone ends where the data does whatever it is given.
"""

from __future__ import annotations

import argparse
import math

import numpy as np
import torch

from hsi_sim import skeleton as sk
from hsi_sim.corpus.format import Corpus
from hsi_sim.model.config import TrainConfig
from hsi_sim.planner.stages import Stage
from hsi_sim.rollout.engine import TURN_WINDOWS, TURNED, RolloutEngine, RolloutSettings, start_pose
from hsi_sim.rollout.policy import load_policy
from hsi_sim.scene import load_scene
from hsi_sim.train.window_cache import WindowBatches, window_cache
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


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


PROBE_KINDS = {"turn": "locomotion", "sit_down": "scene_interaction"}  # motion types whose facing goal is a heading


def facing_probe(policy, corpus_dir: str, windows: int, motion_type: str = "turn") -> None:
    """The corpus-window check of the module docstring, printed, on ``motion_type``'s windows (a sit's
    facing goal is the seat's front, its seated heading): for sits only the windows where the data turns
    onto the seat (its heading changes by more than 30 deg inside the window and ends within 20 deg of
    the goal)."""
    gen = policy.generator_for(PROBE_KINDS[motion_type], motion_type)
    data = window_cache(corpus_dir, TrainConfig().eval_stride, encoder=gen.cfg.text_encoder,
                        locomotion_goal=gen.cfg.locomotion_goal)
    corpus = Corpus.load(corpus_dir)
    motion = np.array([corpus.segments[int(k)].motion_type for k in data["segment"]])
    rows = np.flatnonzero((motion == motion_type) & data["has_facing_goal"])[:8 * windows]
    cond = WindowBatches(data, {"mean": gen.mean.numpy(), "std": gen.std.numpy()}, mirror=False).batch(
        rows, np.random.default_rng(0))
    hist = data["motion"][rows, :gen.cfg.history]
    goal = np.arctan2(cond["facing_goal"][:, 1].numpy(), cond["facing_goal"][:, 0].numpy())
    last = lambda x: np.array([sk.heading(w[-1]) for w in x])  # noqa: E731
    data_end = last(data["motion"][rows])
    if motion_type != "turn":
        start = np.array([sk.heading(h[-1]) for h in hist])
        keep = (np.abs(_wrap(data_end - goal)) < math.radians(20)) & (np.abs(_wrap(data_end - start)) > math.radians(30))
        rows, goal, data_end, hist = rows[keep], goal[keep], data_end[keep], hist[keep]
        cond = {k: v[torch.as_tensor(keep)] for k, v in cond.items()}
    rows, goal, data_end, hist = rows[:windows], goal[:windows], data_end[:windows], hist[:windows]
    cond = {k: v[:windows] for k, v in cond.items()}
    print(f"{len(rows)} {motion_type} windows of {corpus_dir}: the data ends {np.degrees(np.median(np.abs(_wrap(data_end - goal)))):.0f} "
          "deg from its facing goal (median)")
    for name in ("given", "mirrored", "removed"):
        c = {k: v.clone() for k, v in cond.items()}
        if name == "mirrored":
            c["facing_goal"][:, 1] *= -1
        if name == "removed":
            c["has_facing_goal"][:] = False
        end = last(np.asarray(gen.sample(hist, c, torch.Generator().manual_seed(1))))
        target = -goal if name == "mirrored" else goal
        print(f"  facing goal {name:8s}: the sample ends {np.degrees(np.median(np.abs(_wrap(end - target)))):.0f} deg from "
              f"that goal, {np.degrees(np.median(np.abs(_wrap(end - data_end)))):.0f} deg from the data's end")


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--policy", default="policies/default")
    p.add_argument("--scene", default="living_room_01")
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--corpus", default="data/corpus/eval", help="corpus whose turn windows the facing probe uses")
    p.add_argument("--windows", type=int, default=96)
    p.add_argument("--probe-motion", default="turn", choices=sorted(PROBE_KINDS),
                   help="whose corpus windows the facing probe uses (sit_down: the seated heading)")
    p.add_argument("--probe-only", action="store_true", help="skip the rollout turns")
    args = p.parse_args()
    scene = load_scene(args.scene)
    policy = load_policy(args.policy, guide_steps=2)
    here = scene.walkable(0.25).nearest_walkable(np.array([0.0, 1.0]), 3.0)
    for with_goal in (() if args.probe_only else (False, True)):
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
    facing_probe(policy, args.corpus, args.windows, args.probe_motion)


if __name__ == "__main__":
    main()
