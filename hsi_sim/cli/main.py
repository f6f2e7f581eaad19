"""``hsi-sim``: one entry point, one module per subcommand (a client of the ``hsi_sim`` library).

A user's mistake (bad file, shape, value, no OpenGL, unwritable folder) prints one line
``hsi-sim: error: ...`` and exits with code 2; set ``HSI_SIM_DEBUG=1`` for the traceback.
"""

from __future__ import annotations

import argparse
import os
import sys

import hsi_sim  # noqa: F401  (selects the GL backend before mujoco is imported)
from hsi_sim.errors import UserError
from hsi_sim.gl import NoGLBackend

USER_ERRORS = (UserError, NoGLBackend, ValueError, OSError)


def build_parser() -> argparse.ArgumentParser:
    from hsi_sim.cli import (bench, check, compose, corpus, demo, info, navigate, preview, retarget, rollout, run,
                             scenes, train)

    parser = argparse.ArgumentParser(prog="hsi-sim", description="Text-driven character-scene interaction in MuJoCo.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in (info, bench, demo, compose, retarget, navigate, check, scenes, corpus, train, preview, rollout, run):
        p = sub.add_parser(module.NAME, help=module.HELP, description=module.__doc__)
        module.add_arguments(p)
        p.set_defaults(run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # the command line, for records such as model cards
    try:
        return int(args.run(args) or 0)
    except KeyboardInterrupt:
        print("hsi-sim: interrupted", file=sys.stderr)
        return 130
    except USER_ERRORS as exc:
        if os.environ.get("HSI_SIM_DEBUG"):
            raise
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if isinstance(exc, OSError) and exc.filename and str(exc.filename) not in msg:
            msg = f"{msg}: {exc.filename}"
        print(f"hsi-sim: error: {msg}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
