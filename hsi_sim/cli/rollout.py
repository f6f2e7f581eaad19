"""Roll out one instruction (optionally with a goal) in a scene: the planner splits it into
stages, the generator writes the motion window by window, the scheduler ends the stages, and
grasped objects are welded to the hand and released to physics. Writes OUT/episode.npz and
OUT/episode.json (with the checks report); --video adds OUT/episode.mp4. Ctrl-C saves what was
generated so far."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

NAME = "rollout"
HELP = "one instruction in a scene -> an episode (motion, objects, checks, video)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scene", required=True, help="library scene name or MJCF path")
    p.add_argument("--instruction", required=True, help='e.g. "pick up the cup and sit on the sofa"')
    p.add_argument("--goal", type=float, nargs=3, metavar=("X", "Y", "Z"), help="explicit goal (m), overrides grounding")
    p.add_argument("--start", type=float, nargs=3, metavar=("X", "Y", "HEADING_DEG"), help="start pose")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--steps", type=int, default=None, help="denoising steps (default: the policy's)")
    p.add_argument("--policy", default=None, help="policy folder or name under policies/ (default policies/default)")
    p.add_argument("--speed", type=float, default=None, metavar="M",
                   help="walking speed as the locomotion goal's length, m per 1.4 s window (0.1-0.8, default 0.8)")
    p.add_argument("--video", action="store_true", help="also render OUT/episode.mp4")
    p.add_argument("--no-checks", action="store_true", help="skip the physical checks report")
    p.add_argument("--out", type=Path, required=True, help="output folder")


def stage_printer(stream=None):
    def show(r) -> None:
        mark = "ok " if r.success else "FAIL"
        print(f"  [{mark}] {r.stage.kind:<17} {r.stage.text!r}: {r.windows} windows, "
              f"{(r.end - r.start) / 30:.1f} s of motion ({r.reason})", file=stream or sys.stdout, flush=True)
    return show


def summary(ep, out: Path) -> str:
    m, t = ep.meta, ep.meta["timings"]
    lines = [f"episode   {m['scene']}: {len(m['stages'])} stages, success {m['success']}, "
             f"{t['seconds_of_motion']} s of motion in {t['generate_s']:.1f} s ({t['frames_per_s']:.0f} frames/s)"]
    c = m.get("checks")
    if c:
        pen, slide = c["penetration"], c["foot_sliding"]
        lines.append(f"checks    Pene%scene {100 * pen['pene_scene']:.2f} %, Pene_mean {pen['pene_mean_m']:.3f}, "
                     f"Pene_max {pen['pene_max_m']:.3f}, foot sliding {slide['foot_sliding_cm']:.3f} cm/frame")
        for o in c.get("objects", []):
            lines.append(f"          {o['object']}: at rest {o['came_to_rest']} on {o['support']}")
    lines.append(f"saved     {out / 'episode.npz'}, {out / 'episode.json'}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from hsi_sim.rollout.session import Instruction, run_episode

    from hsi_sim.rollout.engine import RolloutSettings

    goal = np.asarray(args.goal) if args.goal else None
    settings = RolloutSettings(seed=args.seed, **({} if args.speed is None else {"speed_m": args.speed}))
    try:
        ep = run_episode(args.scene, [Instruction(args.instruction, goal)], args.out, args.policy,
                         tuple(args.start) if args.start else None, args.seed, args.steps, args.video,
                         settings=settings, on_stage=stage_printer(), checks=not args.no_checks)
    except KeyboardInterrupt:
        print(f"hsi-sim: interrupted; what was generated is saved in {args.out}", file=sys.stderr)
        return 130
    print(summary(ep, args.out))
    if args.video:
        print(f"video     {args.out / 'episode.mp4'}")
    return 0
