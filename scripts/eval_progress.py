"""Strict episodes of chosen instruction types, with and without a progress cap (issue 12).

``hsi-sim eval --suite episodes`` runs every type and the rows ours / no_guides / rule_ends; this runs
the same trials (the same draw: ``harness.draw`` over all types, then filtered, so trial k of a type
is the eval's trial k) for the types given, through the eval harness's own runner and records, with
the rows given. A row ``NAME_cap_TABLE`` is row NAME with ``RolloutSettings.progress_cap = TABLE``
(``rollout.engine.PROGRESS_CAPS``: "max", "in_stage"). Prints and writes (OUT/summary.json) per row
and type: strict success, and for the sit / lie stages the median of the strict figures (sit: facing
error, |pelvis height error|, distance to the seat point; lie: body off the bed's axis, from
horizontal, distance to the anchor), how many of those stages ran to the length guard, and the
trials whose verdict differs between a capped row and its row NAME.

    .venv/bin/python scripts/eval_progress.py --kinds sit lie --rows ours no_guides ours_cap_max \\
        no_guides_cap_max ours_cap_in_stage no_guides_cap_in_stage --trials 30 --workers 2 --out out/eval_progress
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
from dataclasses import replace
from pathlib import Path

import numpy as np

from hsi_sim.eval import harness, runner, tables
from hsi_sim.eval import trials as T

CAP = "_cap_"
STAGE_FIGURES = {"sit_down": ("facing_deg", "height_off_m", "seat_distance_m"),
                 "lie_down": ("axis_deg", "tilt_deg", "anchor_distance_m")}


def _row_settings(row: str, seed: int):
    if CAP in row:
        base, cap = row.split(CAP, 1)
        s, need = _BASE(base, seed)
        return replace(s, progress_cap=cap), need
    return _BASE(row, seed)


_BASE = runner.row_settings


def _init(policy: str | None) -> None:
    runner.row_settings = _row_settings  # runner._start looks it up at call time
    harness._init(policy)


def summary(records: list[dict]) -> dict:
    out: dict = {}
    for r in records:
        e = out.setdefault(r["row"], {}).setdefault(r["kind"], {"trials": 0, "success": 0, "crashed": 0, "stages": {}})
        e["trials"] += 1
        e["success"] += bool(r.get("success"))
        e["crashed"] += "error" in r
        for s in r.get("stages", []):
            if s["motion_type"] not in STAGE_FIGURES:
                continue
            st = e["stages"].setdefault(s["motion_type"], {"n": 0, "strict_success": 0, "length_guard": 0,
                                                             **{k: [] for k in STAGE_FIGURES[s["motion_type"]]}})
            st["n"] += 1
            st["strict_success"] += bool(s["success"])
            st["length_guard"] += "length guard" in (s.get("engine_reason") or "")
            for k in STAGE_FIGURES[s["motion_type"]]:
                if k in (s.get("strict") or {}):
                    st[k].append(abs(float(s["strict"][k])))
    for row in out.values():
        for e in row.values():
            st = tables.stat([1.0] * e["success"] + [0.0] * (e["trials"] - e["success"]))  # as the eval's tables
            e["success_rate"], e["ci95"] = round(st["mean"], 3), round(st["ci95"], 3)
            for st in e["stages"].values():
                for k in list(st):
                    if isinstance(st[k], list):
                        st["median_" + k] = round(float(np.median(st[k])), 3) if st[k] else None
                        del st[k]
    return out


def sit_facing(out: Path, records: list[dict], windows: int = 4, new: int = 42) -> dict:
    """Per row: median facing error (played body, deg off the sit anchor's facing, as the strict rule measures
    it) of the sit-down stages at their first frame, after their first ``windows`` windows (the last of which
    has progress 126, within every cap and the training windows' range) and at their last frame."""
    from hsi_sim import skeleton as sk
    from hsi_sim.episode.record import load_episode
    from hsi_sim.scene import load_scene

    scenes, rows = {}, {}
    for r in records:
        folder = out / "episodes" / f"{r['id']}.{r['row']}"
        if r.get("kind") != "sit" or not folder.is_dir():
            continue
        ep = load_episode(folder)
        stage = next((s for s in ep.meta["stages"] if s["motion_type"] == "sit_down"), None)
        if stage is None:
            continue
        if r["scene"] not in scenes:
            scenes[r["scene"]] = {a.name: a for a in load_scene(r["scene"]).index.anchors}
        facing = scenes[r["scene"]][stage["anchor_site"]].facing
        start, end = stage["start_frame"], stage["end_frame"] - 1
        frames = (start, min(start + windows * new, end), end)
        heading = sk.heading(ep.played[list(frames)].astype(np.float64))
        off = np.abs(np.rad2deg((heading - facing + np.pi) % (2 * np.pi) - np.pi)).tolist()
        rows.setdefault(r["row"], []).append(off)
    return {row: dict(zip(("start", f"after_{windows}_windows", "end"),
                          np.round(np.median(np.asarray(v), axis=0), 1).tolist()), n=len(v))
            for row, v in sorted(rows.items())}


def flips(records: list[dict]) -> dict:
    """Per capped row with its uncapped row NAME run too: trials that pass only with the cap / only without it."""
    by = {(r["row"], r["id"]): bool(r.get("success")) for r in records}
    out = {}
    for row in sorted({r["row"] for r in records if CAP in r["row"]}):
        base = row.split(CAP, 1)[0]
        ids = sorted(i for (rw, i) in by if rw == row and (base, i) in by)
        if ids:
            out[row] = {"gained": [i for i in ids if by[(row, i)] and not by[(base, i)]],
                        "lost": [i for i in ids if by[(base, i)] and not by[(row, i)]], "pairs": len(ids)}
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kinds", nargs="+", default=["sit"], choices=T.EPISODE_KINDS)
    ap.add_argument("--rows", nargs="+", default=["ours", "no_guides", "ours_cap_in_stage", "no_guides_cap_in_stage"])
    ap.add_argument("--trials", type=int, default=30)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--scenes", nargs="+", default=["eval"])
    ap.add_argument("--policy", default=None)
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args(argv)
    from hsi_sim.rollout.engine import PROGRESS_CAPS

    for row in a.rows:
        base, _, cap = row.partition(CAP)
        if base not in runner.ROWS["episodes"] or (cap and cap not in PROGRESS_CAPS):
            ap.error(f"row {row!r}: not one of {', '.join(runner.ROWS['episodes'])}, optionally with "
                     f"{CAP}{'|'.join(PROGRESS_CAPS)}")
    from hsi_sim.rollout.policy import resolve_policy

    policy = str(resolve_policy(a.policy))
    drawn = [t for t in harness.draw(["episodes"], T.resolve_scenes(a.scenes), a.trials, 1) if t["kind"] in a.kinds]
    out = a.out
    out.mkdir(parents=True, exist_ok=True)
    jobs, records = [], []
    for t in drawn:
        for row in a.rows:
            path = harness._record_path(out, "episodes", f"{t['id']}.{row}")
            if t.get("skipped"):
                continue
            if harness._done(path, harness.fingerprint(t, row, policy)):
                records.append(json.loads(path.read_text()))
            else:
                jobs.append((t, row, str(out)))
    print(f"{len(drawn)} trials x {len(a.rows)} rows: {len(jobs)} to run, {len(records)} on disk", flush=True)
    if jobs:
        with mp.get_context("spawn").Pool(a.workers, initializer=_init, initargs=(policy,)) as pool:
            for i, (key, rec) in enumerate(pool.imap_unordered(harness._run, jobs)):
                harness._write(harness._record_path(out, "episodes", key), rec)
                records.append(rec)
                print(f"{i + 1}/{len(jobs)} {key}: {'ok' if rec.get('success') else 'failed'} ({rec['wall_s']} s)",
                      flush=True)
    res = {"kinds": a.kinds, "rows": a.rows, "trials": a.trials, "policy": policy, "summary": summary(records),
           "flips": flips(records), "median_sit_facing_deg": sit_facing(out, records)}
    (out / "summary.json").write_text(json.dumps(res, indent=1))
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
