"""`hsi-sim eval --suite all --trials 3`: real rollouts on the eval scenes, the tables written, a
rerun resumes (nothing run twice), and the per-suite pictures exist."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hsi_sim.cli.main import main
from hsi_sim.eval import harness, realism, tables
from hsi_sim.eval.runner import ROWS
from hsi_sim.eval.trials import EPISODE_KINDS


@pytest.fixture(scope="module")
def evaluated(tmp_path_factory):
    out = tmp_path_factory.mktemp("eval")
    assert main(["eval", "--suite", "all", "--trials", "3", "--workers", "2", "--out", str(out)]) == 0
    return out


def test_tables_written(evaluated):
    res = json.loads((evaluated / "results.json").read_text())
    assert not res["partial"] and res["wall_s"] > 0
    assert res["locomotion"]["runs"] == 3 * len(ROWS["locomotion"])
    assert res["reaching"]["runs"] == 3 * len(ROWS["reaching"])
    assert res["episodes"]["runs"] == 3 * len(EPISODE_KINDS) * len(ROWS["episodes"])
    for row in ROWS["locomotion"]:
        r = res["locomotion"][row]
        assert r["trials"] + sum(res["locomotion"]["skipped"].values()) == 3
        assert r["trials"] == 0 or 0.0 <= r["arrived"]["mean"] <= 1.0
    for row in ROWS["episodes"]:
        for kind in EPISODE_KINDS:
            e = res["episodes"][row][kind]
            assert e["trials"] == 0 or 0.0 <= e["success"]["mean"] <= 1.0
    md = (evaluated / "results.md").read_text()
    for title in ("Table 1: locomotion", "Table 2: reaching", "Table 3: interaction realism", "Episodes: strict success"):
        assert title in md
    assert "wall time" in md
    assert (evaluated / "worst_episodes.png").is_file() and (evaluated / "worst_locomotion.png").is_file()


def test_records_are_strict_and_resumable(evaluated, monkeypatch):
    recs = [json.loads(p.read_text()) for p in (evaluated / "records" / "episodes").glob("*.json")]
    for r in recs:
        if r.get("skipped") or r.get("failed_stage") == "plan":
            continue
        for s in r["stages"]:
            assert "engine_success" in s and s["reason"]  # the strict verdict beside the rollout's own
        assert r["success"] == all(s["success"] for s in r["stages"]) or r["failed_stage"] is not None
    ran = []
    monkeypatch.setattr(harness, "_run", lambda job: ran.append(job) or (_ for _ in ()).throw(AssertionError("rerun")))
    monkeypatch.setattr(realism, "evaluate", lambda *a, **k: {"rows": {}, "note": "skipped in the resume test"})
    assert main(["eval", "--suite", "locomotion", "reaching", "episodes", "--trials", "3", "--no-pictures",
                 "--out", str(evaluated)]) == 0
    assert ran == []


def test_stat_interval():
    s = tables.stat([1.0, 2.0, 3.0, None])
    assert s["n"] == 3 and s["mean"] == pytest.approx(2.0)
    assert s["ci95"] == pytest.approx(1.96 * 1.0 / np.sqrt(3))
    assert tables.stat([])["mean"] is None


def test_heavy_tailed_columns_carry_their_median():
    """One run that stays in a wall outweighs all others in Table 1's Pene_mean mean; Table 2's time used
    has runs that never come within 0.20 m (None): both tables give the median beside the mean."""
    from hsi_sim.eval import tables

    def loco(pene):
        return {"suite": "locomotion", "row": "ours", "pene_scene": 0.001, "pene_mean": pene, "pene_max": pene,
                "foot_sliding_cm": 0.1, "arrived": True}

    t = tables.locomotion([loco(x) for x in (0.05, 0.1, 0.2, 400.0)])
    assert t["ours"]["pene_mean"]["mean"] > 100 and t["ours"]["median_pene_mean"] == pytest.approx(0.15)

    def reach(time_s):
        return {"suite": "reaching", "row": "model_alone", "error_m": 0.05, "time_s": time_s, "success": True,
                "last_frame_error_m": 0.5, "closest_m": 0.03, "walked": True}

    r = tables.reaching([reach(x) for x in (1.0, 2.0, 30.0, None)])
    assert r["model_alone"]["median_time_s"] == pytest.approx(2.0) and r["model_alone"]["time_s"]["mean"] == pytest.approx(11.0)


def test_fid_and_r_precision_separate_what_differs():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(400, 8)), rng.normal(size=(400, 8))
    assert realism.fid(a, b) < 0.2 < realism.fid(a, b + 1.0)
    text = np.eye(8)[np.arange(64) % 8]
    group = np.arange(64) % 8
    assert realism.r_precision(text + 0.01, text, group)[0] == 1.0
    assert realism.r_precision(rng.normal(size=(64, 8)), text, group)[2] < 0.6


def test_r_precision_is_the_mean_over_random_pools():
    rng = np.random.default_rng(1)
    text, group = rng.normal(size=(60, 4)), np.arange(60) % 20
    motion = text + rng.normal(scale=1.0, size=text.shape)
    exact = realism.r_precision(motion, text, group)
    hits, draws = np.zeros(3), 400
    for _ in range(draws):  # the definition: one random pool of R_POOL - 1 other-group texts per motion
        for i in range(len(motion)):
            pool = np.r_[i, rng.choice(np.flatnonzero(group != group[i]), size=realism.R_POOL - 1, replace=False)]
            rank = int(np.argsort(np.linalg.norm(text[pool] - motion[i], axis=1), kind="stable").tolist().index(0))
            hits += rank < np.arange(1, 4)
    assert np.allclose(exact, hits / (draws * len(motion)), atol=0.01)
    assert 0.05 < exact[0] < exact[1] < exact[2] < 0.95


def test_clips_every_so_often_stay_inside_their_interaction_segment():
    from types import SimpleNamespace as NS

    from hsi_sim.corpus.windows import WindowSpec

    spec = WindowSpec()
    need = (spec.history + (spec.frames - spec.history) * realism.CLIP_WINDOWS - 1) * spec.step + 1  # 88 frames
    corpus = NS(sequences=[NS(frames=400)],
                segments=[NS(stage="locomotion", sequence=0, start=0, end=200), NS(stage="sit", sequence=0, start=200, end=400),
                          NS(stage="reach", sequence=0, start=300, end=350)])  # too short for a clip
    assert realism.clip_starts(corpus, spec) == [(0, 1, 200)]
    starts = realism.clip_starts(corpus, spec, every=30)
    assert [f for _, _, f in starts] == [200, 230, 260, 290] and all(f + need <= 400 for _, _, f in starts)


def test_paired_differences_name_a_winner_only_outside_the_noise():
    def row(fid, top3):
        return {"per_seed": {"fid": fid, "top3": top3}}

    # b's FID is 0.3 higher on every seed, whatever the seed's own level: a wins on FID.
    level = [0.2, 0.5, 0.3, 0.6, 0.25]
    c = realism.paired(row(level, [0.2] * 5), row([x + 0.3 for x in level], [0.19, 0.22, 0.18, 0.21, 0.2]))
    assert c["fid"]["better"] == "a" and c["fid"]["mean"] == pytest.approx(-0.3)
    assert c["top3"]["better"] is None  # differences of both signs
    c = realism.paired(row(level, [0.1] * 5), row(level, [0.2, 0.25, 0.2, 0.3, 0.2]))
    assert c["fid"]["better"] is None and c["top3"]["better"] == "b"
    text = tables.markdown({"policy": "p", "scenes": [], "trials": 1, "seeds": 1, "workers": 1, "wall_s": 1.0,
                            "interaction": {"note": "", "rows": {}, "pairs": [{"a": "x", "b": "y", **c}]}})
    assert "| x | y |" in text and "inside the noise" in text


def test_bad_counts_are_refused(tmp_path, capsys):
    assert main(["eval", "--trials", "0", "--out", str(tmp_path / "x")]) == 2
    assert "--trials 0" in capsys.readouterr().err
    assert main(["eval", "--reps", "1", "--out", str(tmp_path / "x")]) == 2
    assert "--reps 1" in capsys.readouterr().err
    assert main(["eval", "--compare", "ours", "nope", "--out", str(tmp_path / "x")]) == 2
    assert "no Table 3 row 'nope'" in capsys.readouterr().err
    assert main(["eval", "--clip-every", "0", "--out", str(tmp_path / "x")]) == 2
    assert "--clip-every 0" in capsys.readouterr().err


def test_a_crashed_run_is_a_failure_not_a_lost_table():
    crash = {"error": "RuntimeError: boom", "success": False, "badness": 1e9}
    loc = tables.locomotion([{**crash, "row": "ours"}])
    assert loc["ours"]["crashed"] == 1 and loc["ours"]["arrived"]["mean"] == 0.0
    rea = tables.reaching([{**crash, "row": "model_alone"}])
    assert rea["model_alone"]["success"]["mean"] == 0.0 and rea["model_alone"]["error_m"]["n"] == 0
    ep = tables.episodes([{**crash, "row": "ours", "kind": "sit"}])
    assert ep["ours"]["sit"]["success"]["mean"] == 0.0 and "crash: RuntimeError: boom" in ep["ours"]["sit"]["failures"]


def test_records_of_another_policy_are_not_reused(tmp_path):
    trial = {"suite": "locomotion", "id": "x", "scene": "bedroom_02", "seed": 0, "goal": [0, 0]}
    a = harness.fingerprint(trial, "ours", None)
    assert a == harness.fingerprint(dict(trial), "ours", None)
    assert a != harness.fingerprint({**trial, "seed": 1}, "ours", None)
    assert a != harness.fingerprint(trial, "no_guides", None)


def test_kinds_subset_draws_the_same_trials():
    from hsi_sim.cli import evaluate as cli_eval
    from hsi_sim.eval import trials as T
    from hsi_sim.eval.harness import draw

    assert cli_eval.EPISODE_KINDS == T.EPISODE_KINDS and cli_eval.SUITES == T.SUITES
    scenes = T.resolve_scenes(["eval"])
    full = draw(["episodes"], scenes, 2, 1, 0)
    some = draw(["episodes"], scenes, 2, 1, 0, kinds=["sit", "lie"])
    assert some == [t for t in full if t["kind"] in ("sit", "lie")] and {t["kind"] for t in some} == {"sit", "lie"}
