"""One place for the numeric checks of a user's input (command line, episode files): finite numbers,
the right count, in range. Each check raises a one-line :class:`UserError` naming the value and
the fix, and runs before anything is loaded or written (``rollout.session.run_episode``)."""

from __future__ import annotations

import math
import numbers

import numpy as np

from hsi_sim.errors import UserError

MAX_COORD_M = 1000.0  # no scene is a kilometre across: a larger coordinate is a typo (or a unit mix-up)


def _show(values) -> str:
    return "(" + ", ".join(f"{v:g}" if isinstance(v, float) else repr(v) for v in values) + ")"


def vector(values, n: int | tuple[int, ...], what: str, fix: str) -> np.ndarray:
    """``values`` as float64 (n,) of finite numbers within ±MAX_COORD_M, or a UserError."""
    sizes = (n,) if isinstance(n, int) else n
    try:
        seq = list(np.asarray(values, dtype=object).ravel())
    except Exception:  # noqa: BLE001 - anything that is not a sequence of numbers
        seq = None
    if seq is None or len(seq) not in sizes or not all(isinstance(v, numbers.Real) and not isinstance(v, bool)
                                                       for v in seq):
        raise UserError(f"{what} must be {' or '.join(str(s) for s in sizes)} numbers, got {values!r}; {fix}")
    arr = np.array([float(v) for v in seq], np.float64)
    if not np.isfinite(arr).all():
        raise UserError(f"{what} {_show(arr.tolist())} is not finite (NaN or infinity); {fix}")
    if np.abs(arr).max(initial=0.0) > MAX_COORD_M:
        raise UserError(f"{what} {_show(arr.tolist())} is over {MAX_COORD_M:g} m from the origin; {fix}")
    return arr


def start(value, what: str = "the start", fix: str = "give --start X Y HEADING_DEG in metres and degrees") \
        -> tuple[float, float, float] | None:
    """A start pose (x m, y m, heading degrees), heading wrapped to [-180, 180)."""
    if value is None:
        return None
    x, y, h = vector(value, 3, what, fix)
    return float(x), float(y), float((h + 180.0) % 360.0 - 180.0)


def goal(value, what: str = "the goal", fix: str = "give --goal X Y Z in metres, a point inside the room") \
        -> np.ndarray | None:
    """An explicit goal (x, y) or (x, y, z) m."""
    if value is None:
        return None
    return vector(value, (2, 3), what, fix)


def integer(value, what: str, lo: int, hi: int | None = None, fix: str = "") -> int:
    """A whole number in lo..hi (hi None: no upper bound)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise UserError(f"{what} must be a whole number, got {value!r}{'; ' + fix if fix else ''}")
    value = int(value)
    if value < lo or (hi is not None and value > hi):
        span = f"{lo}..{hi}" if hi is not None else f">= {lo}"
        raise UserError(f"{what} must be {span}, got {value}{'; ' + fix if fix else ''}")
    return value


def number(value, what: str, lo: float, hi: float, fix: str = "") -> float:
    """A finite number in [lo, hi]."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(float(value)) \
            or not lo <= float(value) <= hi:
        raise UserError(f"{what} must be a number in {lo:g}-{hi:g}, got {value!r}{'; ' + fix if fix else ''}")
    return float(value)
