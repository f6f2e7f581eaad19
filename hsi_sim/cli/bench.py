"""Run the benchmarks of ``benchmarks/`` and print their figures (JSON lines with --json)."""

from __future__ import annotations

import argparse
import json

from hsi_sim.errors import UserError

NAME = "bench"
HELP = "speed and accuracy benchmarks"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--only", nargs="+", metavar="NAME", help="run only the benchmarks producing these metrics")
    p.add_argument("--json", action="store_true",
                   help='one JSON object per line: {"name", "value", "unit", "better", "target"}')


def run(args: argparse.Namespace) -> int:
    from benchmarks import registry

    table = registry()
    wanted = args.only or list(table)
    unknown = [n for n in wanted if n not in table]
    if unknown:
        raise UserError(f"unknown benchmark {', '.join(unknown)}; known: {', '.join(table)}")
    functions = list(dict.fromkeys(table[n] for n in wanted))
    for fn in functions:
        for result in fn():
            if args.only and result.name not in wanted:
                continue
            if args.json:
                print(json.dumps(result.as_json()), flush=True)
            else:
                ok = {True: "meets", False: "MISSES", None: ""}[result.meets_target]
                target = f"target {'>=' if result.better == 'higher' else '<='} {result.target:g} {ok}" if result.target is not None else ""
                print(f"{result.name:<28} {result.value:12.3f} {result.unit:<9} {target}", flush=True)
    return 0
