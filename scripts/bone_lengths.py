"""Bone-length variation of generated skeletons (issue 12's "generated bone-length std <= 10 mm").

For every episode folder under the given roots (episode.npz: ``joints``, the generated joints
(T, 28, 3) m at 30 fps): each bone's length (child joint - parent joint) per frame, its standard
deviation over the episode, and per episode the largest of those; prints the median and the 95th
percentile over episodes of that largest std, and of the mean over bones, in mm, per row (the
part of the folder name after the last '.', e.g. ``ours`` / ``no_guides``).

    .venv/bin/python scripts/bone_lengths.py out/eval_final/episodes [--json FILE]
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from hsi_sim import skeleton as sk


def bone_std_mm(joints: np.ndarray) -> np.ndarray:
    """(bones,) standard deviation over frames of each bone's length, mm."""
    return sk.bone_lengths(joints).std(axis=0) * 1e3


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("roots", nargs="+", type=Path)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    rows: dict[str, list[tuple[float, float]]] = defaultdict(list)
    for root in args.roots:
        for npz in sorted(root.rglob("episode.npz")):
            with np.load(npz) as f:
                std = bone_std_mm(f["joints"])
            row = npz.parent.name.rsplit(".", 1)[-1] if "." in npz.parent.name else npz.parent.name
            rows[row].append((float(std.max()), float(std.mean())))
    out = {}
    for row, vals in sorted(rows.items()):
        mx, mean = np.array(vals).T
        out[row] = {"episodes": len(vals), "max_bone_std_mm_median": round(float(np.median(mx)), 2),
                    "max_bone_std_mm_p95": round(float(np.percentile(mx, 95)), 2),
                    "mean_bone_std_mm_median": round(float(np.median(mean)), 2)}
        print(f"{row:<14} {len(vals):4d} episodes  largest bone std: median {out[row]['max_bone_std_mm_median']:6.2f} mm, "
              f"p95 {out[row]['max_bone_std_mm_p95']:6.2f} mm; mean over bones: median {out[row]['mean_bone_std_mm_median']:5.2f} mm")
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
