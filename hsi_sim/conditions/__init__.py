"""Conditions of one generation window: the dual voxel grid (and, later, text and goal)."""
