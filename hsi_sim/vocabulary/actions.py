"""The motion types the corpus synthesizes and the planner plans (beyond the stage kinds of
:mod:`.stages`), and the distances both keep.

- ``HAND_HELD_ACTIONS``: in-place actions with a held object -> the object categories they use;
- ``GESTURES``: in-place actions without an object;
- ``TEXT_KEY``: motion type -> its template key in :data:`.texts.TEMPLATES` where they differ;
- ``PLAN_CLEARANCE`` (m): walks are planned on the walkable map of this clearance (the pelvis must
  keep to the 0.25 m map);
- ``GESTURE_CLEARANCE`` (m): free floor around the pelvis for bowing, squatting, stretching;
- ``TURN_BEFORE_WALK`` (rad): a walk whose way is this far off the heading starts with a turn on
  the spot (every corpus walk starts facing its path);
- ``OVER_SURFACE_M`` (m): a put-down lets go only this far inside its place surface's edges;
  ``PLACE_MARGIN_M`` (m): the planner's place point lies this much farther in, so that an object
  carried to within it of the point is over the surface;
- ``WITHIN_REACH`` (m): a pelvis this far (horizontally) from a hand goal reaches it without more
  steps (the corpus's reaches start 0.45-0.75 m from theirs, the planner's spots 0.45-0.85 m)."""

from __future__ import annotations

import numpy as np

PLAN_CLEARANCE = 0.3
GESTURE_CLEARANCE = 0.7
TURN_BEFORE_WALK = float(np.deg2rad(45.0))
OVER_SURFACE_M = 0.03
PLACE_MARGIN_M = 0.05
WITHIN_REACH = (0.4, 0.75)
HAND_HELD_ACTIONS = {
    "drink": ("cup", "mug", "glass", "bottle", "can"), "eat": ("bowl", "apple", "orange", "banana", "plate"),
    "read_book": ("book",), "phone_call": ("phone",), "play_gamepad": ("gamepad",), "type_laptop": ("laptop", "keyboard"),
    "use_remote": ("remote",), "pour": ("kettle", "bottle", "jar"), "wipe": ("towel",),
}
GESTURES = ("wave_right_hand", "wave_left_hand", "wave_both_hands", "raise_right_hand", "raise_left_hand",
            "raise_both_hands", "bow", "point", "stretch", "look_around", "squat")
TEXT_KEY = {"read_book": "read", "wave_right_hand": "wave", "wave_left_hand": "wave", "wave_both_hands": "wave",
            "raise_right_hand": "raise_hand", "raise_left_hand": "raise_hand", "raise_both_hands": "raise_hand"}
