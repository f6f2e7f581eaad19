"""Auto-regressive rollout: plan stages -> windows of generated motion -> humanoid and objects in MuJoCo."""
