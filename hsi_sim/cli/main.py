"""``hsi-sim``: one entry point, one module per subcommand (a client of the ``hsi_sim`` library).

A user's mistake (a :class:`UserError`: bad file, shape, value, unwritable folder; no OpenGL; an
OS error on a file the user named) prints one line ``hsi-sim: error: ...`` and exits with code 2.
Anything else is an internal fault, not the user's: its traceback is printed and the exit code is 3.
Set ``HSI_SIM_DEBUG=1`` to get the traceback of a user error too. Ctrl-C exits with 130.
"""

from __future__ import annotations

import argparse
import gc
import os
import re
import sys
import traceback
from pathlib import Path

import hsi_sim  # noqa: F401  (selects the GL backend before mujoco is imported)
from hsi_sim.errors import UserError
from hsi_sim.gl import NoGLBackend

USER_ERRORS = (UserError, NoGLBackend)
INTERNAL_ERROR = 3


class Parser(argparse.ArgumentParser):
    """argparse with one-line usage errors (``hsi-sim: error: CMD: ...; see hsi-sim CMD --help``) and
    negative numbers in any float spelling (``-1e+16``, ``-inf``) read as values, not options."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-(?:(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|inf|infinity|nan)$",
                                                   re.IGNORECASE)

    def error(self, message: str):
        command = self.prog.removeprefix("hsi-sim").strip()
        self.exit(2, f"hsi-sim: error: {command + ': ' if command else ''}{' '.join(message.split())}; "
                     f"see {self.prog} --help\n")


def build_parser() -> argparse.ArgumentParser:
    from hsi_sim.cli import (bench, check, compose, corpus, demo, evaluate, export, info, inspect, navigate, policy,
                             preview, retarget, rollout, run, scenes, train, view)

    parser = Parser(prog="hsi-sim", description="Text-driven character-scene interaction in MuJoCo.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in (info, bench, demo, compose, retarget, navigate, check, scenes, corpus, train, policy, preview,
                   rollout, run, evaluate, export, inspect, view):
        p = sub.add_parser(module.NAME, help=module.HELP, description=module.__doc__)
        module.add_arguments(p)
        p.set_defaults(run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        return _main(argv)
    finally:
        if argv is None:  # the program itself, about to exit (a caller in-process passes argv and goes on)
            gc.freeze()  # the interpreter's shutdown then skips walking the heap torch built (~0.4 s of every run)


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # --help (0) or a usage error (2, one line): a code, also when called in-process
        return e.code if isinstance(e.code, int) else 2
    args.argv = list(sys.argv[1:] if argv is None else argv)  # the command line, for records such as model cards
    try:
        return int(args.run(args) or 0)
    except KeyboardInterrupt:
        print("hsi-sim: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader of our output went away (`| head`): stop quietly, as the shell's tools do
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except Exception as exc:  # noqa: BLE001 - sorted into the user's mistakes and our faults
        if os.environ.get("HSI_SIM_DEBUG"):
            raise
        if not (isinstance(exc, USER_ERRORS) or _on_named_file(exc, args)):
            traceback.print_exc()
            print(f"hsi-sim: internal error ({type(exc).__name__}): this is a fault in hsi-sim, not in your input; "
                  "please report it with the command line and the traceback above", file=sys.stderr)
            return INTERNAL_ERROR
        msg = str(exc).splitlines()[0] if str(exc).strip() else type(exc).__name__
        if isinstance(exc, OSError) and exc.filename and str(exc.filename) not in msg:
            msg = f"{msg}: {exc.filename}"
        print(f"hsi-sim: error: {msg}", file=sys.stderr)
        return 2


def _on_named_file(exc: BaseException, args: argparse.Namespace) -> bool:
    """An OS error (missing, unreadable, unwritable) on a path the user gave, or inside one."""
    if not isinstance(exc, OSError) or not exc.filename:
        return False
    failed = Path(os.fspath(exc.filename)).absolute()
    named = [Path(v).absolute() for v in vars(args).values() if isinstance(v, (str, Path)) and str(v)]
    return any(failed == p or p in failed.parents for p in named)


if __name__ == "__main__":
    sys.exit(main())
