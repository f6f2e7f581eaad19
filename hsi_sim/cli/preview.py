"""Sample a trained generator once per motion type of a corpus (no rollout: the data's text,
goals and object poses; the model's own motion) and render data | sample tiles to a PNG."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

NAME = "preview"
HELP = "contact sheet of generator samples, one per motion type"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--policy", type=Path, default=Path("policies/default"), help="policy folder")
    p.add_argument("--corpus", type=Path, default=Path("data/corpus/eval"), help="corpus folder")
    p.add_argument("--out", type=Path, required=True, help="PNG file")
    p.add_argument("--windows", type=int, default=3, help="windows per sample (1.4 s each, default 3)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true", help="print the per-type errors as JSON")


def run(args: argparse.Namespace) -> int:
    from hsi_sim.corpus.format import Corpus
    from hsi_sim.model.generator import MotionGenerator
    from hsi_sim.train.preview import preview_sheet, sample_motion_types

    generator = MotionGenerator.load(args.policy)
    corpus = Corpus.load(args.corpus)
    samples = sample_motion_types(generator, corpus, args.windows, args.seed)
    path = preview_sheet(samples, corpus, args.out)
    errors = {s["motion_type"]: round(s["error_m"], 3) for s in samples}
    if args.json:
        print(json.dumps({"png": str(path), "error_m": errors}))
    else:
        for k, v in errors.items():
            print(f"{k:24s} {v:.3f} m")
        print(f"wrote {path}")
    return 0
