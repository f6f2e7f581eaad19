"""Speed and accuracy benchmarks behind ``hsi-sim bench``: one module per area.

Each benchmark function returns a list of :class:`Result`; ``REGISTRY`` maps metric names to
the function that measures them. Timings are medians over repeats after a warm-up run.
"""

from __future__ import annotations

import statistics
import time
from dataclasses import asdict, dataclass
from typing import Callable


@dataclass
class Result:
    name: str
    value: float
    unit: str
    better: str  # "higher" | "lower"
    target: float | None = None

    def as_json(self) -> dict:
        d = asdict(self)
        if d["target"] is None:
            d.pop("target")
        return d

    @property
    def meets_target(self) -> bool | None:
        if self.target is None:
            return None
        return self.value >= self.target if self.better == "higher" else self.value <= self.target


def median_seconds(fn: Callable[[], object], repeats: int = 5, warmup: int = 1) -> float:
    """Median wall time (s) of ``fn()`` over ``repeats`` runs after ``warmup`` runs."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def registry() -> dict[str, Callable[[], list[Result]]]:
    """Metric name -> benchmark function producing it (a function may produce several)."""
    from benchmarks import bench_ik, bench_live, bench_model, bench_render, bench_rollout, bench_scene

    table: dict[str, Callable[[], list[Result]]] = {}
    for module in (bench_ik, bench_render, bench_scene, bench_model, bench_rollout, bench_live):
        for metric in module.METRICS:
            table[metric] = module.run
    return table
