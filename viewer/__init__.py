"""Interactive front end, a client of ``hsi_sim``: ``hsi-sim view`` on MuJoCo Studio (studio.py: the
panel plugin and the simulation loop; overlays.py: the overlay geoms; replay.py: a saved episode
as a frame source) and ``viewer.play`` (a saved trajectory in MuJoCo's native viewer)."""
