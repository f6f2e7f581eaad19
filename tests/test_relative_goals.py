"""The "relative" goal: hand goal from the knuckles, the facing goal, goal dropout; warm starts and
balanced draws for fine-tuning (issue 12's retraining levers)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from hsi_sim import skeleton as sk
from hsi_sim.corpus.format import Segment
from hsi_sim.corpus.windows import facing_goal, facing_goals, facing_yaw
from hsi_sim.errors import UserError
from hsi_sim.model.checkpoint import save_network, warm_start
from hsi_sim.model.config import PRESETS
from hsi_sim.model.denoiser import MotionDenoiser
from hsi_sim.model.generator import MotionGenerator
from hsi_sim.model.goal_encoder import GoalEncoder
from hsi_sim.rollout.engine import RolloutEngine
from hsi_sim.train.window_cache import WindowBatches, balanced_weights
from test_train import STATS, _synthetic, corpus_dir  # noqa: F401  (corpus_dir: a fixture)

TINY = PRESETS["tiny"]["generator"]
RELATIVE = replace(TINY, goal_features="relative", goal_dropout=0.1)


def _standing(yaw: float) -> np.ndarray:
    """A T-ish standing pose (28, 3) whose heading is ``yaw`` (rad), pelvis at (1, 2)."""
    rng = np.random.default_rng(0)
    pose = rng.normal(0, 0.05, (28, 3))
    pose[sk.LEFT_HIP] = [0.0, 0.1, 0.9]
    pose[sk.RIGHT_HIP] = [0.0, -0.1, 0.9]
    pose[sk.PELVIS] = [0.0, 0.0, 0.9]
    pose[sk.INDEX["head"]] = [0.6, 0.0, 1.0]  # lying-like: the head ahead along +x
    return sk.from_frame(pose[None, None], np.array([[1.0, 2.0, 0.0]]), np.array([yaw]))[0, 0]


def _conditions(b: int) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    return {"text": torch.randn(b, 384, generator=g), "progress": torch.arange(b) * 7,
            "voxels": (torch.rand(b, 64, 32, 32, generator=g) < 0.1).float(), "stage": torch.arange(b) % 5,
            "hand_goal": torch.randn(b, 3, generator=g), "has_hand_goal": torch.ones(b, dtype=torch.bool),
            "pelvis_goal": torch.randn(b, 2, generator=g), "has_pelvis_goal": torch.ones(b, dtype=torch.bool),
            "need_scene": torch.ones(b, dtype=torch.bool), "hands_now": torch.randn(b, 2, 3, generator=g),
            "facing_goal": torch.randn(b, 2, generator=g), "has_facing_goal": torch.ones(b, dtype=torch.bool)}


def test_facing_goal_is_the_key_frame_facing_in_the_window_frame():
    seated, lying = _standing(0.7), _standing(-2.0)
    assert facing_yaw(seated, "heading") == pytest.approx(0.7)
    assert facing_yaw(lying, "body") == pytest.approx(-2.0)
    joints = np.stack([_standing(0.0)] * 10 + [seated] * 10 + [lying] * 10)
    corpus = SimpleNamespace(sequences=[SimpleNamespace(joints=joints)], segments=[
        Segment(0, 0, 20, "scene_interaction", "sit_down", ["sit on the chair"], key_frame=15),
        Segment(0, 20, 30, "scene_interaction", "lie_down", ["lie on the bed"], key_frame=25),
        Segment(0, 0, 10, "locomotion", "walk", ["walk"], key_frame=5, pelvis_goal=[0.0, 0.0]),
        Segment(0, 5, 20, "locomotion", "turn", ["turn on the spot"], key_frame=19)])
    np.testing.assert_allclose(facing_goal(corpus, corpus.segments[0], 0.2), [np.cos(0.5), np.sin(0.5)], atol=1e-9)
    np.testing.assert_allclose(facing_goal(corpus, corpus.segments[1], 0.0), [np.cos(-2.0), np.sin(-2.0)], atol=1e-9)
    assert facing_goal(corpus, corpus.segments[2], 0.0) is None
    # a turn on the spot: the heading it ends in (its key frame, the last), as the rollout's turns are given the way
    np.testing.assert_allclose(facing_goal(corpus, corpus.segments[3], 0.0), [np.cos(0.7), np.sin(0.7)], atol=1e-9)
    # windows: (sequence, start, segment); the window frame's yaw is the heading at its start frame
    goals, has = facing_goals(corpus, np.array([[0, 0, 0], [0, 12, 0], [0, 0, 2]]))
    assert has.tolist() == [True, True, False]
    np.testing.assert_allclose(goals[0], [np.cos(0.7), np.sin(0.7)], atol=1e-6)
    np.testing.assert_allclose(goals[1], [1.0, 0.0], atol=1e-6)  # the window starts seated already
    assert not goals[2].any()


def test_mirrored_batches_mirror_the_knuckles_and_the_facing():
    data = _synthetic(n=16)
    rng = np.random.default_rng(3)
    angle = rng.uniform(-np.pi, np.pi, 16)
    data["facing_goal"] = np.stack([np.cos(angle), np.sin(angle)], 1).astype(np.float32)
    data["has_facing_goal"] = rng.random(16) < 0.5
    plain, mirrored = WindowBatches(data, STATS, mirror=False), WindowBatches(data, STATS, mirror=True)
    rows = np.arange(16)
    a, b = plain.batch(rows, np.random.default_rng(9)), mirrored.batch(rows, np.random.default_rng(9))
    np.testing.assert_array_equal(a["hands_now"].numpy(), data["motion"][:, 1][:, list(sk.INDEX_FINGERS)])
    flip = ~torch.isclose(a["motion"], b["motion"]).all(dim=(1, 2))
    assert 0 < int(flip.sum()) < 16
    motion = b["motion"].reshape(16, 16, 28, 3) * torch.tensor(STATS["std"], dtype=torch.float32) \
        + torch.tensor(STATS["mean"], dtype=torch.float32)
    torch.testing.assert_close(b["hands_now"], motion[:, 1][:, list(sk.INDEX_FINGERS)])  # the mirrored body's own
    torch.testing.assert_close(b["facing_goal"][flip], a["facing_goal"][flip] * torch.tensor([1.0, -1.0]))
    assert torch.equal(b["has_facing_goal"], a["has_facing_goal"])


def test_relative_goal_encoder_sees_the_hand_offset_and_drop_removes_the_goal():
    torch.manual_seed(0)
    enc = GoalEncoder(16, "relative").eval()
    c = _conditions(5)
    args = [c[k] for k in ("stage", "hand_goal", "has_hand_goal", "pelvis_goal", "has_pelvis_goal", "hands_now",
                           "facing_goal", "has_facing_goal")]
    base = enc(*args)
    moved = list(args)
    moved[5] = args[5] + 0.3  # the hands moved, the goal did not: what is left to go changed
    assert not torch.allclose(enc(*moved), base)
    dropped = enc(*args, drop=torch.ones(5, dtype=torch.bool))
    none = enc(args[0], args[1], torch.zeros(5, dtype=torch.bool), args[3], torch.zeros(5, dtype=torch.bool),
               args[5], args[6], torch.zeros(5, dtype=torch.bool))
    torch.testing.assert_close(dropped, none)
    with pytest.raises(ValueError, match="hands_now"):
        enc(*args[:5])


def test_warm_start_widens_new_inputs_with_zeros(tmp_path):
    torch.manual_seed(1)
    old = MotionDenoiser(TINY).eval()
    save_network(tmp_path, "generator", old, TINY, STATS)
    new = MotionDenoiser(RELATIVE).eval()
    out = warm_start(new, tmp_path / "generator.safetensors")
    assert out["fresh"] == [] and len(out["widened"]) == 5 and all(n.startswith("goal.mlps") for n in out["widened"])
    c, x, t = _conditions(4), torch.randn(4, TINY.frames, 84), torch.tensor([1, 5, 10, 19])
    with torch.no_grad():
        torch.testing.assert_close(new(x, t, c), old(x, t, c))  # the new inputs start unused
    bigger = MotionDenoiser(replace(TINY, width=48, heads=2))
    with pytest.raises(UserError, match="not a warm start"):
        warm_start(bigger, tmp_path / "generator.safetensors")


def test_generator_takes_the_knuckles_from_the_history():
    torch.manual_seed(2)
    gen = MotionGenerator(MotionDenoiser(RELATIVE), STATS)
    torch.nn.init.normal_(gen.network.goal.mlps[1][0].weight, std=1.0)  # make the offset columns matter
    hist = np.zeros((1, 2, 28, 3), np.float32)
    c = {k: v[:1] for k, v in _conditions(1).items() if k != "hands_now"}
    c["stage"] = torch.tensor([1])
    a = gen.sample(hist, c, torch.Generator().manual_seed(0))
    b = gen.sample(hist, c, torch.Generator().manual_seed(0))
    np.testing.assert_array_equal(a, b)
    hist2 = hist.copy()
    hist2[0, -1, sk.INDEX_FINGERS[1]] += 0.5
    c2 = gen.sample(hist2, c, torch.Generator().manual_seed(0))
    assert np.abs(c2[0, 2:] - a[0, 2:]).max() > 1e-4
    guided = MotionGenerator(gen.network, STATS, goal_guidance=2.0).sample(hist, c, torch.Generator().manual_seed(0))
    assert np.abs(guided - a).max() > 1e-5


def test_goal_guidance_per_stage_kind():
    """goal_guidance_stages: the named stage kinds sample with their own scale, the others with
    goal_guidance; an explicit scale overrides both; unknown kinds and unguidable policies are refused."""
    torch.manual_seed(2)
    cfg = replace(RELATIVE, goal_dropout=0.1, goal_guidance_stages={"locomotion": 3.0})
    net = MotionDenoiser(cfg)
    gen = MotionGenerator(net, STATS)
    assert gen.goal_scale("locomotion") == 3.0 and gen.goal_scale("reach") == 1.0 and gen.goal_scale(None) == 1.0
    assert MotionGenerator(net, STATS, goal_guidance=2.0).goal_scale("locomotion") == 2.0
    torch.nn.init.normal_(net.goal.mlps[1][0].weight, std=1.0)
    hist = np.zeros((1, 2, 28, 3), np.float32)
    c = {k: v[:1] for k, v in _conditions(1).items() if k != "hands_now"}
    c["stage"] = torch.tensor([1])
    run = {kind: gen.sample(hist, c, torch.Generator().manual_seed(0), stage_kind=kind) for kind in ("locomotion", "reach")}
    plain = gen.sample(hist, c, torch.Generator().manual_seed(0))
    np.testing.assert_array_equal(run["reach"], plain)
    assert np.abs(run["locomotion"] - plain).max() > 1e-5
    # the guided and goal-free predictions share one batch: the same as two separate calls
    x, t = torch.randn(1, cfg.frames, 84), torch.tensor([7])
    tokens = net.eval().condition_tokens({**c, "hands_now": torch.zeros(1, 2, 3)})
    free = net.condition_tokens({**c, "hands_now": torch.zeros(1, 2, 3), "drop_goal": torch.ones(1, dtype=torch.bool)})
    with torch.no_grad():
        both = net(x.repeat(2, 1, 1), t.repeat(2), torch.cat([tokens, free])).split(1)
        torch.testing.assert_close(both[0], net(x, t, tokens), atol=1e-5, rtol=1e-5)
        torch.testing.assert_close(both[1], net(x, t, free), atol=1e-5, rtol=1e-5)
    with pytest.raises(UserError, match="unknown stage kind.*walking; known: locomotion"):
        replace(RELATIVE, goal_dropout=0.1, goal_guidance_stages={"walking": 2.0})
    with pytest.raises(UserError, match="goal_dropout > 0"):
        replace(RELATIVE, goal_dropout=0.0, goal_guidance_stages={"locomotion": 2.0})


def test_balanced_weights_and_weighted_rows():
    segment = np.array([0] * 90 + [1] * 10)
    types = ["walk", "sit_down"]
    assert balanced_weights(segment, types, 0.0) is None
    w = balanced_weights(segment, types, 1.0)
    assert w[:90].sum() == pytest.approx(0.5) and w[90:].sum() == pytest.approx(0.5)
    half = balanced_weights(segment, types, 0.5)
    assert 0.1 < half[90:].sum() < 0.5
    data = _synthetic(n=100)
    batches = WindowBatches(data, STATS)
    uniform = batches.rows(np.random.default_rng(0), 4000)
    batches.set_weights(w)
    rows = batches.rows(np.random.default_rng(0), 4000)
    assert rows.min() >= 0 and rows.max() < 100
    assert 0.45 < (rows >= 90).mean() < 0.55 and (uniform >= 90).mean() < 0.15
    np.testing.assert_array_equal(rows, batches.rows(np.random.default_rng(0), 4000))  # a function of the rng


def test_rollout_gives_the_anchor_facing_for_sit_and_lie_only():
    from hsi_sim.planner.stages import Stage

    anchor = SimpleNamespace(facing=1.2)
    engine = SimpleNamespace(_anchors={"sofa_0:sit_0": anchor})
    sit = Stage("scene_interaction", "sit_down", "sit on the sofa", pelvis_goal=[0, 0], anchor_site="sofa_0:sit_0")
    np.testing.assert_allclose(RolloutEngine._facing_input(engine, sit, 0.2), [np.cos(1.0), np.sin(1.0)])
    stand = Stage("scene_interaction", "stand_up", "stand up", anchor_site="sofa_0:sit_0")
    assert RolloutEngine._facing_input(engine, stand, 0.2) is None
    unknown = Stage("scene_interaction", "sit_down", "sit", pelvis_goal=[0, 0], anchor_site=None)
    assert RolloutEngine._facing_input(engine, unknown, 0.2) is None


def test_cli_init_names_a_folder_without_the_network(corpus_dir, tmp_path, capsys):
    from hsi_sim.cli.main import main

    code = main(["train", "generator", "--corpus", str(corpus_dir), "--eval-corpus", str(corpus_dir),
                 "--out", str(tmp_path / "p"), "--init", str(tmp_path / "nothing")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--init" in err[0] and "generator.safetensors" in err[0]


def test_contact_frames_and_the_contact_loss():
    from hsi_sim.corpus.windows import WindowSpec, contact_frames
    from hsi_sim.train.tasks import contact_error

    corpus = SimpleNamespace(segments=[
        Segment(0, 0, 80, "reach", "pick_up", ["pick up the cup"], key_frame=40, right_hand=40),
        Segment(0, 80, 120, "release", "put_down", ["put it down"], key_frame=100, left_hand=100),
        Segment(0, 120, 160, "locomotion", "walk", ["walk"])])
    spec = WindowSpec()
    index = np.array([[0, 10, 0], [0, 39, 0], [0, 0, 0], [0, 70, 1], [0, 120, 2]])
    frame, hand = contact_frames(corpus, index, spec)
    # (40 - 10) / 3 = 10; (40 - 39) / 3 -> 0, a history frame: none; 40 / 3 -> 13; (100 - 70) / 3 = 10
    assert frame.tolist() == [10, -1, 13, 10, -1] and hand[[0, 2, 3]].tolist() == [1, 1, 0]
    x0 = torch.zeros(3, 16, 84)
    pred = x0.clone()
    knuckle = sk.INDEX_FINGERS[1]
    pred.view(3, 16, 28, 3)[0, 10, knuckle] = 1.0  # window 0: its right knuckle off by 1 at the contact
    pred.view(3, 16, 28, 3)[2, 5, knuckle] = 9.0  # window 2 has no contact: not counted
    f, h = torch.tensor([10, 4, -1]), torch.tensor([1, 0, 0])
    # frames 9, 10, 11 of window 0 and 3, 4, 5 of window 1: one of the six terms is 1 (mean over xyz = 1)
    assert float(contact_error(pred, x0, f, h, 2)) == pytest.approx(1.0 / 6)
    assert float(contact_error(pred, x0, torch.full((3,), -1), h, 2)) == 0.0
    data = _synthetic(n=8)
    data["contact_frame"], data["contact_hand"] = np.full(8, 5), np.zeros(8, np.int64)
    a = WindowBatches(data, STATS, mirror=False).batch(np.arange(8), np.random.default_rng(1))
    b = WindowBatches(data, STATS, mirror=True).batch(np.arange(8), np.random.default_rng(1))
    flip = ~torch.isclose(a["motion"], b["motion"]).all(dim=(1, 2))
    assert 0 < int(flip.sum()) < 8
    assert (b["contact_hand"][flip] == 1).all() and (b["contact_hand"][~flip] == 0).all()
