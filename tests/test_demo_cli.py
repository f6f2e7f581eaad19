"""`hsi-sim demo` (`make demo`) reports its episode like `rollout` / `run`: a Ctrl-C says what is
on disk, a failed episode exits 1 after its files are written, and a second run replaces the first."""

from __future__ import annotations

import pytest

from hsi_sim.rollout import session
from hsi_sim.rollout.engine import RolloutSettings
from reliability_helpers import SCENE, WALK, cli, default_policy, meta, no_partial_files

DEMO = ("report.json", "demo.bvh", "demo.glb", "demo.mp4", "demo.png")


def _stop(*_a, **_k):
    raise KeyboardInterrupt


@pytest.fixture
def episode_file(tmp_path):
    path = tmp_path / "demo.yaml"
    path.write_text(f"scene: {SCENE}\nsteps:\n  - {WALK}\n")
    return path


def _demo(capsys, episode_file, out):
    return cli(capsys, "demo", "--episode", episode_file, "--policy", default_policy(), "--width", "64",
               "--height", "48", "--out", out)


def test_a_ctrl_c_during_setup_says_nothing_was_written(tmp_path, episode_file, monkeypatch, capsys):
    earlier = tmp_path / "earlier"
    earlier.mkdir()
    for name in DEMO:
        (earlier / name).write_bytes(b"an earlier demo's file")
    monkeypatch.setattr(session, "load_scene", _stop)
    for out in (tmp_path / "new", earlier):
        code, stdout, err = _demo(capsys, episode_file, out)
        assert code == 130 and "interrupted during setup; nothing was written" in err, err
        assert "saved" not in err and "saved" not in stdout
    assert not (tmp_path / "new").exists()
    assert sorted(p.name for p in earlier.iterdir()) == sorted(DEMO)  # an earlier demo is left alone


def test_a_failed_demo_writes_its_files_exits_1_and_runs_again(tmp_path, episode_file, monkeypatch, capsys):
    monkeypatch.setattr(session, "RolloutSettings", lambda seed: RolloutSettings(seed=seed, max_windows=1))
    out = tmp_path / "demo"
    code, stdout, err = _demo(capsys, episode_file, out)
    assert code == 1 and f"hsi-sim: the episode failed: stage 1 locomotion {WALK!r}" in err, err
    assert meta(out)["success"] is False and all((out / name).stat().st_size > 0 for name in DEMO)
    assert f"video     {out / 'demo.mp4'}" in stdout and no_partial_files(out)

    # run again (make demo twice): the record is replaced; a Ctrl-C in the video leaves no earlier picture
    monkeypatch.setattr(session, "render_episode", _stop)
    code, _, err = _demo(capsys, episode_file, out)
    assert code == 130 and f"interrupted during demo files; the partial episode is saved in {out}" in err, err
    assert "written before the interrupt: report.json, demo.bvh, demo.glb" in err
    m = meta(out)
    assert m["interrupted"] is True and m["interrupted_during"] == "demo files"
    assert m["demo"] == {"files": ["report.json", "demo.bvh", "demo.glb"], "complete": False}
    assert not (out / "demo.png").exists() and not (out / "demo.mp4").exists() and no_partial_files(out)
