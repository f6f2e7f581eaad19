"""hsi-sim: text-driven character-scene interaction in MuJoCo (a LINGO implementation).

Data flow: scene -> conditions -> model -> rollout -> episode record -> checks / viewer / export.
See docs/architecture.md for the map of the package.
"""

from hsi_sim.gl import select_backend as _select_backend

_select_backend()  # before anything imports mujoco: MuJoCo reads MUJOCO_GL once

__version__ = "0.1.0"
