"""`hsi-sim inspect`: off-screen pyvista pictures of a scene and of a real short episode (PNG of the
asked size, not blank; the HTML page self-contained), the worst frame and moved objects, and the
one-line errors for bad input."""

from __future__ import annotations

import re
import subprocess
import sys

import imageio.v3 as iio
import numpy as np
import pytest

from hsi_sim.cli.main import main

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def episode(tmp_path_factory):
    """'pick up the cup' from 1.2 m away in living_room_01 (the cup is carried: a moved object)."""
    from hsi_sim.rollout.session import Instruction, run_episode

    out = tmp_path_factory.mktemp("inspect") / "cup"
    run_episode("living_room_01", [Instruction("pick up the cup")], out, start=(0.9, -0.1, 180.0), seed=0, steps=2,
                checks=False)
    return out


def _picture(path, size):
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE, f"{path} is not a PNG"
    image = iio.imread(path)
    w, h = size
    assert image.shape[:2] == (h, w), image.shape
    rgb = image[..., :3].reshape(-1, 3).astype(np.float64)
    assert rgb.std(axis=0).mean() > 20, "the picture is (nearly) blank"
    assert len(np.unique(rgb.astype(np.uint8), axis=0)) > 200, "too few colours for a drawn scene"
    return image


def test_scene_picture_with_a_path(tmp_path, capsys):
    out = tmp_path / "pics" / "room.png"  # the folder is made
    assert main(["inspect", "living_room_01", "--out", str(out), "--size", "640", "360",
                 "--path", "2.2", "1.2", "0", "-1.2"]) == 0
    image = _picture(out, (640, 360))
    printed = capsys.readouterr().out
    assert "shortest walkable path" in printed and "living_room_01" in printed
    # the walkable floor's green is in the picture
    green = (image[..., 1].astype(int) - image[..., 0] > 25) & (image[..., 1].astype(int) - image[..., 2] > 25)
    assert green.mean() > 0.02
    assert sorted(p.name for p in out.parent.iterdir()) == ["room.png"]  # no temporary file left


def test_episode_picture_worst_frame_and_html(episode, tmp_path):
    from hsi_sim.checks import metrics
    from hsi_sim.render.inspect import episode_inspection, write_picture

    out = tmp_path / "episode.png"
    assert main(["inspect", str(episode), "--out", str(out), "--size", "800", "400"]) == 0
    _picture(out, (800, 400))

    insp = episode_inspection(episode)
    assert "cup_0" in insp.tracks and np.ptp(insp.tracks["cup_0"][:, 2]) > 0.05  # carried: it moved up
    assert insp.skin.shape == (10475, 3) and insp.depth.shape == (10475,)
    with np.load(episode / "episode.npz") as z:
        frames = len(z["qpos"])
        pelvis = z["played_joints"][:, 0, :2]
    assert 0 <= insp.frame < frames
    np.testing.assert_allclose(insp.path, pelvis, atol=1e-5)
    # the worst frame is the one with the most skin depth, by the checks' own per-frame sum
    from hsi_sim.checks.surface import sample_surface
    from hsi_sim.export import played_motion, scene_qpos

    motion = played_motion(episode)
    scene, _ = scene_qpos(motion)
    sdf, _ = metrics.skin_distances(sample_surface(scene.humanoid), scene.humanoid, motion.qpos, scene.grid(),
                                    scene.index.bounds)
    per_frame = np.maximum(-sdf, 0).sum(axis=1)
    if per_frame.max() > 0:
        assert per_frame[insp.frame] == per_frame.max()
        assert np.isclose(np.maximum(insp.depth, 0).sum(), per_frame.max(), rtol=1e-4)
    assert any("worst frame" in line or "closest frame" in line for line in insp.caption)

    html = write_picture(insp, tmp_path / "episode.html")
    text = html.read_text(encoding="utf-8")
    assert len(text) > 200_000 and "OfflineLocalView.load" in text and "base64Str" in text
    assert not re.search(r"<script[^>]*\bsrc=", text), "the page must not load scripts from elsewhere"


def _one_line_error(capsys, *argv) -> str:
    code = main(list(argv))
    err = capsys.readouterr().err
    lines = [line for line in err.strip().splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1 and lines[0].startswith("hsi-sim: error: "), (code, err)
    return lines[0]


def test_bad_inputs_give_one_line_errors(episode, tmp_path, capsys):
    png = str(tmp_path / "x.png")
    assert "not found" in _one_line_error(capsys, "inspect", str(tmp_path / "missing" / "ep"), "--out", png)
    assert "unknown scene 'no_such_room'" in _one_line_error(capsys, "inspect", "no_such_room", "--out", png)
    assert ".png or .html" in _one_line_error(capsys, "inspect", "living_room_01", "--out", str(tmp_path / "x.jpg"))
    empty = tmp_path / "empty"
    empty.mkdir()
    assert "holds no episode" in _one_line_error(capsys, "inspect", str(empty), "--out", png)
    assert "--path is for a scene" in _one_line_error(capsys, "inspect", str(episode), "--out", png,
                                                      "--path", "0", "0", "1", "1")
    assert "not finite" in _one_line_error(capsys, "inspect", "living_room_01", "--out", png,
                                           "--path", "0", "0", "nan", "1")
    assert "--size" in _one_line_error(capsys, "inspect", "living_room_01", "--out", png, "--size", "10", "10")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty"]  # nothing written


def test_help():
    out = subprocess.run([sys.executable, "-m", "hsi_sim.cli.main", "inspect", "--help"], capture_output=True,
                         text=True)
    assert out.returncode == 0 and "usage: hsi-sim inspect" in out.stdout and "--path" in out.stdout
