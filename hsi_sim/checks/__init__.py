"""Physical-plausibility checks of humanoid trajectories in scenes: skin points, penetration,
foot sliding, ground contact and floating, MuJoCo contacts, object drop tests."""
