"""Training: the window cache and its batches, overfitting, exact resume, the scheduler, the CLI."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
import torch

from hsi_sim import skeleton as sk
from hsi_sim.cli.main import main
from hsi_sim.corpus.windows import CorpusWindows, compute_stats, mirror_item, normalize, swap_sides
from hsi_sim.model.checkpoint import load_network
from hsi_sim.model.config import PRESETS, TrainConfig
from hsi_sim.model.stage_scheduler import StageScheduler
from hsi_sim.train.loop import learning_rate, train
from hsi_sim.train.tasks import GeneratorTask, SchedulerTask, scheduler_metrics
from hsi_sim.train.window_cache import WindowBatches, window_cache
from test_windows import _corpus, _room_spec  # the synthetic corpus in the test room

TINY_G, TINY_S = PRESETS["tiny"]["generator"], PRESETS["tiny"]["scheduler"]


@pytest.fixture(scope="module")
def corpus_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("train")
    xml = root / "room.xml"
    xml.write_text(_room_spec(False).to_xml())
    folder = root / "corpus"
    _corpus(str(xml), False).save(folder)
    return folder


@pytest.fixture(scope="module")
def cache(corpus_dir, tmp_path_factory):
    import os
    os.environ["HSI_SIM_CACHE"] = str(tmp_path_factory.mktemp("cache"))
    try:
        return window_cache(corpus_dir, stride=1, workers=1, progress=False)
    finally:
        del os.environ["HSI_SIM_CACHE"]


def test_cache_matches_the_dataset(corpus_dir, cache):
    ds = CorpusWindows(corpus_dir, normalize=False)
    assert len(cache["motion"]) == len(ds)
    for i in (0, len(ds) // 2, len(ds) - 1):
        item = ds[i]
        np.testing.assert_array_equal(cache["motion"][i], item["motion"].numpy())
        vox = np.unpackbits(cache["voxels"][i]).reshape(64, 32, 32)
        np.testing.assert_array_equal(vox, item["voxels"].numpy().astype(np.uint8))
        assert cache["stage_end"][i] == item["stage_end"].item() and cache["progress"][i] == item["progress"].item()
        seg = ds.corpus.segments[cache["segment"][i]]
        lo, hi = cache["text_offsets"][cache["segment"][i]: cache["segment"][i] + 2]
        assert [cache["texts"][t] for t in cache["text_ids"][lo:hi]] == seg.texts
    for t, s in enumerate(cache["text_swapped"]):
        assert cache["texts"][s] == swap_sides(cache["texts"][t])
    assert cache["embeddings"].shape == (len(cache["texts"]), 384)


def test_mirrored_batches_equal_mirror_item(corpus_dir, cache):
    stats = compute_stats(CorpusWindows(corpus_dir, normalize=False).corpus)
    plain = WindowBatches(cache, stats, mirror=False)
    mirrored = WindowBatches(cache, stats, mirror=True)
    rows = np.arange(len(plain))
    a = plain.batch(rows, np.random.default_rng(5))
    b = mirrored.batch(rows, np.random.default_rng(5))
    flip = ~torch.isclose(a["motion"], b["motion"]).all(dim=(1, 2))
    assert 0 < int(flip.sum()) < len(rows)
    w = a["motion"].shape[1]
    ref = mirror_item({"motion": a["motion"].reshape(-1, w, 28, 3), "voxels": a["voxels"], "hand_goal": a["hand_goal"],
                       "pelvis_goal": a["pelvis_goal"], "text": [cache["texts"][t] for t in a["text_id"]],
                       "mirrored": torch.zeros(len(rows), dtype=torch.bool)})
    f = flip.numpy()
    torch.testing.assert_close(b["motion"][flip].reshape(-1, w, 28, 3), ref["motion"][flip])
    assert torch.equal(b["voxels"][flip], ref["voxels"][flip])
    torch.testing.assert_close(b["hand_goal"][flip], ref["hand_goal"][flip])
    assert [cache["texts"][t] for t in b["text_id"][flip]] == [t for t, k in zip(ref["text"], f) if k]
    # normalization is the corpus statistics'
    raw = torch.from_numpy(cache["motion"][rows[~f][:3]])
    torch.testing.assert_close(a["motion"][~flip][:3].reshape(-1, w, 28, 3), normalize(raw, stats))


def _synthetic(n: int = 8, seed: int = 0) -> dict:
    """n distinct windows with distinct texts, for overfitting."""
    rng = np.random.default_rng(seed)
    base = np.cumsum(rng.normal(0, 0.02, (n, 16, 28, 3)), axis=1).astype(np.float32)
    return {"motion": base, "voxels": np.packbits(rng.random((n, 64 * 32 * 32)) < 0.1, axis=1),
            "progress": np.arange(n) * 10, "stage": np.arange(n) % 5, "hand_goal": rng.normal(size=(n, 3)).astype(np.float32),
            "has_hand_goal": np.ones(n, bool), "pelvis_goal": rng.normal(size=(n, 2)).astype(np.float32),
            "has_pelvis_goal": np.ones(n, bool), "stage_end": (np.arange(n) >= n // 2).astype(np.float32),
            "need_scene": np.ones(n, bool), "segment": np.arange(n), "text_offsets": np.arange(n + 1),
            "text_ids": np.arange(n), "text_swapped": np.arange(n),
            "embeddings": rng.normal(size=(n, 384)).astype(np.float32), "texts": [f"t{i}" for i in range(n)]}


STATS = {"mean": np.zeros((28, 3)), "std": np.full((28, 3), 0.05)}


def test_tiny_generator_overfits(tmp_path):
    data = _synthetic()
    batches = WindowBatches(data, STATS)
    cfg = replace(TINY_G, width=64, ff=128, text_dropout=0.0)
    task = GeneratorTask(cfg, velocity_loss=0.0)
    tcfg = TrainConfig(batch=8, lr=2e-3, warmup=10, steps=400, checkpoint_every=400, weight_decay=0.0, ema=0.0)
    torch.manual_seed(0)
    first = float(task.validate(task.build(), batches, STATS)["val_loss"])
    result = train(task, batches, batches, STATS, tmp_path, tcfg, progress=False)
    assert result.finished and result.step == 400
    assert result.validation["val_loss"] < first / 10, (first, result.validation)


def test_bone_error_measures_stretched_bones_in_cm2():
    """bone_error: zero for a rigidly moved skeleton, (2 cm)² = 4 when every bone of every generated
    frame is 2 cm longer; the history frames are not counted."""
    from hsi_sim.train.tasks import bone_error

    rng = np.random.default_rng(0)
    mean, std = torch.zeros(28, 3), torch.full((28, 3), 0.05)
    pose = torch.tensor(rng.normal(scale=0.3, size=(28, 3)), dtype=torch.float32)
    x0 = (pose[None, None].repeat(2, 16, 1, 1) / 0.05).reshape(2, 16, 84)
    moved = ((pose + torch.tensor([0.3, -0.2, 0.1]))[None, None].repeat(2, 16, 1, 1) / 0.05).reshape(2, 16, 84)
    assert float(bone_error(moved, x0, mean, std, 2)) < 1e-6
    grown = pose.clone()  # every bone 2 cm longer, rebuilt from the root (parents come first in PARENTS)
    for j in range(28):
        p = sk.PARENTS[j]
        if p >= 0:
            d = pose[j] - pose[p]
            grown[j] = grown[p] + d * (1 + 0.02 / d.norm())
    stretched = (grown[None, None].repeat(2, 16, 1, 1) / 0.05).reshape(2, 16, 84)
    stretched[:, :2] = x0[:, :2]  # history frames unchanged
    assert float(bone_error(stretched, x0, mean, std, 2)) == pytest.approx(4.0, rel=1e-3)
    task = GeneratorTask(TINY_G, bone_loss=0.1, stats=STATS)
    assert task.bone_loss == 0.1
    with pytest.raises(ValueError, match="statistics"):
        GeneratorTask(TINY_G, bone_loss=0.1)


def test_resume_continues_exactly(tmp_path):
    """A run interrupted (Ctrl-C) at step 6 and resumed ends with the weights of an uninterrupted run."""
    data = _synthetic(seed=1)
    batches = WindowBatches(data, STATS, mirror=True)
    task = GeneratorTask(TINY_G)
    cfg = TrainConfig(batch=4, warmup=2, steps=12, checkpoint_every=6)
    train(task, batches, batches, STATS, tmp_path / "a", cfg, progress=False)

    def interrupt(step, seconds, validation):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train(task, batches, batches, STATS, tmp_path / "b", cfg, progress=False, on_checkpoint=interrupt)
    assert json.loads((tmp_path / "b" / "resume" / "generator" / "state.json").read_text())["step"] == 6
    with pytest.raises(AssertionError):  # not the same yet
        _same(tmp_path / "a", tmp_path / "b")
    r = train(task, batches, batches, STATS, tmp_path / "b", cfg, resume=True, progress=False)
    assert r.step == 12 and r.finished
    _same(tmp_path / "a", tmp_path / "b")


def _same(a, b):
    from safetensors.torch import load_file
    x, y = load_file(str(a / "generator.safetensors")), load_file(str(b / "generator.safetensors"))
    for k in x:
        torch.testing.assert_close(x[k], y[k], rtol=0, atol=1e-6)


def test_scheduler_learns_a_progress_rule(tmp_path):
    """Label = 1 once progress passes 40: learnable from the progress embedding alone."""
    rng = np.random.default_rng(0)
    n = 64
    data = _synthetic(n)
    data["progress"] = rng.integers(0, 80, n)
    data["stage_end"] = (data["progress"] >= 40).astype(np.float32)
    data["embeddings"][:] = data["embeddings"][0]  # one text for all
    batches = WindowBatches(data, STATS)
    task = SchedulerTask(replace(TINY_S, width=64, ff=128), pos_weight=1.0)
    r = train(task, batches, batches, STATS, tmp_path, TrainConfig(batch=32, lr=3e-3, warmup=10, steps=300,
                                                                     checkpoint_every=300, ema=0.0), progress=False)
    assert r.validation["f1"] >= 0.9, r.validation
    net, meta = load_network(tmp_path, "scheduler", StageScheduler)
    assert meta["info"]["validation"]["f1"] == r.validation["f1"]


def test_scheduler_metrics():
    m = scheduler_metrics(np.array([0.9, 0.8, 0.2, 0.75, 0.1]), np.array([1, 0, 1, 1, 0]), 0.7)
    assert (m["precision"], m["recall"]) == pytest.approx((2 / 3, 2 / 3)) and m["f1"] == pytest.approx(2 / 3)


def test_learning_rate_schedule():
    cfg = TrainConfig(lr=1e-3, warmup=10, steps=110)
    assert learning_rate(0, cfg) == pytest.approx(1e-4) and learning_rate(9, cfg) == pytest.approx(1e-3)
    assert learning_rate(110, cfg) == pytest.approx(1e-4) and learning_rate(60, cfg) < learning_rate(20, cfg)


def test_cli_train_tiny_and_errors(corpus_dir, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("HSI_SIM_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "pol"
    args = ["train", "generator", "--corpus", str(corpus_dir), "--eval-corpus", str(corpus_dir), "--out", str(out),
            "--preset", "tiny", "--steps", "20", "--workers", "1"]
    assert main(args) == 0
    assert (out / "generator.safetensors").is_file() and "finished at step 20" in capsys.readouterr().out
    card = (out / "README.md").read_text()
    assert "CC BY-NC 4.0" in card and "val_loss" in card and "--steps 20" in card
    assert main(args[:-4] + ["--steps", "30", "--resume", "--workers", "1"]) == 0
    assert json.loads((out / "generator.json").read_text())["info"]["step"] == 30
    assert main(["train", "scheduler", "--corpus", str(corpus_dir), "--eval-corpus", str(corpus_dir), "--out",
                 str(out), "--preset", "tiny", "--steps", "10", "--workers", "1"]) == 0
    assert "## scheduler" in (out / "README.md").read_text()
    capsys.readouterr()
    assert main(["train", "generator", "--corpus", str(tmp_path / "nope"), "--out", str(out)]) == 2
    assert "not a corpus folder" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text('{"generator": {"layerz": 3}}')
    assert main(args[:-4] + ["--config", str(bad)]) == 2
    assert "unknown GeneratorConfig field(s) layerz" in capsys.readouterr().err
    _ = sk


def test_torchrun_two_processes(corpus_dir, tmp_path):
    """DistributedDataParallel on the CPU (gloo): two processes train one tiny policy."""
    import os
    import shutil
    import subprocess
    import sys
    torchrun = shutil.which("torchrun", path=os.path.dirname(sys.executable))
    assert torchrun is not None
    env = {**os.environ, "HSI_SIM_CACHE": str(tmp_path / "cache"), "OMP_NUM_THREADS": "1"}
    r = subprocess.run([torchrun, "--standalone", "--nproc_per_node", "2", "-m", "hsi_sim.cli.main", "train",
                        "generator", "--corpus", str(corpus_dir), "--eval-corpus", str(corpus_dir), "--out",
                        str(tmp_path / "pol"), "--preset", "tiny", "--steps", "4", "--workers", "1"],
                       capture_output=True, text=True, timeout=600, env=env)
    assert r.returncode == 0, [line for line in r.stderr.splitlines() if "hsi-sim" in line or "Error" in line][:5]
    assert json.loads((tmp_path / "pol" / "generator.json").read_text())["info"]["step"] == 4


def test_train_reads_a_lingo_release(tmp_path, monkeypatch):
    """The same command trains on the LINGO release format (the fixture of test_lingo)."""
    from test_lingo import write_fixture
    monkeypatch.setenv("HSI_SIM_CACHE", str(tmp_path / "cache"))
    write_fixture(tmp_path / "lingo")
    out = tmp_path / "pol"
    assert main(["train", "generator", "--corpus", str(tmp_path / "lingo"), "--eval-corpus", str(tmp_path / "lingo"),
                 "--out", str(out), "--preset", "tiny", "--steps", "5", "--workers", "1"]) == 0
    info = json.loads((out / "generator.json").read_text())["info"]
    assert info["step"] == 5 and info["train_windows"] > 0


def test_train_stages_keep_only_those_windows(corpus_dir, cache):
    """``TrainConfig.stages``: a generator trained (and validated) on the windows of some stage kinds
    or motion types only, to be routed to them; unknown names and corpora without such windows are
    refused in a line."""
    from hsi_sim.corpus.format import Corpus
    from hsi_sim.errors import UserError
    from hsi_sim.train.window_cache import only_stages

    corpus = Corpus.load(corpus_dir)
    kinds = [seg.stage for seg in corpus.segments]
    present = sorted(set(kinds))
    assert only_stages(cache, kinds, (), corpus_dir) is cache
    keep = (present[0],)
    sub = only_stages(cache, kinds, keep, corpus_dir)
    rows = np.flatnonzero(np.asarray(kinds)[cache["segment"]] == present[0])
    assert 0 < len(sub["motion"]) == len(rows) < len(cache["motion"])
    np.testing.assert_array_equal(sub["motion"], cache["motion"][rows])
    np.testing.assert_array_equal(sub["progress"], cache["progress"][rows])
    assert sub["embeddings"] is cache["embeddings"] and sub["texts"] is cache["texts"]  # tables stay whole
    missing = next(k for k in ("release", "reach", "scene_interaction", "hand_held", "locomotion") if k not in present)
    with pytest.raises(UserError, match="no window of the stage kind"):
        only_stages(cache, kinds, (missing,), corpus_dir)
    with pytest.raises(UserError, match="unknown stage kind"):
        TrainConfig(stages=("sitting",))
    assert TrainConfig(stages=["reach"]).stages == ("reach",)
    # a motion type: only its windows, not the rest of its stage kind's
    motions = [seg.motion_type for seg in corpus.segments]
    kind_of = dict(zip(motions, kinds))
    mt = next(m for m in sorted(set(motions)) if sum(kind_of[n] == kind_of[m] for n in set(motions)) > 1)
    sub = only_stages(cache, kinds, (mt,), corpus_dir, motions)
    rows = np.flatnonzero(np.asarray(motions)[cache["segment"]] == mt)
    assert 0 < len(sub["motion"]) == len(rows) < int((np.asarray(kinds)[cache["segment"]] == kind_of[mt]).sum())
    np.testing.assert_array_equal(sub["motion"], cache["motion"][rows])
    assert TrainConfig(stages=["lie_down", "get_up"]).stages == ("lie_down", "get_up")


def test_inside_stage_drops_the_windows_that_run_into_the_next_stage(corpus_dir, cache):
    """``TrainConfig.inside_stage``: of the marked segments only windows whose 46 source frames all lie
    inside the segment are kept (none shows the next stage under this one's text); the rest stay."""
    from hsi_sim.corpus.format import Corpus
    from hsi_sim.corpus.windows import WindowSpec
    from hsi_sim.errors import UserError
    from hsi_sim.train.window_cache import inside_stages

    corpus = Corpus.load(corpus_dir)
    span = WindowSpec().span
    ends = np.array([seg.end for seg in corpus.segments])
    kinds = np.array([seg.stage for seg in corpus.segments])
    over = cache["window_start"] + span > ends[cache["segment"]]
    kind = next(k for k in sorted(set(kinds)) if (over & (kinds[cache["segment"]] == k)).any()
                and (~over & (kinds[cache["segment"]] == k)).any())  # a stage with windows of both sorts
    marked = kinds == kind
    sub = inside_stages(cache, list(ends), list(marked), span)
    mine = marked[cache["segment"]]
    assert len(sub["motion"]) == int((~(mine & over)).sum())
    assert np.all(sub["window_start"][marked[sub["segment"]]] + span <= ends[sub["segment"][marked[sub["segment"]]]])
    assert int((~marked[sub["segment"]]).sum()) == int((~mine).sum())  # the unmarked ones all stay
    assert sub["embeddings"] is cache["embeddings"]
    assert inside_stages(cache, list(ends), [False] * len(ends), span) is cache
    with pytest.raises(UserError, match="unknown stage kind"):
        TrainConfig(inside_stage=("sitting",))
    assert TrainConfig(inside_stage=["sit_down"]).inside_stage == ("sit_down",)
