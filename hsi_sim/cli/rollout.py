"""Roll out one instruction (optionally with a goal) in a scene: the planner splits it into
stages, the generator writes the motion window by window, the scheduler ends the stages, and
grasped objects are welded to the hand and released to physics. Writes OUT/episode.npz and
OUT/episode.json (with the checks report); --video adds OUT/episode.mp4. Ctrl-C saves what was
generated so far, marked "interrupted". Exit codes: 0 the episode succeeded, 1 it ran but failed
(the reason is printed), 2 bad input (nothing written), 130 interrupted."""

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
    p.add_argument("--overwrite", action="store_true", help="replace the episode already in OUT")


def stage_printer(stream=None):
    def show(r) -> None:
        mark = "ok " if r.success else "FAIL"
        print(f"  [{mark}] {r.stage.kind:<17} {r.stage.text!r}: {r.windows} windows, "
              f"{(r.end - r.start) / 30:.1f} s of motion ({r.reason})", file=stream or sys.stdout, flush=True)
    return show


def summary(ep, out: Path) -> str:
    m, t = ep.meta, ep.meta["timings"]
    lines = [f"episode   {m['scene']}: {len(m['stages'])} stages, success {m.get('success')}, "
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


def failure(meta: dict) -> str:
    """Why an episode that ran did not succeed (one line)."""
    for k, s in enumerate(meta.get("stages", [])):
        if not s.get("success"):
            return f"stage {k + 1} {s.get('kind')} {s.get('text')!r}: {s.get('reason') or 'failed'}"
    return "not every planned stage ran"


def episode_outcome(run_it, out: Path, video: bool, then=None) -> int:
    """Run ``run_it() -> Episode`` and report it: the summary and exit 0 on success, the reason
    and exit 1 on failure, what is on disk and exit 130 on Ctrl-C (:class:`Interrupted`).
    ``then(ep) -> lines``, when given, runs on every episode that ran, failed ones too, before the
    verdict (the demo's video, pictures and exports); its lines follow the summary, and it raises
    :class:`Interrupted` on a Ctrl-C of its own."""
    from hsi_sim.rollout.session import Interrupted

    try:
        ep = run_it()
        more = then(ep) if then is not None else []
    except Interrupted as e:
        if e.saved is None:
            print(f"hsi-sim: interrupted during {e.phase}; nothing was written", file=sys.stderr)
        else:
            print(f"hsi-sim: interrupted during {e.phase}; the partial episode is saved in {e.saved} "
                  '(episode.json says "interrupted": true)', file=sys.stderr)
        return 130
    print(summary(ep, out))
    if video:
        print(f"video     {out / 'episode.mp4'}")
    for line in more:
        print(line)
    if not ep.meta.get("success"):
        print(f"hsi-sim: the episode failed: {failure(ep.meta)}", file=sys.stderr)
        return 1
    return 0


def run(args: argparse.Namespace) -> int:
    from hsi_sim.rollout.engine import RolloutSettings
    from hsi_sim.rollout.session import Instruction, run_episode

    settings = RolloutSettings(seed=args.seed, **({} if args.speed is None else {"speed_m": args.speed}))
    return episode_outcome(
        lambda: run_episode(args.scene, [Instruction(args.instruction, args.goal)], args.out, args.policy,
                            args.start, args.seed, args.steps, args.video, settings=settings,
                            on_stage=stage_printer(), checks=not args.no_checks, overwrite=args.overwrite),
        args.out, args.video)
