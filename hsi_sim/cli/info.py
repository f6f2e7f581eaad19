"""Print versions, the OpenGL backend that works, and the data paths."""

from __future__ import annotations

import argparse
import json
import platform

NAME = "info"
HELP = "versions, OpenGL backend, data paths"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print one JSON object")


def collect() -> dict:
    import mujoco
    import numpy
    import torch

    import hsi_sim
    from hsi_sim import gl, paths

    backends = {b: gl.probe(b) for b in ("egl", "osmesa")}
    mocap = paths.mocap_root()
    return {
        "hsi_sim": hsi_sim.__version__,
        "python": platform.python_version(),
        "mujoco": mujoco.__version__,
        "torch": torch.__version__,
        "numpy": numpy.__version__,
        "mujoco_gl": gl.current_backend(),
        "gl_backends": {b: ("ok" if ok else f"unavailable: {msg}") for b, (ok, msg) in backends.items()},
        "project_root": str(paths.project_root()),
        "scenes": str(paths.scenes_dir()),
        "policies": str(paths.policies_dir()),
        "mocap": str(mocap) if mocap else None,
        "cache": str(paths.cache_dir()),
    }


def run(args: argparse.Namespace) -> int:
    info = collect()
    if args.json:
        print(json.dumps(info))
        return 0
    width = max(len(k) for k in info)
    for k, v in info.items():
        if isinstance(v, dict):
            v = ", ".join(f"{a}: {b}" for a, b in v.items())
        if k == "mocap" and v is None:
            v = "not found (set HSI_SIM_MOCAP; see README, 'Motion data')"
        print(f"{k:<{width}}  {v}")
    return 0
