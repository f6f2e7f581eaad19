"""hsi-sim: text-driven character-scene interaction in MuJoCo (a LINGO implementation).

Data flow: scene -> conditions -> model -> rollout -> episode record -> checks / viewer / export.
See docs/architecture.md for the map of the package.
"""

import os as _os

# OpenMP threads that sleep instead of spinning while they wait: on a 2-core machine shared with
# MuJoCo, renderers and worker processes, spinning threads made training 3-5x slower (measured:
# 3.4 s/step spinning vs 0.7 s/step passive beside a 2-process corpus build). Set before torch loads.
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from hsi_sim.gl import select_backend as _select_backend  # noqa: E402

_select_backend()  # before anything imports mujoco: MuJoCo reads MUJOCO_GL once

__version__ = "0.1.0"
