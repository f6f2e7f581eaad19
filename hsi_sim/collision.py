"""Collision bits shared by the humanoid and scenes (MuJoCo contype / conaffinity).

A pair of geoms collides when either's contype meets the other's conaffinity. The humanoid
never collides with itself (it is kinematic and its capsules overlap at the joints); a grasped
object collides with the scene and other objects but not with the humanoid that holds it.
"""

STATIC_BIT, HUMANOID_BIT, OBJECT_BIT, GRASPED_BIT = 1, 2, 4, 8
STATIC_COLLISION = (STATIC_BIT, HUMANOID_BIT | OBJECT_BIT)
HUMANOID_COLLISION = (HUMANOID_BIT, STATIC_BIT | OBJECT_BIT)
OBJECT_COLLISION = (OBJECT_BIT, STATIC_BIT | HUMANOID_BIT | OBJECT_BIT)
GRASPED_COLLISION = (GRASPED_BIT, STATIC_BIT | OBJECT_BIT)
