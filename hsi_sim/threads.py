"""Frame-parallel work on threads. numpy, scipy.ndimage and MuJoCo release the GIL in their inner
loops, so independent chunks of frames run on the cores at once; each chunk does exactly what
one pass over all frames would do to its frames, so the results are the same to the bit."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor

#: threads for frame-parallel work: the cores this process may use, at most 2 (the target machine)
WORKERS = max(1, min(2, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1))


def thread_map(fn: Callable, items: Iterable, workers: int | None = None) -> list:
    """``[fn(x) for x in items]``, on ``workers`` threads (default :data:`WORKERS`) when there is
    more than one item; an exception in ``fn`` is raised here."""
    items = list(items)
    workers = WORKERS if workers is None else workers
    if workers <= 1 or len(items) <= 1:
        return [fn(x) for x in items]
    with ThreadPoolExecutor(min(workers, len(items))) as pool:
        return list(pool.map(fn, items))


def frame_slices(frames: int, parts: int | None = None, min_frames: int = 64) -> list[slice]:
    """``frames`` split into ``parts`` (default :data:`WORKERS`) contiguous slices of at least
    ``min_frames`` each (one slice for a short sequence)."""
    parts = max(1, min(WORKERS if parts is None else parts, frames // max(min_frames, 1)))
    cuts = [round(k * frames / parts) for k in range(parts + 1)]
    return [slice(a, b) for a, b in zip(cuts[:-1], cuts[1:])]
