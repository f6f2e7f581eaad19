"""Soak run: episodes back to back in one process, random library scenes and instructions.

    python -m benchmarks.soak --episodes 200 [--seed 0] [--policy DIR] [--keep DIR] [--json]

Each episode is a full ``run_episode`` (plan, rollout, IK, strict success, checks, save) of an
instruction drawn from what its scene has (walk to / sit on / lie on / pick up / put on / touch
a thing there, a gesture, a hand-held action, and now and then a phrase the scene cannot ground,
which must be refused as a UserError). After every episode the process's resident memory
(VmRSS), open file descriptors (/proc/self/fd) and threads (/proc/self/task) are read; the
verdict (:func:`verdict`) compares the end with the state after the first 10 episodes (warm-up:
caches, lazy imports, the text encoder): memory growth <= 50 MB (the steady level of the last 20
episodes; the peak, the slope and the same after malloc_trim are reported too), no more descriptors, no more threads, and no
exception other than a UserError. One JSON object per episode goes to SOAK_DIR/soak.jsonl and a
summary to stdout; exit code 0 when the verdict holds, 1 otherwise."""

from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import sys
import tempfile
import time
import traceback
from pathlib import Path

WARMUP = 10
MAX_GROWTH_MB = 50.0
GESTURES = ("wave", "bow", "raise your right hand", "look around", "stretch", "squat")
UNKNOWN = ("sit on the piano", "pick up the elephant", "walk to the spaceship")


def rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def trimmed_rss_mb() -> float:
    """VmRSS after a garbage collection and glibc's malloc_trim: the memory still in use, without
    what the allocator keeps cached for the next episode."""
    import ctypes
    import gc

    gc.collect()
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass
    return rss_mb()


def open_fds() -> int:
    return len(os.listdir("/proc/self/fd"))


def threads() -> int:
    return len(os.listdir("/proc/self/task"))


def instruction_for(scene, rng: random.Random) -> str:
    """A random instruction that the scene's contents can ground (or, about 1 in 15, one it cannot):
    a kind of action first (each about as likely), then one of its phrasings for this scene."""
    idx = scene.index
    kinds = {}
    for o in idx.objects.values():
        for a in o.anchors:
            kinds.setdefault(a.kind, set()).add(o.category)
    movable = sorted({o.category for o in idx.dynamic_objects})
    places = sorted(kinds.get("place", ()))
    groups = [[f"walk to the {c}" for c in sorted(idx.categories)] + ["walk", "turn around"],
              [f"sit on the {c}" for c in sorted(kinds.get("sit", ()))],
              [f"lie on the {c}" for c in sorted(kinds.get("lie", ()))],
              [f"pick up the {c}" for c in movable] + [f"touch the {c}" for c in movable],
              [f"pick up the {c} and put it on the {p}" for c in movable for p in places],
              [f"pick up the {c} and drink from it" for c in movable if c in ("cup", "mug", "glass", "bottle")],
              list(GESTURES), list(UNKNOWN)]
    weights = [0.5 if g is groups[-1] else 1.0 for g in groups]  # about 1 in 15 asks for what is not there
    group = rng.choices([g for g in groups if g], [w for g, w in zip(groups, weights) if g])[0]
    return rng.choice(group)


