"""Build the motion corpus: multi-stage, text-annotated sequences of real motion in our scenes
(docs/data-format.md). Resumable: rerunning the same command continues an interrupted build."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "corpus"
HELP = "build the text-annotated motion corpus"


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="corpus_command", required=True, metavar="ACTION")
    b = sub.add_parser("build", help="build sequences until --hours of motion exist", description=__doc__)
    b.add_argument("--out", type=Path, required=True, help="corpus folder")
    b.add_argument("--split", default="train", choices=("train", "eval"))
    b.add_argument("--hours", type=float, default=1.0, help="hours of motion (default 1)")
    b.add_argument("--seed", type=int, default=0)
    b.add_argument("--workers", type=int, default=1, help="processes (default 1)")
    b.add_argument("--generated", type=int, default=8, help="procedural rooms added to the library's (default 8)")
    b.add_argument("--focus", nargs="+", metavar="MOTION",
                   help="favour the activities that make these motion types (e.g. sit_down lie_down reach), "
                        "approached in varied ways, in the scenes that afford them")
    b.add_argument("--seated-hold", nargs=2, type=float, metavar=("LO", "HI"),
                   help="seconds each sit-down stays seated before its stand-up, uniform in [LO, HI] "
                        "(default: the clip's own 0.8-1.4 s; longer holds breathe in its last seated pose)")
    b.add_argument("--seat-approach", type=float, metavar="DEG",
                   help="with --focus sit_down: the widest angle off a seat's facing that the walk to it may end "
                        "at, 30-180 (default 75; 180: from beside and behind as well)")
    b.add_argument("--seat-turn", type=float, metavar="SHARE",
                   help="with --focus sit_down: the share (0-1] of sits that first turn on the spot to a random "
                        "heading, so sit-downs start at every heading (default: none)")
    m = sub.add_parser("merge", help="concatenate corpora into one", description="Concatenate corpora (their "
                       "sequences, segments and arrays, in the order given) into one corpus folder.")
    m.add_argument("folders", type=Path, nargs="+", metavar="CORPUS", help="corpus folders, two or more")
    m.add_argument("--out", type=Path, required=True, help="the merged corpus's folder")
    m.add_argument("--cut-before", metavar="MOTION[@CATEGORY]",
                   help="end each part's sequences before their first segment of MOTION (on an object of CATEGORY), "
                        "e.g. lie_down@sofa: what an older synthesizer made wrong")
    i = sub.add_parser("info", help="summarize a corpus")
    i.add_argument("folder", type=Path)
    st = sub.add_parser("stats", help="quality statistics (foot sliding, penetration, hand-object gap, ...)")
    st.add_argument("folder", type=Path)
    st.add_argument("--json", action="store_true", help="one JSON object")
    st.add_argument("--no-penetration", action="store_true", help="skip the (slower) skin penetration")
    sh = sub.add_parser("sheet", help="contact sheet: a key frame of each motion type")
    sh.add_argument("folder", type=Path)
    sh.add_argument("--out", type=Path, required=True, help="PNG file")


def run(args: argparse.Namespace) -> int:
    from collections import Counter

    from hsi_sim.corpus.format import Corpus

    if args.corpus_command == "stats":
        import json

        from hsi_sim.corpus.stats import corpus_stats

        stats = corpus_stats(Corpus.load(args.folder), penetration=not args.no_penetration, progress=not args.json)
        if args.json:
            print(json.dumps(stats))
        else:
            for k, v in stats.items():
                print(f"{k:<24} {v:.4g}" if isinstance(v, float) else f"{k:<24} {v}")
        return 0
    if args.corpus_command == "sheet":
        from hsi_sim.corpus.stats import contact_sheet

        path, motions = contact_sheet(Corpus.load(args.folder), args.out)
        print(f"{path}: {len(motions)} motion types")
        return 0
    if args.corpus_command == "build":
        from hsi_sim.corpus.build import (build_corpus, focus_motions, seat_approach_angle, seat_turn_share,
                                          seated_hold_range)
        from hsi_sim.paths import mocap_root

        seat_approach_angle(args.seat_approach, focus_motions(args.focus))  # bad input is reported before anything else
        seat_turn_share(args.seat_turn, focus_motions(args.focus))
        seated_hold_range(args.seated_hold)
        if mocap_root() is None:
            from hsi_sim.errors import UserError

            raise UserError("no motion data found; set HSI_SIM_MOCAP to the mocap folder (README, 'Motion data')")
        corpus = build_corpus(args.out, args.split, args.hours, args.seed, args.workers, args.generated,
                              focus=args.focus, seated_hold=args.seated_hold, seat_approach=args.seat_approach,
                              seat_turn=args.seat_turn)
    elif args.corpus_command == "merge":
        from hsi_sim.corpus.merge import merge_corpora

        corpus = merge_corpora(args.folders, args.out, cut_before=args.cut_before)
        print(f"{args.out}: " + " + ".join(f"{p['folder']} ({p['sequences']} sequences)" for p in corpus.meta["parts"]))
    else:
        corpus = Corpus.load(args.folder)
    stages = Counter(s.stage for s in corpus.segments)
    motions = Counter(s.motion_type for s in corpus.segments)
    print(f"{len(corpus.sequences)} sequences, {corpus.hours:.3f} h, {len(corpus.segments)} segments, "
          f"{len({s.scene for s in corpus.sequences})} scenes")
    print("stages   " + ", ".join(f"{k} {v}" for k, v in stages.most_common()))
    print("motions  " + ", ".join(f"{k} {v}" for k, v in motions.most_common()))
    return 0
