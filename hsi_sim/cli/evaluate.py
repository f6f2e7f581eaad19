"""Evaluate a policy the way the paper's tables do, with strict success judged on the played body:
Table 1 locomotion (ours, ours without guides, the scene-blind straight-line baseline, ours with
the scene token zeroed), Table 2 reaching (the model alone, with guides), Table 3 interaction
realism (a text–motion feature evaluator: FID, Diversity, MultiModality, R-precision; real eval
motion, ours and the ablations), and strict episode success per instruction type. Writes
OUT/results.json, OUT/results.md, per-run records under OUT/records (a rerun skips what is done)
and OUT/worst_<suite>.png. Ctrl-C writes the tables of what is done, marked partial."""

from __future__ import annotations

import argparse
from pathlib import Path

from hsi_sim.errors import UserError

NAME = "eval"
HELP = "the paper's tables with strict success: locomotion, reaching, interaction realism, episodes"
SUITES = ("locomotion", "reaching", "interaction", "episodes")
EPISODE_KINDS = ("walk", "sit", "lie", "get_up", "pick_up", "pick_and_place", "multi_step")  # eval.trials' (not
# imported: the CLI's help loads no eval module)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--suite", nargs="+", default=["all"], choices=[*SUITES, "all"], help="which tables (default all)")
    p.add_argument("--policy", default=None, help="policy folder or name under policies/ (default policies/default)")
    p.add_argument("--scenes", nargs="+", default=["eval"], metavar="SCENE",
                   help="eval (the library's eval split), new (procedural rooms never trained on), or scene names / paths")
    p.add_argument("--trials", type=int, default=30, help="trials per suite (per instruction type for episodes)")
    p.add_argument("--seeds", type=int, default=1, help="seeds per trial")
    p.add_argument("--workers", type=int, default=1, help="worker processes")
    p.add_argument("--seed", type=int, default=0, help="draws the trials")
    p.add_argument("--corpus", default=None, help="eval corpus for Table 3 (default data/corpus/eval)")
    p.add_argument("--train-corpus", default=None, help="train corpus the feature evaluator learns from "
                   "(default data/corpus/default)")
    p.add_argument("--ablation", nargs=2, action="append", default=[], metavar=("NAME", "POLICY"),
                   help="an ablation policy for Table 3 (e.g. no_frame_embedding policies/abl_noframe); repeatable")
    p.add_argument("--reps", type=int, default=3, help="Table 3: generations per row, each with its own seed (default 3)")
    p.add_argument("--compare", nargs=2, action="append", default=None, metavar=("A", "B"),
                   help="Table 3: judge row A against row B on paired differences over the same seeds "
                        "(e.g. ours_4000 no_frame_4000); repeatable; default each ablation against ours")
    p.add_argument("--clip-every", type=float, default=None, metavar="SECONDS",
                   help="Table 3: clips also start every SECONDS inside each interaction segment, covering the "
                        "whole of each action (default: one clip per segment, from its start)")
    p.add_argument("--kinds", nargs="+", default=None, choices=EPISODE_KINDS, metavar="KIND",
                   help=f"episode kinds to run (default all: {', '.join(EPISODE_KINDS)}); the same trials as in the full draw")
    p.add_argument("--no-pictures", action="store_true", help="skip the worst-trial pictures")
    p.add_argument("--out", type=Path, required=True, help="output folder")


def run(args: argparse.Namespace) -> int:
    from hsi_sim.eval.harness import evaluate

    for name, value in (("--trials", args.trials), ("--seeds", args.seeds), ("--workers", args.workers)):
        if not 1 <= value <= 10000:
            raise UserError(f"{name} {value} is outside 1-10000; give a positive count")
    if not 2 <= args.reps <= 100:
        raise UserError(f"--reps {args.reps} is outside 2-100; an interval needs at least 2 generations per row")
    if args.clip_every is not None and not 0.1 <= args.clip_every <= 60:
        raise UserError(f"--clip-every {args.clip_every:g} is outside 0.1-60 s; give the seconds between clip starts")
    rows = {"ours", *(name for name, _ in args.ablation)}
    for a, b in args.compare or []:
        for name in (a, b):
            if name not in rows:
                raise UserError(f"--compare {a} {b}: no Table 3 row {name!r}; pick from {', '.join(sorted(rows))} "
                                "(an ablation's row is its --ablation NAME)")
    suites = list(SUITES) if "all" in args.suite else list(dict.fromkeys(args.suite))
    res = evaluate(suites, args.out, args.policy, args.scenes, args.trials, args.seeds, args.workers, args.seed,
                   pictures=not args.no_pictures, corpus=args.corpus, train_corpus=args.train_corpus,
                   ablations=dict(args.ablation), kinds=args.kinds, reps=args.reps,
                   compare=[tuple(c) for c in args.compare] if args.compare else None, clip_every_s=args.clip_every)
    print((Path(args.out) / "results.md").read_text())
    print(f"results in {args.out}/results.json and results.md ({res['wall_s'] / 60:.1f} min)")
    return 0
