"""Train the generator (motion diffusion) or the autonomous stage scheduler on a corpus.

Writes the policy folder: KIND.safetensors + KIND.json (EMA weights, config, statistics),
KIND_log.jsonl, README.md (the model card) and resume/ (the state --resume continues from).
Under torchrun every process trains on its share of each batch (DistributedDataParallel)."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

NAME = "train"
HELP = "train the generator or the stage scheduler"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("network", choices=("generator", "scheduler"))
    p.add_argument("--corpus", type=Path, default=Path("data/corpus/default"), help="training corpus folder")
    p.add_argument("--eval-corpus", type=Path, default=Path("data/corpus/eval"), help="validation corpus folder")
    p.add_argument("--out", type=Path, required=True, help="policy folder, e.g. policies/default")
    p.add_argument("--preset", default="default", help="default | release | tiny")
    p.add_argument("--config", dest="config_file", default=None, help="JSON overrides: {generator|scheduler|train: {...}}")
    p.add_argument("--resume", action="store_true", help="continue from OUT/resume")
    p.add_argument("--steps", type=int, default=None, help="total optimizer steps (overrides the config)")
    p.add_argument("--max-hours", type=float, default=None, help="stop resumably after this wall time")
    p.add_argument("--init", type=Path, default=None,
                   help="policy folder whose network this one starts from (fine-tuning; new inputs start at zero)")
    p.add_argument("--workers", type=int, default=2, help="processes for the window cache (default 2)")


def run(args: argparse.Namespace) -> int:
    from hsi_sim.errors import UserError
    from hsi_sim.train.policy import train_policy

    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UserError(f"cannot create the policy folder {args.out}: {e.strerror}") from None
    command = "hsi-sim " + " ".join(shlex.quote(a) for a in args.argv)
    try:
        result = train_policy(args.network, args.corpus, args.eval_corpus, args.out, args.preset, args.config_file,
                              args.resume, args.steps, args.max_hours, args.workers, command, init=args.init)
    except KeyboardInterrupt:
        print(f"hsi-sim: interrupted; the checkpoint in {args.out} is saved, continue with --resume", file=sys.stderr)
        return 130
    figures = ", ".join(f"{k} {v:.4g}" for k, v in result.validation.items() if isinstance(v, float))
    state = "finished" if result.finished else "stopped (continue with --resume)"
    print(f"{args.network}: {state} at step {result.step} after {result.seconds / 3600:.2f} h; {figures}")
    return 0
