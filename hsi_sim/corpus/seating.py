"""Where to sit on a seat, from the scene's signed distance (the seat's shape, not only its anchor).

The scene format's sit anchor is the pelvis target 0.1 m above the cushion, somewhere on the
seat's depth. Seated, the knees are about KNEE_FORWARD m in front of the pelvis and the shins hang
from them; on a deep seat whose base reaches the floor (a sofa, an armchair) the shins would
go through the base. So:

- :func:`seat_front`: distance r (m) along the facing from the anchor to where the space at
  shin height (z = 0.15 and 0.30 m) is free by the shin's radius, s(anchor + r f, z) >= SHIN_RADIUS;
- :func:`sit_target`: the anchor moved forward by max(0, r - (KNEE_FORWARD - SHIN_RADIUS)),
  so the backs of the knees come to the seat's front edge (people sit forward on deep seats);
- :func:`leg_clearance`: how far (m) the lower legs of a pose are from the furniture, to check
  the seated stance that results (the builder tries feet farther forward while it is < 0);
- :func:`lie_room`: how far (m) from a lie anchor toward the feet the surface is free at shin and
  foot height — a two-seat sofa's arm is 0.8 m away, too close for straight legs, so the lying
  pose bends its knees there (``interactions.lie_down``).
"""

from __future__ import annotations

import numpy as np

from hsi_sim import skeleton as sk
from hsi_sim.checks.metrics import scene_sdf
from hsi_sim.scene.occupancy import OccupancyGrid

J = sk.INDEX
#: capsule radius of the shin and half height of the foot (m), the humanoid's geoms
SHIN_RADIUS, FOOT_HALF = 0.05, 0.045
#: horizontal distance (m) of the seated knees in front of the pelvis (113_15 on our humanoid)
KNEE_FORWARD = 0.34
#: heights (m) at which the seat's front is looked for; search range and step (m)
SHIN_HEIGHTS = (0.15, 0.30)
SEARCH, STEP = 0.8, 0.01
#: farthest the pelvis is moved forward of the anchor (m)
MAX_FORWARD = 0.3
_SAMPLES = np.linspace(0.0, 1.0, 5)


def seat_front(grid: OccupancyGrid, bounds: np.ndarray, anchor: np.ndarray, facing: float) -> float:
    """Distance r (m) in front of the sit ``anchor`` (3,) along ``facing`` (rad) from which the
    space at every SHIN_HEIGHTS height is free by SHIN_RADIUS (0 if already free at the anchor;
    SEARCH if never)."""
    fwd = np.array([np.cos(facing), np.sin(facing), 0.0])
    r = np.arange(0.0, SEARCH + 1e-9, STEP)
    pts = np.array([[*(np.asarray(anchor)[:2] + ri * fwd[:2]), z] for ri in r for z in SHIN_HEIGHTS])
    free = (scene_sdf(grid, bounds, pts) >= SHIN_RADIUS).reshape(len(r), len(SHIN_HEIGHTS)).all(axis=1)
    # the first r from which it stays free
    blocked = np.flatnonzero(~free)
    if len(blocked) == 0:
        return 0.0
    last = blocked[-1]
    return float(r[last + 1]) if last + 1 < len(r) else SEARCH


def sit_target(grid: OccupancyGrid, bounds: np.ndarray, anchor: np.ndarray, facing: float) -> np.ndarray:
    """The pelvis target (3,) for sitting on the seat of ``anchor`` (3,) facing ``facing``: moved
    forward by min(MAX_FORWARD, max(0, seat_front - (KNEE_FORWARD - SHIN_RADIUS))) m."""
    shift = min(MAX_FORWARD, max(0.0, seat_front(grid, bounds, anchor, facing) - (KNEE_FORWARD - SHIN_RADIUS)))
    out = np.array(anchor, dtype=np.float64)
    out[:2] += shift * np.array([np.cos(facing), np.sin(facing)])
    return out


def leg_clearance(joints: np.ndarray, grid: OccupancyGrid, bounds: np.ndarray) -> float:
    """Smallest clearance (m, negative inside) of the lower legs of one pose (28, 3) from the
    furniture: min over 5 samples of each shin (knee-ankle) of s - SHIN_RADIUS and of each foot
    (ankle-toe) of s - FOOT_HALF."""
    j = np.asarray(joints, dtype=np.float64)
    out = np.inf
    for side in ("left", "right"):
        for a, b, r in ((J[f"{side}_knee"], J[f"{side}_ankle"], SHIN_RADIUS), (J[f"{side}_ankle"], J[f"{side}_foot"], FOOT_HALF)):
            pts = j[a] + _SAMPLES[:, None] * (j[b] - j[a])
            out = min(out, float(scene_sdf(grid, bounds, pts).min()) - r)
    return out


#: heights (m) above the lying surface at which lie_room looks for the furniture (heels, shins of bent legs);
#: the clearance kept (m); how far it looks (m)
LIE_HEIGHTS, LIE_CLEARANCE, LIE_SEARCH = (0.06, 0.16), 0.02, 1.4


def lie_room(grid: OccupancyGrid, bounds: np.ndarray, anchor: np.ndarray, head_yaw: float, surface: float) -> float:
    """Distance r (m) from the lie ``anchor`` (3,) toward the feet (-``head_yaw``) to the first point
    where the space LIE_HEIGHTS above ``surface`` (m) is closer than LIE_CLEARANCE to the furniture
    (a sofa's arm, a footboard); LIE_SEARCH if free that far."""
    down = -np.array([np.cos(head_yaw), np.sin(head_yaw)])
    r = np.arange(0.0, LIE_SEARCH + 1e-9, STEP)
    pts = np.array([[*(np.asarray(anchor)[:2] + ri * down), surface + z] for ri in r for z in LIE_HEIGHTS])
    blocked = (scene_sdf(grid, bounds, pts) < LIE_CLEARANCE).reshape(len(r), len(LIE_HEIGHTS)).any(axis=1)
    hit = np.flatnonzero(blocked)
    return float(r[hit[0]]) if len(hit) else LIE_SEARCH
