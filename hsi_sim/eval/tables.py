"""Records -> the tables: mean ± 1.96σ/√n per metric, per suite and row (results.json, results.md).

σ is the sample standard deviation (ddof 1; 0 for n = 1); a fraction's interval uses the same
formula on its 0/1 values. Skipped trials are counted with their reasons, never averaged in; a
run that crashed (its record has ``error``) counts as a failure in every fraction, is left out of
the continuous means, and is counted per row (``crashed``)."""

from __future__ import annotations

from collections import Counter

import numpy as np

from hsi_sim.eval.runner import ROWS, SEATED_HOLD_S


def stat(values) -> dict:
    """{"mean", "ci95", "n"} of the finite values (None without any)."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], np.float64)
    if not len(v):
        return {"mean": None, "ci95": None, "n": 0}
    ci = 1.96 * float(v.std(ddof=1)) / np.sqrt(len(v)) if len(v) > 1 else 0.0
    return {"mean": float(v.mean()), "ci95": ci, "n": int(len(v))}


def _median(values) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.median(v)) if v else None


def _rows(records: list[dict], row: str, **match) -> tuple[list[dict], list[dict]]:
    """(finished runs, crashed runs) of one row (and kind)."""
    rs = [r for r in records if r.get("row") == row and not r.get("skipped")
          and all(r.get(k) == v for k, v in match.items())]
    return [r for r in rs if "error" not in r], [r for r in rs if "error" in r]


def _skips(records: list[dict]) -> dict:
    return dict(Counter(r["skipped"] for r in records if r.get("skipped")))


def locomotion(records: list[dict]) -> dict:
    out = {}
    for row in ROWS["locomotion"]:
        rs, bad = _rows(records, row)
        out[row] = {"pene_scene_pct": stat([100 * r["pene_scene"] for r in rs]), "pene_mean": stat([r["pene_mean"] for r in rs]),
                    "median_pene_mean": _median([r["pene_mean"] for r in rs]),
                    "pene_max": stat([r["pene_max"] for r in rs]), "foot_sliding_cm": stat([r["foot_sliding_cm"] for r in rs]),
                    "arrived": stat([float(r["arrived"]) for r in rs] + [0.0] * len(bad)), "trials": len(rs) + len(bad),
                    "crashed": len(bad)}
    out["skipped"] = _skips([r for r in records if r.get("row") in (None, "ours")])
    return out


def reaching(records: list[dict]) -> dict:
    out = {}
    for row in ROWS["reaching"]:
        rs, bad = _rows(records, row)
        out[row] = {"error_m": stat([r["error_m"] for r in rs]), "median_error_m": _median([r["error_m"] for r in rs]),
                    "time_s": stat([r["time_s"] for r in rs]), "median_time_s": _median([r["time_s"] for r in rs]),
                    "success": stat([float(r["success"]) for r in rs] + [0.0] * len(bad)),
                    "reached": stat([float(r["time_s"] is not None) for r in rs] + [0.0] * len(bad)),
                    "last_frame_error_m": stat([r["last_frame_error_m"] for r in rs]),
                    "closest_m": stat([r["closest_m"] for r in rs]), "trials": len(rs) + len(bad), "crashed": len(bad),
                    "walked": stat([float(r.get("walked", True)) for r in rs] + [0.0] * len(bad))}
    out["skipped"] = _skips([r for r in records if r.get("row") in (None, "model_alone")])
    return out


def _stage_figure(records: list[dict], motion: str, key: str) -> list[float]:
    return [s["strict"][key] for r in records for s in r.get("stages", [])
            if s["motion_type"] == motion and key in (s.get("strict") or {})]


def episodes(records: list[dict]) -> dict:
    out: dict = {}
    kinds = list(dict.fromkeys(r["kind"] for r in records if "kind" in r))
    for row in ROWS["episodes"]:
        per = {}
        for kind in kinds:
            rs, bad = _rows(records, row, kind=kind)
            fails = Counter(f"{r['failed_stage']}: {_short(r['reason'])}" for r in rs if not r["success"])
            fails.update(f"crash: {_short(r['error'])}" for r in bad)
            entry = {"success": stat([float(r["success"]) for r in rs] + [0.0] * len(bad)), "trials": len(rs) + len(bad),
                     "crashed": len(bad), "failures": dict(fails.most_common())}
            if kind in ("sit", "multi_step", "get_up"):
                entry["median_sit_facing_deg"] = _median(_stage_figure(rs, "sit_down", "facing_deg"))
            held = [r["seated_hold_s"] for r in rs if r.get("seated_hold_s") is not None]  # sit trials only
            if held:
                entry["seated_hold_given_seated"] = stat([float(h >= SEATED_HOLD_S) for h in held])
            if kind == "get_up":
                got = [s for r in rs for s in r.get("stages", []) if s["motion_type"] in ("stand_up", "get_up")]
                entry["rise_success_given_reached"] = stat([float(s["success"]) for s in got])
            per[kind] = entry
        rig = [r["rigidity"] for r in records if r.get("row") == row and r.get("rigidity")]
        per["rigidity"] = {"played_vs_generated_mean_mm": stat([g["played_vs_generated_mean_mm"] for g in rig]),
                           "played_vs_generated_p95_mm": stat([g["played_vs_generated_p95_mm"] for g in rig])}
        out[row] = per
    out["skipped"] = _skips([r for r in records if r.get("row") in (None, "ours")])
    return out


def _short(reason: str | None) -> str:
    """A reason without its figures, so that like failures count together."""
    import re

    text = re.sub(r"[-+]?\d+(\.\d+)?", "#", reason or "")
    return text.split(" (rule")[0][:90]


AGGREGATE = {"locomotion": locomotion, "reaching": reaching, "episodes": episodes}


def _f(s: dict | None, digits: int = 3, scale: float = 1.0) -> str:
    if not s or s.get("mean") is None:
        return "—"
    return f"{s['mean'] * scale:.{digits}f} ± {s['ci95'] * scale:.{digits}f}"


def _num(value: float | None, digits: int = 3) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def markdown(results: dict) -> str:
    """results.json -> results.md."""
    lines = [f"# Evaluation: {results['policy']}", "",
             f"Scenes: {', '.join(results['scenes'])}; trials per suite (per episode type): {results['trials']}; "
             f"seeds: {results['seeds']}; wall time {results['wall_s'] / 60:.1f} min on {results['workers']} worker(s) "
             f"for this call (the runs' own times add up to {results.get('runs_s', 0) / 60:.1f} min, earlier calls "
             "included when it resumed)"
             f"{' (partial: interrupted)' if results.get('partial') else ''}.",
             "Every figure is measured on the played body (FK of the retargeted qpos); mean ± 1.96σ/√n.", ""]
    if "locomotion" in results:
        t = results["locomotion"]
        lines += ["## Table 1: locomotion (blocked start/goal pairs ≥ 2 m apart)", "",
                  "Pene_mean's runs are heavy-tailed (a walk that stays in a wall for a second outweighs all others): "
                  "its median is beside it.", "",
                  "| row | n | Pene%scene | Pene_mean | median Pene_mean | Pene_max | foot sliding (cm) | arrived ≤ 0.5 m |",
                  "|---|---|---|---|---|---|---|---|"]
        for row, what in ROWS["locomotion"].items():
            r = t[row]
            lines.append(f"| {row}: {what} | {r['trials']} | {_f(r['pene_scene_pct'], 3)} | {_f(r['pene_mean'])} | "
                         f"{_num(r.get('median_pene_mean'))} | {_f(r['pene_max'])} | {_f(r['foot_sliding_cm'])} | "
                         f"{_f(r['arrived'], 2)} |")
        lines += _skip_lines(t["skipped"])
    if "reaching" in results:
        t = results["reaching"]
        lines += ["## Table 2: reaching (start 0.45–1.5 m away, heading ±90° off the target)", "",
                  "As in the paper's object reaching, the character walks towards the target and reaches it: the "
                  "planner's plan of the trial's text with the target as its goal (a walk to a touch spot 0.45–0.7 m "
                  "from it, then the reach; the reach runs from wherever the walk ended; walk arrived = the walk met "
                  "its 0.12 m arrival). Time used counts from the trial's start. "
                  "error = index knuckle of the hand that reached (the one that came closer: the generator is not "
                  "told which; the guides pull the planned one) to target where the reach ended (the hand's "
                  "farthest rest, in the body's own frame, from where it was when the reach began, found without the target; "
                  "the corpus's reach stages go on "
                  "to stand back up, so the stage's last frame is after the withdrawal — its error is the column "
                  "before last); time = first within 0.20 m; success = error ≤ 0.06 m.", "",
                  "| row | n | error (m) | median error | time used (s) | median time | success | within 0.20 m | "
                  "error at the stage's last frame | closest approach | walk arrived |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
        for row, what in ROWS["reaching"].items():
            r = t[row]
            lines.append(f"| {row}: {what} | {r['trials']} | {_f(r['error_m'])} | {_num(r['median_error_m'])} | "
                         f"{_f(r['time_s'], 2)} | {_num(r.get('median_time_s'), 2)} | "
                         f"{_f(r['success'], 2)} | {_f(r['reached'], 2)} | {_f(r['last_frame_error_m'])} | {_f(r['closest_m'])} | "
                         f"{_f(r['walked'], 2)} |")
        lines += _skip_lines(t["skipped"])
    if "interaction" in results:
        t = results["interaction"]
        lines += ["## Table 3: interaction realism (eval corpus windows, text–motion feature evaluator)", "",
                  t.get("note", ""), "",
                  "| row | FID ↓ | Diversity → | MultiModality | R-precision top-1 | top-2 | top-3 |", "|---|---|---|---|---|---|---|"]
        for row, r in t["rows"].items():
            rp = r["r_precision"]
            lines.append(f"| {row}: {r['what']} | {_f(r['fid'])} | {_f(r['diversity'])} | {_f(r['multimodality'])} | "
                         f"{_f(rp[0])} | {_f(rp[1])} | {_f(rp[2])} |")
        lines.append("")
        if t.get("pairs"):
            lines += ["Paired differences over the same generation seeds (A − B, mean ± 1.96σ/√reps; "
                      "the verdict names the row the whole interval favours):", "",
                      "| A | B | Δ FID | FID verdict | Δ top-3 | top-3 verdict |", "|---|---|---|---|---|---|"]
            for c in t["pairs"]:
                verdict = {k: {"a": c["a"], "b": c["b"], None: "inside the noise"}[c[k]["better"]] for k in ("fid", "top3")}
                lines.append(f"| {c['a']} | {c['b']} | {_f(c['fid'])} | {verdict['fid']} | {_f(c['top3'])} | "
                             f"{verdict['top3']} |")
            lines.append("")
    if "episodes" in results:
        t = results["episodes"]
        kinds = [k for k in next(iter(t[r] for r in ROWS["episodes"])) if k != "rigidity"]
        lines += ["## Episodes: strict success per instruction type", "",
                  "| type | " + " | ".join(ROWS["episodes"]) + " | first failing stage (ours, count) |",
                  "|---|" + "---|" * len(ROWS["episodes"]) + "---|"]
        for kind in kinds:
            cells = [f"{_f(t[row][kind]['success'], 2)} (n {t[row][kind]['trials']})" for row in ROWS["episodes"]]
            fails = "; ".join(f"{k} ×{v}" for k, v in list(t["ours"][kind]["failures"].items())[:4]) or "—"
            lines.append(f"| {kind} | " + " | ".join(cells) + f" | {fails} |")
        lines.append("")
        for row in ROWS["episodes"]:
            extra = []
            for kind in kinds:
                e = t[row][kind]
                if e.get("median_sit_facing_deg") is not None:
                    extra.append(f"{kind}: median sit facing error {e['median_sit_facing_deg']:.0f}°")
                if "seated_hold_given_seated" in e:
                    extra.append(f"{kind}: stays seated {SEATED_HOLD_S} s more once seated (one sample): "
                                 f"{_f(e['seated_hold_given_seated'], 2)}")
                if "rise_success_given_reached" in e:
                    extra.append(f"get up once seated / lying: {_f(e['rise_success_given_reached'], 2)}")
            rig = t[row]["rigidity"]
            extra.append(f"played vs generated joints: mean {_f(rig['played_vs_generated_mean_mm'], 1)} mm, "
                         f"95th pct {_f(rig['played_vs_generated_p95_mm'], 1)} mm")
            lines.append(f"- {row} ({ROWS['episodes'][row]}): " + "; ".join(extra))
        lines += _skip_lines(t["skipped"])
    return "\n".join(lines) + "\n"


def _skip_lines(skipped: dict) -> list[str]:
    if not skipped:
        return ["", "Skipped trials: none.", ""]
    return ["", "Skipped trials: " + "; ".join(f"{why} ×{n}" for why, n in skipped.items()) + ".", ""]
