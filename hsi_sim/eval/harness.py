"""``evaluate``: draw the trials, run every (trial, seed, row) not yet on disk, write the tables.

Layout under ``out``: ``trials.json`` (what was drawn), ``records/<suite>/<id>-s<k>.<row>.json``
(one per run, written atomically, so a rerun of the same command skips what is done and an
interrupt loses at most the runs in flight), ``tracks/`` (played qpos of locomotion / reaching
runs) and ``episodes/`` (the episode records of the episodes suite) for the pictures,
``results.json`` and ``results.md`` (written also on Ctrl-C, marked partial), and
``worst_<suite>.png`` (the worst runs of each suite at their worst frame, captioned)."""

from __future__ import annotations

import json
import multiprocessing as mp
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from hsi_sim.episode.record import atomic_write
from hsi_sim.eval import tables, trials as T
from hsi_sim.eval.runner import ROWS, RUNNERS, Context

_CTX: Context | None = None


def _init(policy: str | None) -> None:
    global _CTX
    import torch

    torch.set_num_threads(1)
    _CTX = Context(policy)


def _run(job: tuple[dict, str, str]) -> tuple[str, dict]:
    trial, row, out = job
    folder = Path(out)
    key = f"{trial['id']}.{row}"
    side = (folder / "episodes" / key) if trial["suite"] == "episodes" else (folder / "tracks" / f"{key}.npz")
    side.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    try:
        rec = RUNNERS[trial["suite"]](_CTX, trial, row, side)
    except Exception as e:  # noqa: BLE001 - a crash in one run is a recorded failure, not a lost evaluation
        rec = {"error": f"{type(e).__name__}: {e}", "success": False, "badness": 1e9}
    rec.update(row=row, id=trial["id"], scene=trial["scene"], seed=trial["seed"], wall_s=round(time.perf_counter() - t0, 2),
               fingerprint=fingerprint(trial, row, _CTX.policy_ref),
               **{k: trial[k] for k in ("kind", "instructions", "text") if k in trial})
    return key, rec


def fingerprint(trial: dict, row: str, policy: str | None) -> str:
    """What a record was made from: the trial, the row, the policy's weights (path, size, mtime) —
    a rerun reuses a record only when this matches (another policy or seed runs afresh)."""
    import hashlib

    from hsi_sim.rollout.policy import resolve_policy

    h = hashlib.sha256(json.dumps({k: v for k, v in trial.items() if k != "id"}, sort_keys=True).encode())
    h.update(row.encode())
    for f in sorted(Path(resolve_policy(policy)).glob("*.safetensors")):
        st = f.stat()
        h.update(f"{f.name} {st.st_size} {st.st_mtime_ns}".encode())
    return h.hexdigest()[:16]


def _done(path: Path, want: str) -> bool:
    try:
        return json.loads(path.read_text()).get("fingerprint") == want
    except (OSError, ValueError):
        return False


def _record_path(out: Path, suite: str, key: str) -> Path:
    return out / "records" / suite / f"{key}.json"


def draw(suites: list[str], scenes: list[str], trials: int, seeds: int, seed: int = 0,
         kinds: list[str] | None = None) -> list[dict]:
    """Every trial of ``suites`` × ``seeds`` (seed k adds 1000 k to each trial's seed); ``kinds``: only
    these episode kinds (drawn as in the full draw, so their trials are the same)."""
    drawn = []
    for suite in suites:
        if suite == "locomotion":
            base = T.locomotion_trials(scenes, trials, seed)
        elif suite == "reaching":
            base = T.reaching_trials(scenes, trials, seed)
        elif suite == "episodes":
            base = T.episode_trials(scenes, trials, seed)
            if kinds is not None:
                base = [t for t in base if t["kind"] in kinds]
        else:
            continue
        for k in range(seeds):
            drawn += [{**t, "id": f"{t['id']}-s{k}", "seed": t["seed"] + 1000 * k} for t in base]
    return drawn


def evaluate(suites: list[str], out: str | Path, policy: str | None = None, scenes: list[str] = ("eval",),
             trials: int = 30, seeds: int = 1, workers: int = 1, seed: int = 0, pictures: bool = True,
             corpus: str | None = None, train_corpus: str | None = None, ablations: dict | None = None,
             kinds: list[str] | None = None, reps: int = 3, compare: list[tuple[str, str]] | None = None,
             clip_every_s: float | None = None) -> dict:
    """Run the suites (see the module docstring); returns results.json's content. ``kinds``: only
    these episode kinds (``trials.EPISODE_KINDS``); ``reps``, ``compare`` and ``clip_every_s``:
    Table 3's generations per row, paired comparisons and clip starts (``realism.evaluate``)."""
    from hsi_sim.paths import writable_folder
    from hsi_sim.rollout.policy import resolve_policy

    t0 = time.time()
    out = writable_folder(out)
    policy_dir = str(resolve_policy(policy))
    refs = T.resolve_scenes(list(scenes))
    drawn = draw(suites, refs, trials, seeds, seed, kinds)
    atomic_write(out / "trials.json", lambda tmp: Path(tmp).write_text(json.dumps(drawn, indent=1)))
    jobs, done, wanted = [], 0, {}
    for t in drawn:
        for row in ROWS[t["suite"]]:
            path = _record_path(out, t["suite"], f"{t['id']}.{row}")
            wanted[f"{t['id']}.{row}"] = None if t.get("skipped") else fingerprint(t, row, policy_dir)
            if t.get("skipped"):
                _write(path, {**t, "row": row})
                done += 1
            elif _done(path, wanted[f"{t['id']}.{row}"]):
                done += 1
            else:
                jobs.append((t, row, str(out)))
    results = {"policy": policy_dir, "scenes": [T.scene_key(r) for r in refs], "trials": trials, "seeds": seeds,
               "workers": workers, "suites": list(suites)}
    partial = False
    try:
        _run_jobs(jobs, done, workers, policy_dir, out)
        if "interaction" in suites:
            from hsi_sim.eval import realism

            try:
                results["interaction"] = realism.evaluate(policy_dir, out, corpus=corpus, train_corpus=train_corpus,
                                                          ablations=ablations or {}, windows=max(200, 40 * trials),
                                                          reps=reps, compare=compare, clip_every_s=clip_every_s)
            except Exception as e:  # noqa: BLE001 - the other tables are still written; the reason is in this one
                results["interaction"] = {"rows": {}, "note": f"not measured: {type(e).__name__}: {e}"}
    except KeyboardInterrupt:
        partial = True
    results.update(_aggregate(out, [s for s in suites if s in tables.AGGREGATE], wanted))
    run_s = sum(r.get("wall_s", 0.0) for suite in results.values() if isinstance(suite, dict)
                for r in suite.pop("_records", []))
    results.update(partial=partial, wall_s=round(time.time() - t0, 1), runs_s=round(run_s, 1))
    atomic_write(out / "results.json", lambda tmp: Path(tmp).write_text(json.dumps(results, indent=1)))
    atomic_write(out / "results.md", lambda tmp: Path(tmp).write_text(tables.markdown(results)))
    if partial:
        raise KeyboardInterrupt
    if pictures:
        for suite in suites:
            if suite in RUNNERS:
                worst_picture(out, suite)
    return results


