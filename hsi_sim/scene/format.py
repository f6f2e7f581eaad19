"""Names of the scene format's conventions (docs/scene-format.md) and its geom groups."""

from __future__ import annotations

import re

from hsi_sim.collision import GRASPED_COLLISION, HUMANOID_COLLISION, OBJECT_COLLISION, STATIC_COLLISION  # noqa: F401

ROOM_TYPE_TEXT = "hsi:room_type"
BOUNDS_NUMERIC = "hsi:bounds"
CATEGORY_PREFIX = "hsi:category:"
ANCHOR_KINDS = ("sit", "lie", "grasp", "place")
ROOM_TYPES = ("bedroom", "living_room", "office", "kitchen", "dining_room", "shop")

#: geom groups: static scenery and furniture, dynamic objects (the humanoid uses 2)
STATIC_GROUP = 0
DYNAMIC_GROUP = 1
#: site group of anchor sites: hidden in renders (MuJoCo shows site groups 0-2 by default)
ANCHOR_GROUP = 3
HUMANOID_PREFIX = "humanoid/"

#: weld stiffness (solref: time constant s, damping ratio) for grasped objects
WELD_SOLREF = (0.005, 1.0)
HANDS = ("left_wrist", "right_wrist")

_ANCHOR = re.compile(r"^(?P<body>.+):(?P<kind>sit|lie|grasp|place)(?:_(?P<n>\d+))?$")
_TRAILING_NUMBER = re.compile(r"_\d+$")


def parse_anchor(site_name: str) -> tuple[str, str] | None:
    """(body, kind) of an anchor site name ``BODY:KIND[_n]``, else None."""
    m = _ANCHOR.match(site_name)
    return (m["body"], m["kind"]) if m else None


def default_category(body_name: str) -> str:
    """Category of a body without an explicit one: its name without a trailing ``_<number>``."""
    return _TRAILING_NUMBER.sub("", body_name)


def weld_name(hand: str, obj: str) -> str:
    """Name of the inactive weld between a humanoid hand body and a dynamic object."""
    return f"grasp:{hand}:{obj}"
