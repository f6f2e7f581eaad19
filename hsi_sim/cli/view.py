"""Open a live session in MuJoCo Studio's viewer: type an instruction, double-click the floor for a
goal, watch the character do it while it is generated; or replay a saved episode.

The web viewer (default) serves a page on 127.0.0.1 (this machine only; --public serves every
interface) and prints its URL: open it in a browser. --native opens Studio's desktop window
(needs a display). The panel "hsi-sim" has the scene picker, the instruction box (Run / Stop),
seed, playback speed, the goal, pause / step / scrub, the stage timeline, overlay toggles,
saving the episode and its physical checks (README: "Interactive viewer sessions")."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

NAME = "view"
HELP = "live session (or episode replay) in MuJoCo Studio's web viewer"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("target", nargs="?", default="living_room_01",
                   help="library scene, MJCF path or episode folder (default living_room_01)")
    p.add_argument("--policy", default=None, help="policy folder or name under policies/ (default: default)")
    p.add_argument("--port", type=int, default=0, help="port of the web viewer (default: the first free from 8080)")
    p.add_argument("--public", action="store_true",
                   help="serve every network interface, not only 127.0.0.1 (no authentication: anyone who can "
                        "reach the port can watch and control the session)")
    p.add_argument("--native", action="store_true", help="Studio's desktop window instead of the web viewer")
    p.add_argument("--lite", action="store_true",
                   help="draw without shadows, reflections, skybox and haze (for software WebGL, e.g. headless Chromium)")
    p.add_argument("--overlays", nargs="*", default=None, metavar="LAYER",
                   help="overlays switched on at start (goal voxels path anchors penetration contacts; "
                        "default: goal path)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--start", nargs=3, type=float, default=None, metavar=("X", "Y", "HEADING_DEG"))
    p.add_argument("--instruction", default=None, help="text put in the instruction box (press Run to start it)")
    p.add_argument("--status", type=Path, default=None,
                   help="write the session's state as JSON to this file every 0.25 s (scripts, tests)")
    p.add_argument("--seconds", type=float, default=None, help="serve this long, then exit (default: until Ctrl-C)")


def run(args: argparse.Namespace) -> int:
    from hsi_sim.errors import UserError

    if not 0 <= args.port <= 65535:
        raise UserError(f"--port {args.port} is not a port number (0-65535; 0 picks the first free from 8080)")
    if args.native and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or sys.platform == "darwin"):
        raise UserError("--native needs a display (no DISPLAY here); leave it out to use the web viewer in a browser")
    if args.seconds is not None and not args.seconds > 0:
        raise UserError(f"--seconds {args.seconds:g} must be positive")
    if args.status is not None and not args.status.parent.is_dir():
        raise UserError(f"the folder of --status {args.status} does not exist")
    from viewer.overlays import LAYERS
    from viewer.studio import launch, open_source

    unknown = sorted(set(args.overlays or ()) - set(LAYERS))
    if unknown:
        raise UserError(f"unknown overlay {', '.join(unknown)}; choose from {' '.join(LAYERS)}")

    print(f"hsi-sim view: loading {args.target} ...", flush=True)
    source = open_source(args.target, args.policy, seed=args.seed, start=args.start)
    if hasattr(source, "wait_ready"):
        source.wait_ready()

    def ready(loop) -> None:
        if args.native:
            print("hsi-sim view: Studio's window is open; close it or press Ctrl-C to quit", flush=True)
        elif args.public:
            print(f"hsi-sim view: serving {loop.scene.name} at {loop.url} on EVERY network interface (--public): "
                  "anyone who can reach this port can watch and control the session", flush=True)
        else:
            print(f"hsi-sim view: serving {loop.scene.name} at {loop.url} (this machine only; --public to serve "
                  "others); Ctrl-C quits", flush=True)

    try:
        launch(source, args.policy, port=args.port, public=args.public, native=args.native, status=args.status,
               seconds=args.seconds, instruction=args.instruction, on_ready=ready,
               lite=args.lite, layers=args.overlays)
    except OSError as e:
        if e.errno in (98, 48):  # EADDRINUSE
            raise UserError(f"port {args.port} is in use; choose another --port or 0 for a free one") from None
        raise
    return 0
