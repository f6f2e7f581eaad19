"""Interactive front end (a client of ``hsi_sim``): plays saved trajectories in MuJoCo's viewer."""
