"""A warm live session (hsi_sim.rollout.live.LiveSession), as the viewer uses it.

``live_first_frame_s``: from ``instruct()`` to the instruction's first frame published for
playback (planning, the first window, its IK), median over 6 instructions in living_room_01 after
a warm-up one (the viewer draws the next frame within 1/30 s more). ``live_realtime_factor``:
seconds of motion generated per wall second while an instruction runs (from ``instruct()`` to
idle, IK included), median over the same instructions; >= 1 means generation stays ahead of 30
frames/s playback."""

from __future__ import annotations

import statistics
import time

from benchmarks import Result
from hsi_sim.rollout.live import LiveSession

METRICS = ("live_first_frame_s", "live_realtime_factor")
INSTRUCTIONS = ("walk to the armchair", "walk to the sofa", "walk to the bookshelf") * 2


def run() -> list[Result]:
    first, factor = [], []
    with LiveSession("living_room_01", seed=0) as s:
        s.wait_ready()
        s.instruct("walk to the tv stand")  # warm-up
        s.wait_idle()
        for text in INSTRUCTIONS:
            before = s.generated
            t0 = time.perf_counter()
            s.instruct(text)
            while s.generated == before:
                time.sleep(0.001)
            first.append(time.perf_counter() - t0)
            s.wait_idle()
            factor.append((s.generated - before) / 30.0 / (time.perf_counter() - t0))
    return [Result("live_first_frame_s", statistics.median(first), "s", "lower", 1.0),
            Result("live_realtime_factor", statistics.median(factor), "x", "higher", 1.0)]
