import json
import os
import subprocess
import sys

import numpy as np
import pytest

from hsi_sim.cli.main import main
from hsi_sim.paths import mocap_root


def run_cli(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def assert_one_line_error(code, err, *words):
    assert code == 2
    lines = [line for line in err.strip().splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("hsi-sim: error: "), err
    assert "Traceback" not in err
    for w in words:
        assert w in lines[0], (w, lines[0])


def test_help_of_every_subcommand():
    for cmd in ("info", "bench", "demo", "compose", "retarget", "navigate", "check", "scenes", "corpus", "train",
                "policy", "preview", "rollout", "run"):
        out = subprocess.run([sys.executable, "-m", "hsi_sim.cli.main", cmd, "--help"], capture_output=True, text=True)
        assert out.returncode == 0 and "usage: hsi-sim " + cmd in out.stdout


def test_info_json(capsys):
    code, out, _ = run_cli(capsys, "info", "--json")
    info = json.loads(out)
    assert code == 0 and info["mujoco"].startswith(("4.", "5.")) and "gl_backends" in info


def test_bench_json_lines(capsys):
    code, out, _ = run_cli(capsys, "bench", "--only", "render_fps", "--json")
    rows = [json.loads(line) for line in out.strip().splitlines()]
    assert code == 0 and [r["name"] for r in rows] == ["render_fps"]
    assert set(rows[0]) >= {"name", "value", "unit", "better"} and rows[0]["value"] > 0


def test_bench_unknown_name(capsys):
    code, _, err = run_cli(capsys, "bench", "--only", "warp_speed")
    assert_one_line_error(code, err, "warp_speed", "ik_frames_per_s")


def test_retarget_npy_round_trip(tmp_path, capsys, humanoid, fk_motion):
    _, joints = fk_motion
    np.save(tmp_path / "j.npy", joints[:60])
    code, out, _ = run_cli(capsys, "retarget", str(tmp_path / "j.npy"), "--out", str(tmp_path / "fit.npz"))
    assert code == 0 and json.loads(out)["mean_error_mm"] < 1.0
    data = np.load(tmp_path / "fit.npz")
    assert data["qpos"].shape == (60, humanoid.nq) and data["error"].shape == (60, 28)


def test_retarget_video(tmp_path, capsys, fk_motion):
    _, joints = fk_motion
    np.save(tmp_path / "j.npy", joints[:20])
    code, out, _ = run_cli(capsys, "retarget", str(tmp_path / "j.npy"), "--out", str(tmp_path / "fit.npz"), "--video")
    video = tmp_path / "fit.mp4"
    assert code == 0 and json.loads(out)["video"] == str(video) and video.stat().st_size > 1000


@pytest.mark.parametrize("content, words", [
    (np.zeros((10, 27, 3)), ["shape", "(..., 28, 3)"]),
    (np.full((4, 28, 3), np.nan), ["NaN"]),
    (np.full((4, 28, 3), np.inf), ["infinite"]),
])
def test_retarget_bad_arrays(tmp_path, capsys, content, words):
    np.save(tmp_path / "bad.npy", content)
    code, _, err = run_cli(capsys, "retarget", str(tmp_path / "bad.npy"), "--out", str(tmp_path / "o.npz"))
    assert_one_line_error(code, err, *words)
    assert not (tmp_path / "o.npz").exists()


def test_retarget_missing_file_and_bad_bvh(tmp_path, capsys):
    code, _, err = run_cli(capsys, "retarget", str(tmp_path / "nope.npy"), "--out", str(tmp_path / "o.npz"))
    assert_one_line_error(code, err, "not found")
    (tmp_path / "broken.bvh").write_text("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n}\n")
    code, _, err = run_cli(capsys, "retarget", str(tmp_path / "broken.bvh"), "--out", str(tmp_path / "o.npz"))
    assert_one_line_error(code, err, "broken.bvh")


def test_unwritable_output(tmp_path, capsys, fk_motion):
    np.save(tmp_path / "j.npy", fk_motion[1][:5])
    code, _, err = run_cli(capsys, "retarget", str(tmp_path / "j.npy"), "--out", str(tmp_path / "no" / "dir" / "o.npz"))
    assert_one_line_error(code, err, "not writable")
    blocker = tmp_path / "file"
    blocker.write_text("x")
    code, _, err = run_cli(capsys, "compose", "--out", str(blocker / "sub"), "--seconds", "0.2")
    assert_one_line_error(code, err, "cannot write", "--out")


def test_no_opengl_backend_is_one_line(monkeypatch, tmp_path, capsys):
    import mujoco

    def broken(*a, **k):
        raise RuntimeError("Cannot initialize a EGL device display")

    monkeypatch.setattr(mujoco, "Renderer", broken)
    code, _, err = run_cli(capsys, "bench", "--only", "render_fps")
    assert_one_line_error(code, err, "OpenGL", "libegl1", "MUJOCO_GL")


def test_compose_without_motion_data(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("HSI_SIM_MOCAP", str(tmp_path / "missing"))
    code, _, err = run_cli(capsys, "compose", "--out", str(tmp_path / "d"))
    assert_one_line_error(code, err, "HSI_SIM_MOCAP")


@pytest.mark.skipif(mocap_root() is None, reason="motion data not found (HSI_SIM_MOCAP)")
def test_compose_writes_video_pictures_and_report(tmp_path):
    out = subprocess.run([sys.executable, "-m", "hsi_sim.cli.main", "compose", "--out", str(tmp_path), "--seconds", "5",
                          "--width", "160", "--height", "120"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    import imageio.v3 as iio

    frames = np.load(tmp_path / "trajectory.npz")["qpos"].shape[0]
    assert frames >= 5 * 30 and iio.imread(tmp_path / "demo.mp4").shape[0] == frames
    assert iio.imread(tmp_path / "demo.png").shape[2] == 3 and iio.imread(tmp_path / "voxels.png").shape == (120, 160, 3)
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["points"] == 10475 and "penetration" in report and report["frames"] == frames
    assert "demo.mp4" in out.stdout and "report.json" in out.stdout


def test_viewer_loads_a_retargeted_file(tmp_path, capsys, fk_motion):
    from viewer.play import main as viewer_main

    np.save(tmp_path / "j.npy", fk_motion[1][:20])
    assert main(["retarget", str(tmp_path / "j.npy"), "--out", str(tmp_path / "fit.npz")]) == 0
    capsys.readouterr()
    assert viewer_main([str(tmp_path / "fit.npz"), "--check"]) == 0
    assert "20 frames" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="not found"):
        viewer_main([str(tmp_path / "none.npz"), "--check"])


def test_corpus_build_refuses_a_seat_approach_without_a_sit_focus(capsys, tmp_path):
    code, _, err = run_cli(capsys, "corpus", "build", "--out", str(tmp_path / "c"), "--seat-approach", "120")
    assert_one_line_error(code, err, "--seat-approach", "--focus sit_down")
    code, _, err = run_cli(capsys, "corpus", "build", "--out", str(tmp_path / "c"), "--focus", "sit_down",
                           "--seat-approach", "10")
    assert_one_line_error(code, err, "--seat-approach 10", "30-180 degrees")
    code, _, err = run_cli(capsys, "corpus", "build", "--out", str(tmp_path / "c"), "--seat-turn", "0.5")
    assert_one_line_error(code, err, "--seat-turn", "--focus sit_down")
    assert not (tmp_path / "c").exists()  # refused before anything was written


def test_policy_route_and_show(capsys, tmp_path):
    """`hsi-sim policy route` copies a generator in for one stage kind and rewrites the model card;
    `show --json` lists which generator samples each kind; a bad kind or a missing source is one line."""
    import shutil

    from hsi_sim.paths import policies_dir

    own = tmp_path / "own"
    own.mkdir()
    for name in ("generator.json", "generator.safetensors", "start_pose.json"):
        shutil.copy(policies_dir() / "default" / name, own / name)
    code, _, err = run_cli(capsys, "policy", "route", str(own), "--stage", "walking", "--generator", "default")
    assert_one_line_error(code, err, "'walking' is not a stage kind")
    code, _, err = run_cli(capsys, "policy", "route", str(own), "--stage", "locomotion")
    assert_one_line_error(code, err, "--generator")
    code, _, err = run_cli(capsys, "policy", "route", str(own), "--stage", "locomotion",
                           "--generator", str(tmp_path / "x"))
    assert_one_line_error(code, err, "no trained policy")
    assert not (own / "policy.json").exists()
    code, out, _ = run_cli(capsys, "policy", "route", str(own), "--stage", "locomotion", "--generator", "default")
    assert code == 0 and "stages/locomotion" in out
    assert "generator for locomotion windows" in (own / "README.md").read_text()
    code, out, _ = run_cli(capsys, "policy", "show", str(own), "--json")
    table = json.loads(out)["stage_generators"]
    assert table["locomotion"] == str(own / "stages" / "locomotion") and table["reach"] == str(own)
    code, out, _ = run_cli(capsys, "policy", "route", str(own), "--stage", "locomotion", "--generator", "own")
    assert code == 0 and not (own / "stages" / "locomotion").exists()
    assert "generator for locomotion" not in (own / "README.md").read_text()
