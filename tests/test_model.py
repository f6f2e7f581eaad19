"""Networks, schedule, samplers and checkpoints (issue 5)."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
import torch

from hsi_sim.diffusion.samplers import DDIMSampler, DDPMSampler, make_sampler
from hsi_sim.diffusion.schedule import NoiseSchedule
from hsi_sim.errors import UserError
from hsi_sim.model.checkpoint import load_network, save_network
from hsi_sim.model.config import PRESETS, GeneratorConfig, load_config
from hsi_sim.model.denoiser import MotionDenoiser
from hsi_sim.model.generator import MotionGenerator
from hsi_sim.model.stage_scheduler import StageScheduler

TINY = PRESETS["tiny"]["generator"]
STATS = {"mean": np.zeros((28, 3)), "std": np.ones((28, 3))}


def _cond(b: int, cfg: GeneratorConfig = TINY, seed: int = 0) -> dict:
    g = torch.Generator().manual_seed(seed)
    return {"text": torch.randn(b, cfg.text_dim, generator=g), "progress": torch.randint(0, 200, (b,), generator=g),
            "voxels": (torch.rand(b, 64, 32, 32, generator=g) < 0.2).float(),
            "stage": torch.arange(b) % 5, "hand_goal": torch.randn(b, 3, generator=g),
            "has_hand_goal": torch.arange(b) % 2 == 0, "pelvis_goal": torch.randn(b, 2, generator=g),
            "has_pelvis_goal": torch.arange(b) % 3 == 0, "need_scene": torch.ones(b, dtype=torch.bool)}


def test_schedule_has_zero_terminal_snr():
    for steps in (10, 100, 1000):
        s = NoiseSchedule(steps)
        ab = s.alpha_bar
        assert ab[0] == 1.0 and ab[-1] <= 1e-6 and float(s.snr(torch.tensor([steps]))) <= 1e-6
        assert torch.all(ab[1:] < ab[:-1])
        assert 0 < float(s.beta[1]) < 0.05 and float(s.beta[-1]) == pytest.approx(1.0)
    x0, noise = torch.ones(4, 3), torch.full((4, 3), 2.0)
    xt = NoiseSchedule(100).q_sample(x0, torch.full((4,), 100), noise)
    torch.testing.assert_close(xt, noise.float())  # x_T is pure noise


@pytest.mark.parametrize("sampler", ["ddpm", "ddim"])
def test_samplers_keep_history_exactly(sampler):
    torch.manual_seed(0)
    net = MotionDenoiser(TINY)
    gen = MotionGenerator(net, STATS, sampler=sampler, steps=5)
    hist = np.random.default_rng(0).normal(size=(3, TINY.history, 28, 3)).astype(np.float32)
    out = gen.sample(hist, _cond(3), torch.Generator().manual_seed(1))
    assert out.shape == (3, TINY.frames, 28, 3) and np.isfinite(out).all()
    assert np.array_equal(out[:, :TINY.history], hist)
    # guidance edits only the last steps and never the history
    calls = []
    gen2 = MotionGenerator(net, STATS, sampler=sampler, steps=5, guide_steps=2)
    def guide(x0, t):
        calls.append(int(t[0]))
        return x0 + 1.0
    out2 = gen2.sample(hist, _cond(3), torch.Generator().manual_seed(1), guide=guide)
    assert len(calls) == 2 and np.array_equal(out2[:, :TINY.history], hist)
    assert not np.allclose(out2[:, TINY.history:], out[:, TINY.history:])


def test_sampler_timesteps():
    s = NoiseSchedule(100)
    assert DDPMSampler(s).timesteps() == list(range(100, 0, -1))
    ts = DDIMSampler(s, 10).timesteps()
    assert len(ts) == 10 and ts[0] == 100 and ts[-1] >= 1 and ts == sorted(ts, reverse=True)
    with pytest.raises(ValueError):
        make_sampler("euler", s)


def test_ddim_recovers_x0_from_an_oracle():
    """With a denoiser that returns the true x0, both samplers end exactly at x0."""
    s = NoiseSchedule(50)
    x0 = torch.randn(2, 16, 84)
    for sampler in (DDPMSampler(s), DDIMSampler(s, 7)):
        out = sampler.sample(lambda x, t: x0, x0.shape, x0[:, :2], torch.Generator().manual_seed(0))
        torch.testing.assert_close(out, x0)


def test_denoiser_shapes_and_condition_switches():
    torch.manual_seed(0)
    b = 4
    for mode in ("dual", "single", "walkable"):
        net = MotionDenoiser(replace(TINY, scene_input=mode)).eval()
        tokens = net.condition_tokens(_cond(b))
        assert tokens.shape == (b, 3, TINY.width)
        out = net(torch.randn(b, TINY.frames, 84), torch.full((b,), 3), tokens)
        assert out.shape == (b, TINY.frames, 84)
    net = MotionDenoiser(TINY).eval()
    c = _cond(b)
    # need_scene False: the scene token is the learned null whatever the voxels
    off = {**c, "need_scene": torch.zeros(b, dtype=torch.bool)}
    t1 = net.condition_tokens(off)
    t2 = net.condition_tokens({**off, "voxels": 1 - off["voxels"]})
    torch.testing.assert_close(t1[:, 1], t2[:, 1])
    assert not torch.allclose(net.condition_tokens(c)[:, 1], t1[:, 1])
    # dropped text: the text token no longer depends on the sentence
    d = torch.ones(b, dtype=torch.bool)
    torch.testing.assert_close(net.condition_tokens({**c, "drop_text": d})[:, 0],
                               net.condition_tokens({**c, "text": -c["text"], "drop_text": d})[:, 0])
    # the progress ablation: progress changes the text token only when used
    later = {**c, "progress": c["progress"] + 50}
    assert not torch.allclose(net.condition_tokens(c)[:, 0], net.condition_tokens(later)[:, 0])
    ablated = MotionDenoiser(replace(TINY, use_progress=False)).eval()
    torch.testing.assert_close(ablated.condition_tokens(c)[:, 0], ablated.condition_tokens(later)[:, 0])
    # hand-held stages carry no goal: flags off means the goal values do not matter
    nog = {**c, "has_hand_goal": torch.zeros(b, dtype=torch.bool), "has_pelvis_goal": torch.zeros(b, dtype=torch.bool)}
    torch.testing.assert_close(net.condition_tokens(nog)[:, 2],
                               net.condition_tokens({**nog, "hand_goal": nog["hand_goal"] + 5})[:, 2])


def test_stage_scheduler_shape():
    net = StageScheduler(PRESETS["tiny"]["scheduler"]).eval()
    p = net.probability(torch.randn(5, 16, 84), torch.randn(5, 384), torch.arange(5))
    assert p.shape == (5,) and torch.all((p > 0) & (p < 1))


def test_checkpoint_round_trip_and_refusals(tmp_path):
    torch.manual_seed(0)
    net = MotionDenoiser(TINY).eval()
    save_network(tmp_path, "generator", net, TINY, STATS, {"step": 3})
    loaded, meta = load_network(tmp_path, "generator", MotionDenoiser)
    assert meta["config"] == TINY and meta["info"]["step"] == 3
    c, x, t = _cond(2), torch.randn(2, 16, 84), torch.full((2,), 7)
    with torch.no_grad():
        torch.testing.assert_close(loaded(x, t, loaded.condition_tokens(c)), net(x, t, net.condition_tokens(c)))
    weights = tmp_path / "generator.safetensors"
    good = weights.read_bytes()
    weights.write_bytes(good[: len(good) // 2])  # truncated
    with pytest.raises(UserError, match="not a readable safetensors"):
        load_network(tmp_path, "generator", MotionDenoiser)
    weights.write_bytes(b"\x00garbage" * 100)  # corrupt
    with pytest.raises(UserError, match="not a readable safetensors"):
        load_network(tmp_path, "generator", MotionDenoiser)
    weights.write_bytes(good)
    other = tmp_path / "other"
    save_network(other, "generator", MotionDenoiser(replace(TINY, width=48)), replace(TINY, width=48), STATS)
    (tmp_path / "generator.safetensors").write_bytes((other / "generator.safetensors").read_bytes())
    with pytest.raises(UserError, match="shape"):  # weights of another size than the config says
        load_network(tmp_path, "generator", MotionDenoiser)
    meta_path = tmp_path / "generator.json"
    meta_path.write_text(meta_path.read_text().replace('"format_version": 1', '"format_version": 99'))
    with pytest.raises(UserError, match="format"):
        load_network(tmp_path, "generator", MotionDenoiser)
    with pytest.raises(UserError, match="scheduler.json is missing"):
        load_network(tmp_path, "scheduler", StageScheduler)


def test_config_file_overrides_and_errors(tmp_path):
    f = tmp_path / "c.json"
    f.write_text('{"generator": {"layers": 2}, "train": {"steps": 7}}')
    cfg = load_config("default", f)
    assert cfg["generator"].layers == 2 and cfg["train"].steps == 7 and cfg["generator"].width == 256
    rel = load_config("release")["generator"]
    assert (rel.layers, rel.width, rel.sampler, rel.sampler_steps) == (8, 512, "ddpm", 100)
    f.write_text('{"generator": {"depth": 2}}')
    with pytest.raises(UserError, match="unknown GeneratorConfig field"):
        load_config("default", f)
    with pytest.raises(UserError, match="unknown preset"):
        load_config("huge")


def test_text_encoder_offline_with_networking_unavailable(tmp_path):
    """Loads and encodes in a fresh process whose sockets all fail (an empty embedding cache, so
    the weights are loaded)."""
    code = (
        "import socket\n"
        "def no(*a, **k): raise OSError('network disabled by the test')\n"
        "socket.socket.connect = no; socket.create_connection = no; socket.getaddrinfo = no\n"
        "from hsi_sim.model.text import text_encoder\n"
        "enc = text_encoder('minilm')\n"
        "e = enc.encode(['sit on the sofa', 'take a seat on the couch', 'pick up the cup', 'sit on the sofa'])\n"
        "import numpy as np\n"
        "assert e.shape == (4, 384), e.shape\n"
        "assert abs(float(np.linalg.norm(e[0])) - 1) < 1e-4\n"
        "assert np.array_equal(e[0], e[3])\n"
        "assert e[0] @ e[1] > e[0] @ e[2] + 0.2, (e[0] @ e[1], e[0] @ e[2])\n"
        "print('ok')\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                       env={**os.environ, "HSI_SIM_CACHE": str(tmp_path)})
    assert r.returncode == 0 and r.stdout.strip().endswith("ok"), r.stderr[-2000:]


def test_unknown_text_encoder():
    from hsi_sim.model.text import text_encoder
    with pytest.raises(UserError, match="no text encoder 'clip'"):
        text_encoder("clip")
    assert socket  # the module is used by the offline test's subprocess
