"""The stage kinds (LINGO's stage types): every corpus segment, planned stage and model window
is one of these. Their order is the model's stage index (``STAGES.index(kind)``: the goal
encoder's and the dual voxel grid's stage rules), so it must not change under a trained policy."""

from __future__ import annotations

LOCOMOTION, REACH, SCENE_INTERACTION, HAND_HELD, RELEASE = "locomotion", "reach", "scene_interaction", "hand_held", "release"
STAGES = (LOCOMOTION, REACH, SCENE_INTERACTION, HAND_HELD, RELEASE)

#: motion type -> the body axis whose yaw its facing goal gives (``corpus.windows.facing_goal``, at the segment's
#: key frame): seated, the heading; lying, the pelvis→head axis; a turn on the spot, the heading it ends in. The
#: rollout gives the anchor's facing for sits and lies, and the way ahead's direction for turns.
FACING_GOALS = {"sit_down": "heading", "lie_down": "body", "turn": "heading"}


def routable(key: str) -> bool:
    """Whether ``key`` may name a generator route (``policy.json``): a stage kind, or a motion type the
    vocabulary has texts for (``texts.TEMPLATES``, ``actions.TEXT_KEY``), which overrides its stage kind's
    route (e.g. turns on the spot, locomotion windows, from a generator that reads the facing goal)."""
    from hsi_sim.vocabulary.actions import TEXT_KEY
    from hsi_sim.vocabulary.texts import TEMPLATES

    return key in STAGES or key in TEMPLATES or key in TEXT_KEY
