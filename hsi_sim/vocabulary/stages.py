"""The stage kinds (LINGO's stage types): every corpus segment, planned stage and model window
is one of these. Their order is the model's stage index (``STAGES.index(kind)``: the goal
encoder's and the dual voxel grid's stage rules), so it must not change under a trained policy."""

from __future__ import annotations

LOCOMOTION, REACH, SCENE_INTERACTION, HAND_HELD, RELEASE = "locomotion", "reach", "scene_interaction", "hand_held", "release"
STAGES = (LOCOMOTION, REACH, SCENE_INTERACTION, HAND_HELD, RELEASE)

#: motion type -> the body axis whose yaw its facing goal gives (``corpus.windows.facing_goal``): seated, the
#: heading; lying, the pelvis→head axis. The rollout gives the anchor's facing for these.
FACING_GOALS = {"sit_down": "heading", "lie_down": "body"}