def verdict(rows: list[dict]) -> dict:
    """Figures of a soak log. Memory growth is the steady level at the end (median VmRSS of the
    last 20 episodes) minus VmRSS after the warm-up: single episodes peak and give it back (a long
    episode's arrays), so the peak is reported apart, with the slope over the second half."""
    import numpy as np

    base = rows[min(WARMUP, len(rows)) - 1]
    rss = np.array([r["rss_mb"] for r in rows])
    half = np.arange(len(rows) // 2, len(rows))
    slope = float(np.polyfit(half, rss[half], 1)[0]) * 100 if len(half) >= 2 else 0.0
    out = {"seconds_per_episode_median": float(np.median([r["seconds"] for r in rows])),
           "outcomes": {o: sum(r["outcome"] == o for r in rows) for o in ("success", "failed", "refused", "crash")},
           "rss_mb_first": rows[0]["rss_mb"], "rss_mb_after_warmup": base["rss_mb"],
           "rss_mb_steady_end": round(float(np.median(rss[-20:])), 1),
           "rss_mb_peak": float(rss.max()), "rss_peak_episode": int(rss.argmax()),
           "rss_slope_mb_per_100_episodes_second_half": round(slope, 2),
           "fds_after_warmup": base["fds"], "fds_last": rows[-1]["fds"], "fds_max": max(r["fds"] for r in rows),
           "threads_after_warmup": base["threads"], "threads_last": rows[-1]["threads"],
           "threads_max": max(r["threads"] for r in rows)}
    out["memory_growth_mb"] = round(out["rss_mb_steady_end"] - base["rss_mb"], 1)
    if all("rss_trimmed_mb" in r for r in rows):
        trimmed = np.array([r["rss_trimmed_mb"] for r in rows])
        out.update(rss_trimmed_mb_after_warmup=base["rss_trimmed_mb"], rss_trimmed_mb_last=float(trimmed[-1]),
                   rss_trimmed_mb_max_after_warmup=float(trimmed[WARMUP:].max(initial=trimmed[-1])),
                   memory_growth_trimmed_mb=round(float(np.median(trimmed[-20:])) - base["rss_trimmed_mb"], 1))
    out["ok"] = (out["outcomes"]["crash"] == 0 and out["memory_growth_mb"] <= MAX_GROWTH_MB
                 and out["fds_last"] <= base["fds"] and out["threads_last"] <= base["threads"])
    return out


def soak(episodes: int, seed: int = 0, policy: str | None = None, folder: Path | None = None,
         progress=print) -> dict:
    from hsi_sim.episode.record import load_episode
    from hsi_sim.errors import UserError
    from hsi_sim.paths import scenes_dir
    from hsi_sim.rollout.session import Instruction, run_episode
    from hsi_sim.scene import load_scene

    rng = random.Random(seed)
    names = [e["name"] for e in json.loads((scenes_dir() / "manifest.json").read_text())]
    work = Path(folder) if folder else Path(tempfile.mkdtemp(prefix="hsi-soak-"))
    work.mkdir(parents=True, exist_ok=True)
    log = (work / "soak.jsonl").open("w")
    rows, crashes = [], []
    t_start = time.perf_counter()
    for k in range(episodes):
        name = rng.choice(names)
        text = instruction_for(load_scene(name), rng)
        out = work / f"ep{k:04d}"
        t0 = time.perf_counter()
        row = {"episode": k, "scene": name, "instruction": text}
        try:
            ep = run_episode(name, [Instruction(text)], out, policy, seed=rng.randrange(2 ** 31))
            row.update(outcome="success" if ep.meta.get("success") else "failed", frames=ep.frames)
            assert load_episode(out).frames == ep.frames  # the record reads back whole
        except UserError as e:
            row.update(outcome="refused", reason=str(e)[:160])
        except Exception as e:  # noqa: BLE001 - a crash is what the soak looks for
            row.update(outcome="crash", reason=f"{type(e).__name__}: {e}"[:300])
            crashes.append({"episode": k, "scene": name, "instruction": text, "traceback": traceback.format_exc()})
        shutil.rmtree(out, ignore_errors=True)
        row.update(seconds=round(time.perf_counter() - t0, 2), rss_mb=round(rss_mb(), 1),
                   rss_trimmed_mb=round(trimmed_rss_mb(), 1), fds=open_fds(), threads=threads())
        rows.append(row)
        log.write(json.dumps(row) + "\n")
        log.flush()
        progress(f"{k + 1:4d}/{episodes} {row['outcome']:<8} {row['seconds']:6.1f} s  rss {row['rss_mb']:7.1f} MB  "
                 f"fds {row['fds']:3d}  threads {row['threads']:2d}  {name}: {text}")
    log.close()
    summary = {"episodes": len(rows), "wall_s": round(time.perf_counter() - t_start, 1), **verdict(rows),
               "log": str(work / "soak.jsonl"), "crashes": crashes[:5]}
    summary["ok"] = summary["ok"] and not crashes
    return summary


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.soak", description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--policy", default=None, help="policy folder (default policies/default)")
    p.add_argument("--keep", type=Path, default=None, help="folder for soak.jsonl (default a temporary one)")
    p.add_argument("--json", action="store_true", help="print only the summary, as one JSON object")
    args = p.parse_args(argv)
    if args.episodes < 1:
        p.error("--episodes must be at least 1")
    quiet = (lambda *_: None) if args.json else (lambda line: print(line, flush=True))
    summary = soak(args.episodes, args.seed, args.policy, args.keep, progress=quiet)
    print(json.dumps(summary, indent=None if args.json else 1))
    return 0 if summary["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
