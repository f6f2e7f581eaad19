"""Ctrl-C at every phase of an episode (setup, a stage, finish, saving, video), simulated by a
KeyboardInterrupt from a patched function: what is on disk afterwards, and what the CLI says."""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest

from hsi_sim.episode.record import load_episode
from hsi_sim.rollout import session
from hsi_sim.rollout.engine import RolloutEngine
from hsi_sim.rollout.session import Instruction, Interrupted, deferred_interrupt, run_episode
from reliability_helpers import SCENE, WALK, cli, default_policy, meta, no_partial_files


def _run(out, **kw):
    kw.setdefault("checks", False)
    return run_episode(SCENE, [Instruction(kw.pop("text", WALK))], out, str(default_policy()), **kw)


def _stop(*_a, **_k):
    raise KeyboardInterrupt


@pytest.fixture(scope="module")
def earlier(tmp_path_factory):
    """A finished episode folder (with a stand-in video) to be overwritten."""
    out = tmp_path_factory.mktemp("earlier") / "ep"
    _run(out)
    (out / "episode.mp4").write_bytes(b"an earlier run's video")
    return out


def _snapshot(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_setup_interrupt_writes_nothing(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(session, "load_policy", _stop)
    with pytest.raises(Interrupted) as e:
        _run(tmp_path / "new")
    assert e.value.phase == "setup" and e.value.saved is None and not (tmp_path / "new").exists()
    code, _, err = cli(capsys, "rollout", "--scene", SCENE, "--instruction", WALK, "--out", tmp_path / "cli")
    assert code == 130 and "interrupted during setup; nothing was written" in err and "saved" not in err
    assert not (tmp_path / "cli").exists()


def test_setup_interrupt_leaves_an_earlier_episode_alone(earlier, monkeypatch):
    before = _snapshot(earlier)
    monkeypatch.setattr(session, "load_scene", _stop)
    with pytest.raises(Interrupted):
        _run(earlier, overwrite=True)
    assert _snapshot(earlier) == before


def test_interrupt_between_stages_saves_the_stages_done(tmp_path, capsys, monkeypatch):
    out = tmp_path / "ep"
    with pytest.raises(Interrupted) as e:
        _run(out, text=f"{WALK} and bow", on_stage=_stop)  # walk, then bow: stopped after the walk
    assert e.value.phase == "generation" and e.value.saved == out
    m = meta(out)
    assert m["interrupted"] is True and m["interrupted_during"] == "generation" and m["success"] is False
    assert len(m["stages"]) == 1 and len(m["plans"][0]["stages"]) > 1
    ep = load_episode(out)
    assert ep.frames == m["stages"][0]["end_frame"] and np.isfinite(ep.qpos).all() and no_partial_files(out)


def test_interrupt_inside_a_stage_keeps_its_frames_marked(tmp_path, monkeypatch, capsys):
    real, calls = RolloutEngine._window, []

    def third_window(self, *a, **k):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(self, *a, **k)

    monkeypatch.setattr(RolloutEngine, "_window", third_window)
    out = tmp_path / "ep"
    code, _, err = cli(capsys, "rollout", "--scene", SCENE, "--instruction", WALK, "--no-checks", "--out", out)
    assert code == 130 and f"interrupted during generation; the partial episode is saved in {out}" in err
    m = meta(out)
    assert m["interrupted"] is True and m["stages"][0]["reason"] == "interrupted" and not m["stages"][0]["success"]
    assert load_episode(out).frames > 1


def test_interrupt_in_finish_still_saves_the_motion(earlier, monkeypatch, capsys):
    """Item 1: all stages generated, Ctrl-C in IK / checks: the episode is saved (without checks),
    marked, and an earlier run's files do not pass for this one's."""
    real, calls = session.finish, []

    def interrupted_once(*a, **k):
        calls.append(k.get("checks"))
        if len(calls) == 1:
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(session, "finish", interrupted_once)
    old = meta(earlier)
    with pytest.raises(Interrupted) as e:
        _run(earlier, checks=True, seed=5, overwrite=True)
    assert e.value.phase == "finish" and calls == [True, False]
    m = meta(earlier)
    assert m["interrupted"] is True and m["interrupted_during"] == "finish" and m["success"] is False
    assert m["seed"] == 5 != old["seed"] and "checks" not in m
    assert not (earlier / "episode.mp4").exists() and load_episode(earlier).frames == m["timings"]["frames"]
    assert no_partial_files(earlier)


def test_a_second_ctrl_c_while_saving_waits_for_the_save():
    before = signal.getsignal(signal.SIGINT)  # SIG_IGN under nohup, default_int_handler in a shell
    with deferred_interrupt() as came:
        os.kill(os.getpid(), signal.SIGINT)  # delivered now, held back by the block
        assert came == [True]
    assert signal.getsignal(signal.SIGINT) is before


def test_interrupt_during_video_marks_the_record(tmp_path, monkeypatch, capsys):
    """Item 3: the mp4 holds the frames rendered so far and episode.json says so."""
    import hsi_sim.render.video as video

    real, calls = video.caption, []

    def five_frames(img, text):
        calls.append(1)
        if len(calls) > 5:
            raise KeyboardInterrupt
        return real(img, text)

    monkeypatch.setattr(video, "caption", five_frames)
    out = tmp_path / "ep"
    code, _, err = cli(capsys, "rollout", "--scene", SCENE, "--instruction", WALK, "--no-checks", "--video",
                       "--out", out)
    assert code == 130 and "interrupted during video" in err
    m = meta(out)
    assert m["interrupted"] is True and m["interrupted_during"] == "video"
    assert m["video"] == {"file": "episode.mp4", "frames": 5, "complete": False}
    assert (out / "episode.mp4").stat().st_size > 0 and no_partial_files(out)


def test_interrupt_before_the_first_video_frame_leaves_no_video(tmp_path, monkeypatch, capsys):
    import hsi_sim.render.video as video

    monkeypatch.setattr(video, "caption", _stop)
    out = tmp_path / "ep"
    code, _, _ = cli(capsys, "rollout", "--scene", SCENE, "--instruction", WALK, "--no-checks", "--video", "--out", out)
    assert code == 130 and meta(out)["video"] == {"file": None, "frames": 0, "complete": False}
    assert not (out / "episode.mp4").exists() and no_partial_files(out)
