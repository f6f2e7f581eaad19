"""``python -m viewer ARGS`` is ``hsi-sim view ARGS`` (a live session or an episode replay in MuJoCo
Studio's viewer); ``python -m viewer.play FILE`` plays a saved trajectory in MuJoCo's native viewer."""

import sys

from hsi_sim.cli.main import main

sys.exit(main(["view", *sys.argv[1:]]))
