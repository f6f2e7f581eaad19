"""Scenes: the MJCF scene format, loading with the humanoid attached, occupancy and navigation."""

from hsi_sim.scene.loader import Anchor, Scene, SceneObject, SemanticIndex, load_scene

__all__ = ["Anchor", "Scene", "SceneObject", "SemanticIndex", "load_scene"]
