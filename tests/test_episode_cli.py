"""End to end: a tiny policy trained here, `hsi-sim rollout` and `hsi-sim run`, bad input, Ctrl-C."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from hsi_sim.cli.main import main
from hsi_sim.episode.record import load_episode
from hsi_sim.rollout.session import Instruction, run_episode
from hsi_sim.train.policy import train_policy
from test_windows import _corpus, _room_spec  # the synthetic corpus in the test room


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    import os
    root = tmp_path_factory.mktemp("e2e")
    xml = root / "room.xml"
    xml.write_text(_room_spec(False).to_xml())
    corpus = root / "corpus"
    _corpus(str(xml), False).save(corpus)
    old = os.environ.get("HSI_SIM_CACHE")
    os.environ["HSI_SIM_CACHE"] = str(root / "cache")
    try:
        for kind in ("generator", "scheduler"):
            train_policy(kind, corpus, corpus, root / "policy", preset="tiny", steps=10, workers=1, progress=False)
    finally:
        if old is None:
            os.environ.pop("HSI_SIM_CACHE")
        else:
            os.environ["HSI_SIM_CACHE"] = old
    return root / "policy"


def test_rollout_cli_end_to_end(policy, tmp_path, capsys):
    out = tmp_path / "ep"
    code = main(["rollout", "--scene", "living_room_01", "--instruction", "wave your right hand", "--policy",
                 str(policy), "--seed", "3", "--speed", "0.5", "--out", str(out)])
    captured = capsys.readouterr()
    text = captured.out
    assert "episode   living_room_01" in text and "checks" in text
    ep = load_episode(out)
    meta = ep.meta
    assert code == (0 if meta["success"] else 1), captured.err  # 1: ran but failed, the reason printed
    assert meta["success"] or "hsi-sim: the episode failed: stage" in captured.err
    assert meta["instructions"] == ["wave your right hand"] and meta["seed"] == 3 and meta["policy"] == str(policy)
    assert meta["speed_m"] == 0.5
    planned = meta["plans"][0]["stages"]
    assert planned[-1]["kind"] == "hand_held" and planned[-1]["motion_type"] == "wave_right_hand"
    assert len(meta["stages"]) >= 1 and "checks" in meta and meta["interrupted"] is False
    assert ep.frames == meta["timings"]["frames"] and ep.qpos.shape == (ep.frames, 91)
    assert meta["timings"]["frames_per_s"] > 0 and np.isfinite(ep.joints).all()
    from viewer.play import main as viewer_main
    assert viewer_main([str(out), "--check"]) == 0  # the episode plays in its scene
    assert f"{ep.frames} frames" in capsys.readouterr().out


def test_run_yaml_several_instructions(policy, tmp_path, capsys):
    spec = tmp_path / "episode.yaml"
    spec.write_text("scene: living_room_01\nseed: 0\nstart: [-0.02, 0.0, 0]\nsteps:\n  - wave your right hand\n"
                    "  - bow\n")
    out = tmp_path / "run"
    code = main(["run", str(spec), "--policy", str(policy), "--out", str(out), "--no-checks"])
    meta = json.loads((out / "episode.json").read_text())
    assert code == (0 if meta["success"] else 1)
    assert [p["instruction"] for p in meta["plans"]] in (["wave your right hand", "bow"], ["wave your right hand"])
    assert "checks" not in meta
    bad = tmp_path / "bad.yaml"
    bad.write_text("scene: living_room_01\nsteps: []\n")
    capsys.readouterr()
    assert main(["run", str(bad), "--policy", str(policy)]) == 2
    assert "non-empty `steps:`" in capsys.readouterr().err


def test_bad_input_is_one_line_and_exit_2(policy, tmp_path, capsys):
    base = ["rollout", "--scene", "living_room_01", "--policy", str(policy), "--out", str(tmp_path / "x")]
    assert main(base + ["--instruction", "sit on the piano"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "no object like 'piano' in living_room_01" in err
    assert main(base + ["--instruction", "wave", "--start", "0.0", "-1.9", "0"]) == 2  # inside the sofa
    assert "inside furniture" in capsys.readouterr().err
    assert main(base + ["--instruction", "wave", "--speed", "2.5"]) == 2
    assert "speed 2.5 m per window is outside 0.1-0.8" in capsys.readouterr().err
    missing = ["rollout", "--scene", "living_room_01", "--instruction", "wave", "--policy", str(tmp_path / "none"),
               "--out", str(tmp_path / "y")]
    assert main(missing) == 2 and "no trained policy" in capsys.readouterr().err
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["rollout", "--scene", "living_room_01", "--instruction", "wave", "--policy", str(policy),
                 "--out", str(blocker / "sub")]) == 2
    assert "cannot write to the output folder" in capsys.readouterr().err
    broken = tmp_path / "broken"
    shutil.copytree(policy, broken)
    (broken / "generator.safetensors").write_bytes(b"\x00" * 64)
    assert main(missing[:-4] + ["--policy", str(broken), "--out", str(tmp_path / "z")]) == 2
    assert "not a readable safetensors" in capsys.readouterr().err


def test_interrupted_rollout_saves_its_part(policy, tmp_path):
    def stop(result):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_episode("living_room_01", [Instruction("wave your right hand"), Instruction("bow")], tmp_path / "ep",
                    str(policy), seed=0, on_stage=stop, checks=False)
    ep = load_episode(tmp_path / "ep")
    assert ep.meta["interrupted"] is True and ep.meta["success"] is False
    assert ep.frames > 1 and len(ep.meta["stages"]) == 1 and len(ep.meta["plans"]) == 1


@pytest.mark.parametrize("path", sorted((Path(__file__).parents[1] / "examples").glob("*.yaml")), ids=lambda p: p.name)
def test_example_episodes_plan_from_a_free_start(path):
    """Every shipped example reads, starts on free floor and plans its first instruction."""
    from hsi_sim.cli.run import read_episode_file
    from hsi_sim.planner.planner import Planner
    from hsi_sim.planner.stages import CharacterState
    from hsi_sim.scene import load_scene

    spec = read_episode_file(path)
    scene = load_scene(spec["scene"])
    if spec["start"] is not None:
        x, y, heading = spec["start"]
        assert scene.walkable().is_walkable(np.array([[x, y]]))[0], f"{path.name}: start inside furniture"
        state = CharacterState(np.array([x, y], float), float(np.deg2rad(heading)))
    else:
        from hsi_sim.rollout.session import default_start
        x, y, heading = default_start(scene)
        state = CharacterState(np.array([x, y]), float(np.deg2rad(heading)))
    first = spec["steps"][0]
    assert Planner(scene).plan(first.text, state, first.goal).stages
