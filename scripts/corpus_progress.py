"""The progress range a policy was trained on, per motion type (issue 12).

The generator's text token carries the progress frame number (``model.text.TextProgressToken``):
training windows get ``progress = g - seg.start``, g the window's first generated frame (30 fps
output frames, ``corpus.windows``), and the rollout feeds 0, 42, 84, ... (``(frames - history) *
step`` more per window, ``RolloutEngine.run_stage``): the same units. This script prints, per motion
type of a corpus, its stage kind, how many segments, their length (median / max seconds), the
largest progress a segment can give (its length - 1 frames) and the largest progress of the training
windows as ``hsi-sim train`` indexes them (``windows.window_index`` at the training stride; a window
must lie inside its sequence, so the last frames of a sequence's last segment give none), which
rollout window (0-based) is the first whose progress exceeds it, and "in stage": the largest progress
at which ``--share`` of the windows still end inside their own segment (later ones show the next
stage's start). ``rollout.engine.PROGRESS_CAPS`` "max" and "in_stage" are those two columns.
``--bins``: per progress bin of a motion type, the share of windows reaching into the next segment
and the pelvis height at the window's end above the segment's key frame (seated / lying).

    .venv/bin/python scripts/corpus_progress.py data/corpus/default --stride 3 [--bins sit_down lie_down] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict

import numpy as np

from hsi_sim.corpus.format import FPS, Corpus
from hsi_sim.corpus.windows import WindowSpec, window_index


def progress_table(corpus: Corpus, stride: int, share: float = 0.75) -> dict[str, dict]:
    spec = WindowSpec(stride=stride)
    index = window_index(corpus, spec)
    seg_start = np.array([s.start for s in corpus.segments])
    prog = index[:, 1] + spec.first_generated - seg_start[index[:, 2]]
    seg_end = np.array([s.end for s in corpus.segments])
    inside = index[:, 1] + spec.span - 1 < seg_end[index[:, 2]]  # every frame of the window in its own segment
    per_seg = defaultdict(list)
    for k, p, i in zip(index[:, 2], prog, inside):
        per_seg[int(k)].append((int(p), bool(i)))
    rows: dict[str, dict] = {}
    new = (spec.frames - spec.history) * spec.step  # the rollout's increment per window (42)
    for k, seg in enumerate(corpus.segments):
        r = rows.setdefault(seg.motion_type, {"kind": set(), "lengths": [], "window_progress": []})
        r["kind"].add(seg.stage)
        r["lengths"].append(seg.end - seg.start)
        r["window_progress"].extend(per_seg.get(k, []))
    out = {}
    for mt, r in sorted(rows.items()):
        n = np.asarray(r["lengths"])
        pairs = np.asarray(r["window_progress"]).reshape(-1, 2) if r["window_progress"] else np.zeros((1, 2), int)
        wp, ins = pairs[:, 0], pairs[:, 1].astype(bool)
        trained = int(wp.max())
        # the largest progress at which at least `share` of the windows end inside their own segment (later
        # windows show the next stage's start: a sit-down's last windows are the stand-up's first frames)
        in_stage = [int(p) for p in np.unique(wp) if ins[wp == p].mean() >= share]
        out[mt] = {"kind": "/".join(sorted(r["kind"])), "segments": len(n),
                   "median_s": round(float(np.median(n)) / FPS, 2), "max_s": round(float(n.max()) / FPS, 2),
                   "segment_max_progress": int(n.max()) - 1, "windows": int(len(r["window_progress"])),
                   "window_max_progress": trained,
                   "window_p99_progress": int(np.percentile(wp, 99)),
                   "in_stage_progress": max(in_stage) if in_stage else None,
                   # the first rollout window k (0-based) whose progress 42 k exceeds the trained maximum
                   "first_untrained_window": trained // new + 1}
    return out


def progress_bins(corpus: Corpus, stride: int, motion_type: str, width: int = 21) -> list[dict]:
    """Per progress bin of a motion type's training windows: how many, the share whose frames run into the
    next segment, and the pelvis height at the window's last frame minus at the segment's key frame (seated /
    lying; ~0 while the body stays down, ~+0.3 m once a sit-down's next stage, the stand-up, has begun)."""
    spec = WindowSpec(stride=stride)
    index = window_index(corpus, spec)
    keep = np.array([corpus.segments[int(k)].motion_type == motion_type for k in index[:, 2]])
    rows = []
    for _, start, k in index[keep]:
        seg = corpus.segments[int(k)]
        j = corpus.sequences[seg.sequence].joints
        key = seg.key_frame if seg.key_frame is not None else seg.end - 1
        last = start + spec.span - 1
        rows.append((start + spec.first_generated - seg.start, last >= seg.end, float(j[last, 0, 2] - j[key, 0, 2])))
    if not rows:
        return []
    p, into, rise = (np.asarray(c) for c in zip(*rows))
    out = []
    for lo in range(0, int(p.max()) + 1, width):
        m = (p >= lo) & (p < lo + width)
        if m.any():
            out.append({"progress": f"{lo}-{lo + width - 1}", "windows": int(m.sum()),
                        "into_next_stage": round(float(into[m].mean()), 2),
                        "pelvis_above_key_frame_median_m": round(float(np.median(rise[m])), 3)})
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("corpus", nargs="?", default="data/corpus/default")
    ap.add_argument("--stride", type=int, default=3, help="window stride (source frames), as trained (3)")
    ap.add_argument("--share", type=float, default=0.75,
                    help="in_stage_progress: the largest progress at which this share of windows ends in its segment")
    ap.add_argument("--bins", nargs="*", default=[], metavar="MOTION_TYPE",
                    help="also the per-progress figures of these motion types (progress_bins)")
    ap.add_argument("--json", help="also write the table here")
    a = ap.parse_args(argv)
    table = progress_table(Corpus.load(a.corpus), a.stride, a.share)
    cols = ["kind", "segments", "median_s", "max_s", "segment_max_progress", "windows", "window_max_progress",
            "window_p99_progress", "first_untrained_window", "in_stage_progress"]
    print("| motion type | " + " | ".join(cols) + " |")
    print("|---" * (len(cols) + 1) + "|")
    for mt, r in table.items():
        print(f"| {mt} | " + " | ".join(str(r[c]) for c in cols) + " |")
    corpus = None
    bins = {}
    for mt in a.bins:
        corpus = corpus or Corpus.load(a.corpus)
        bins[mt] = progress_bins(corpus, a.stride, mt)
        print(f"\n{mt}: progress | windows | into the next stage | pelvis at the window's end - at the key frame (m)")
        for b in bins[mt]:
            rise = b["pelvis_above_key_frame_median_m"]
            print(f"  {b['progress']} | {b['windows']} | {b['into_next_stage']:.2f} | {rise:+.3f}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"corpus": a.corpus, "stride": a.stride, "motion_types": table, "bins": bins}, f, indent=1)


if __name__ == "__main__":
    main()
