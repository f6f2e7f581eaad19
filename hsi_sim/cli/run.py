"""Run a scripted episode: several instructions in sequence in one scene, from a YAML file:

    scene: kitchen_01
    seed: 0                       # optional
    start: [0.5, 0.0, 90]         # optional: x m, y m, heading degrees
    policy: default               # optional
    video: true                   # optional
    steps:
      - walk to the counter
      - pick up the cup
      - {instruction: put it on the table, goal: [1.0, 0.5, 0.76]}
      - sit on the chair

Writes the episode next to the file (OUT defaults to a folder named after it)."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "run"
HELP = "a scripted episode (YAML: scene + a list of instructions)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("episode", type=Path, help="episode YAML file")
    p.add_argument("--out", type=Path, default=None, help="output folder (default out/<file name>)")
    p.add_argument("--video", action="store_true", help="render OUT/episode.mp4 (also `video: true` in the file)")
    p.add_argument("--policy", default=None, help="policy folder (overrides the file's `policy:`)")
    p.add_argument("--no-checks", action="store_true")
    p.add_argument("--overwrite", action="store_true", help="replace the episode already in OUT")


def read_episode_file(path: Path) -> dict:
    import yaml

    from hsi_sim import validate
    from hsi_sim.errors import UserError
    from hsi_sim.rollout.session import MAX_SEED, Instruction

    try:
        spec = yaml.safe_load(path.read_bytes())
    except OSError as e:
        raise UserError(f"cannot read {path}: {e.strerror}") from None
    except yaml.YAMLError as e:
        raise UserError(f"{path} is not valid YAML: {str(e).splitlines()[0]}") from None
    except RecursionError:
        raise UserError(f"{path} nests too deeply to be an episode file") from None
    if not isinstance(spec, dict) or "scene" not in spec or not isinstance(spec.get("steps"), list) or not spec["steps"]:
        raise UserError(f"{path} needs a `scene:` and a non-empty `steps:` list of instructions")
    unknown = sorted(map(str, set(spec) - {"scene", "seed", "start", "policy", "video", "steps", "steps_per_window"}))
    if unknown:
        raise UserError(f"{path}: unknown key(s) {', '.join(unknown)}; keys: scene, seed, start, policy, video, steps")
    steps = []
    for k, s in enumerate(spec["steps"]):
        if isinstance(s, str):
            steps.append(Instruction(s))
        elif isinstance(s, dict) and isinstance(s.get("instruction"), str):
            goal = s.get("goal")
            if goal is not None and (not isinstance(goal, list) or len(goal) != 3):
                raise UserError(f"{path}: step {k + 1}: goal must be [x, y, z] in metres")
            steps.append(Instruction(s["instruction"], validate.goal(goal, f"{path}: step {k + 1}: the goal",
                                                                         "write goal: [x, y, z] in metres")))
        else:
            raise UserError(f"{path}: step {k + 1} must be a sentence or {{instruction: ..., goal: [x, y, z]}}")
    start = spec.get("start")
    if start is not None and (not isinstance(start, list) or len(start) != 3):
        raise UserError(f"{path}: start must be [x, y, heading_degrees]")
    for key in ("scene", "policy"):
        if (key == "scene" or spec.get(key) is not None) and (not isinstance(spec[key], str) or not spec[key].strip()):
            raise UserError(f"{path}: {key} must be a name or a path, got {spec[key]!r}")
    if not isinstance(spec.get("video", False), bool):
        raise UserError(f"{path}: video must be true or false, got {spec['video']!r}")
    return {"scene": spec["scene"], "seed": validate.integer(spec.get("seed", 0), f"{path}: seed", 0, MAX_SEED),
            "start": validate.start(start, f"{path}: start", "write start: [x, y, heading_degrees]"), "policy": spec.get("policy"), "video": spec.get("video", False),
            "steps": steps}


def run(args: argparse.Namespace) -> int:
    from hsi_sim.cli.rollout import episode_outcome, stage_printer
    from hsi_sim.rollout.session import run_episode

    spec = read_episode_file(args.episode)
    out = args.out or Path("out") / args.episode.stem
    video = args.video or spec["video"]
    for k, s in enumerate(spec["steps"]):
        print(f"step {k + 1}: {s.text}")
    return episode_outcome(
        lambda: run_episode(spec["scene"], spec["steps"], out, args.policy or spec["policy"], spec["start"],
                            spec["seed"], None, video, on_stage=stage_printer(), checks=not args.no_checks,
                            overwrite=args.overwrite),
        out, video)