def _write(path: Path, rec: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda tmp: Path(tmp).write_text(json.dumps(rec, indent=1, default=_jsonable)))


def _jsonable(x):
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(type(x).__name__)


def _run_jobs(jobs: list, done: int, workers: int, policy: str, out: Path) -> None:
    bar = tqdm(total=done + len(jobs), initial=done, desc="eval", unit="run")
    suite_of = {f"{t['id']}.{row}": t["suite"] for t, row, _ in jobs}
    try:
        if workers <= 1:
            _init(policy)
            for job in jobs:
                key, rec = _run(job)
                _write(_record_path(out, suite_of[key], key), rec)
                bar.update(1)
        else:
            with mp.get_context("spawn").Pool(workers, initializer=_init, initargs=(policy,)) as pool:
                for key, rec in pool.imap_unordered(_run, jobs):
                    _write(_record_path(out, suite_of[key], key), rec)
                    bar.update(1)
    finally:
        bar.close()


def _aggregate(out: Path, suites: list[str], wanted: dict) -> dict:
    """The tables of the records this evaluation asked for (``wanted``: record key -> fingerprint,
    None for a skipped trial); a stale record from another policy or draw is not counted."""
    res = {}
    for suite in suites:
        recs = []
        for p in sorted((out / "records" / suite).glob("*.json")):
            r = json.loads(p.read_text())
            key = p.name[: -len(".json")]
            if key in wanted and (r.get("skipped") or r.get("fingerprint") == wanted[key]):
                recs.append(r)
        res[suite] = tables.AGGREGATE[suite](recs)
        res[suite]["runs"] = len(recs)
        res[suite]["_records"] = recs  # for the run time in all (dropped before writing)
    return res


def worst_picture(out: Path, suite: str, count: int = 6) -> Path | None:
    """``worst_<suite>.png``: the ``count`` worst runs of the suite's first row at their key frame."""
    from hsi_sim.episode.record import load_episode, scene_qpos
    from hsi_sim.render.video import FollowCamera, TrajectoryRenderer, caption_lines, write_png
    from hsi_sim.scene import load_scene

    row = next(iter(ROWS[suite]))
    recs = [json.loads(p.read_text()) for p in (out / "records" / suite).glob(f"*.{row}.json")]
    recs = sorted([r for r in recs if not r.get("skipped") and "key_frame" in r], key=lambda r: -r["badness"])[:count]
    if not recs:
        return None
    tiles = []
    for r in recs:
        scene = load_scene(r["scene"])
        if suite == "episodes":
            ep = load_episode(out / "episodes" / f"{r['id']}.{row}")
            q = scene_qpos(scene, ep)
            label = (f"{' / '.join(r['instructions'])}", f"{r.get('failed_stage')}: {r.get('reason') or r.get('error')}")
        else:
            with np.load(out / "tracks" / f"{r['id']}.{row}.npz") as z:
                hq = z["qpos"].astype(np.float64)
            q = np.repeat(scene.make_data().qpos[None], len(hq), axis=0)
            q[:, scene.qpos_index] = hq
            label = (r["text"], f"Pene_max {r['pene_max']:.2f}, {r['distance_m']:.2f} m from the goal" if suite == "locomotion"
                     else f"{r['error_m']:.2f} m from the target where the reach ended")
        with TrajectoryRenderer(scene.model, 480, 360, camera=FollowCamera(), track_body="humanoid/pelvis",
                                max_geom=40000, bounds=scene.index.bounds) as ren:
            img = ren.frame(q[min(r["key_frame"], len(q) - 1)], snap=True)
        lines = [f"{T.scene_key(r['scene'])}: {label[0]}"[:80]] + [label[1].split(" (rule")[0][i: i + 80] for i in (0, 80)]
        tiles.append(caption_lines(img, lines))
    while len(tiles) % 3:
        tiles.append(np.full_like(tiles[0], 255))
    sheet = np.concatenate([np.concatenate(tiles[i: i + 3], axis=1) for i in range(0, len(tiles), 3)], axis=0)
    return write_png(sheet, out / f"worst_{suite}.png")
