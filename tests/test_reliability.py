"""Issue 15's numbered defects, one test each (items 1-3, the interrupts, are in test_interrupts.py)."""

from __future__ import annotations

import json
import os
import stat

import numpy as np
import pytest

from hsi_sim.errors import UserError
from reliability_helpers import (SCENE, WALK, cli, copy_policy, default_policy, meta, no_partial_files, one_line_error,
                                 write_room)

ROLLOUT = ("rollout", "--scene", SCENE, "--instruction", WALK)


# -- 2: nothing is created before the inputs are checked ----------------------------------------
def test_bad_input_creates_no_output_folder(tmp_path, capsys):
    out = tmp_path / "never"
    code, _, err = cli(capsys, "rollout", "--scene", SCENE, "--instruction", "sit on the piano", "--out", out)
    assert code == 2 and "no object like 'piano'" in one_line_error(err) and not out.exists()


# -- 4: NaN and infinity refused up front, naming the value --------------------------------------
@pytest.mark.parametrize("flag, values, words", [
    ("--goal", ("-0.25", "-0.48", "nan"), "the goal (-0.25, -0.48, nan) is not finite"),
    ("--goal", ("nan", "0", "0"), "the goal (nan, 0, 0) is not finite"),
    ("--start", ("1", "1", "nan"), "the start (1, 1, nan) is not finite"),
    ("--start", ("inf", "0", "0"), "the start (inf, 0, 0) is not finite"),
    ("--goal", ("1e9", "0", "0"), "over 1000 m from the origin"),
])
def test_non_finite_numbers_refused_before_anything(tmp_path, capsys, flag, values, words):
    out = tmp_path / "x"
    code, _, err = cli(capsys, *ROLLOUT, flag, *values, "--out", out)
    assert code == 2 and words in one_line_error(err) and not out.exists()


def test_nan_weights_name_the_policy_file(tmp_path):
    from safetensors.torch import load_file, save_file

    from hsi_sim.rollout.policy import load_policy

    folder = copy_policy(tmp_path / "pol")
    tensors = load_file(str(folder / "generator.safetensors"))
    key = sorted(tensors)[0]
    tensors[key].view(-1)[0] = float("nan")
    save_file(tensors, str(folder / "generator.safetensors"))
    with pytest.raises(UserError, match=r"generator.safetensors: tensor .* NaN or infinite weights"):
        load_policy(folder)


def test_non_finite_generator_output_names_the_generator(monkeypatch):
    import torch

    from hsi_sim.model.generator import MotionGenerator

    gen = MotionGenerator.load(default_policy())
    cfg = gen.cfg
    monkeypatch.setattr(gen.network, "condition_tokens", lambda cond: None)
    monkeypatch.setattr(gen.sampler, "sample", lambda *a, **k: torch.full((1, cfg.frames, cfg.joints * 3), float("nan")))
    with pytest.raises(UserError, match=r"the generator in .*default produced NaN or infinite motion"):
        gen.sample(np.zeros((1, cfg.history, 28, 3)), {})


# -- 5: --steps 0 is refused, not 10 steps --------------------------------------------------------
def test_zero_steps_refused(tmp_path, capsys):
    from hsi_sim.diffusion.samplers import make_sampler
    from hsi_sim.diffusion.schedule import NoiseSchedule
    from hsi_sim.model.generator import MotionGenerator

    code, _, err = cli(capsys, *ROLLOUT, "--steps", "0", "--out", tmp_path / "x")
    assert code == 2 and "denoising steps must be >= 1, got 0" in one_line_error(err)
    with pytest.raises(UserError, match="must be 1..100 for this policy, got 0"):
        MotionGenerator.load(default_policy(), steps=0)
    with pytest.raises(ValueError, match="DDIM steps must be in 1..100, got 0"):
        make_sampler("ddim", NoiseSchedule(100), 0)
    assert len(make_sampler("ddim", NoiseSchedule(100), None).timesteps()) == 100


# -- 6: a scene without a floor ---------------------------------------------------------------------
def test_scene_without_floor_is_refused(tmp_path):
    from hsi_sim.scene import load_scene

    bare = write_room(tmp_path / "bare.xml", **{'<geom name="floor" type="plane" size="0 0 0.05"/>': ""})
    with pytest.raises(UserError, match=r"scene bare has no floor under \d+ % of its bounds"):
        load_scene(bare)
    assert load_scene(bare, strict=False).name == "bare"
    assert load_scene(write_room(tmp_path / "room.xml")).name == "room"


# -- 7: scenes generate: a bounded count, a manifest of what was written on Ctrl-C -----------------
def test_scene_count_is_bounded(tmp_path, capsys):
    code, _, err = cli(capsys, "scenes", "generate", "--count", "1000000000", "--out", tmp_path / "s")
    assert code == 2 and "--count must be 1..1000" in one_line_error(err) and not (tmp_path / "s").exists()


def test_interrupted_generation_leaves_a_true_manifest(tmp_path, monkeypatch):
    import hsi_sim.scene.generate as gen

    real = gen.generate_scene

    def two_then_stop(seed, index):
        if index == 2:
            raise KeyboardInterrupt
        return real(seed, index)

    monkeypatch.setattr(gen, "generate_scene", two_then_stop)
    with pytest.raises(KeyboardInterrupt):
        gen.generate_scenes(5, 0, tmp_path)
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert len(manifest) == 2 and all((tmp_path / e["path"]).is_file() for e in manifest)
    assert sorted(p.name for p in tmp_path.glob("*.xml")) == sorted(e["path"] for e in manifest)
    assert no_partial_files(tmp_path)


# -- 8: hand goals inside furniture or out of reach ------------------------------------------------
@pytest.mark.parametrize("goal, words", [
    ((-0.25, -0.44, 5.0), "5.00 m above the floor"),
    ((0.0, -2.1, 0.25), "inside furniture (sofa_0)"),
    ((9.0, 0.0, 0.5), "outside the room"),
])
def test_bad_hand_goals_refused(goal, words):
    from hsi_sim.planner.planner import Planner
    from hsi_sim.planner.stages import CharacterState
    from hsi_sim.scene import load_scene

    planner = Planner(load_scene(SCENE))
    with pytest.raises(UserError, match=words.replace("(", r"\(").replace(")", r"\)")):
        planner.plan("pick up the cup", CharacterState(np.array([0.0, 0.6]), 0.0), np.array(goal))


# -- 9: an existing episode is not overwritten silently; files keep the umask's mode --------------
def test_existing_episode_needs_overwrite_and_files_are_not_0600(tmp_path, capsys):
    out = tmp_path / "ep"
    old = os.umask(0o022)
    try:
        code, _, _ = cli(capsys, *ROLLOUT, "--no-checks", "--out", out)
    finally:
        os.umask(old)
    assert code in (0, 1)
    for name in ("episode.npz", "episode.json"):
        assert stat.S_IMODE((out / name).stat().st_mode) == 0o644
    before = (out / "episode.json").read_bytes()
    code, _, err = cli(capsys, *ROLLOUT, "--no-checks", "--seed", "4", "--out", out)
    assert code == 2 and "already holds an episode; pass --overwrite" in one_line_error(err)
    assert (out / "episode.json").read_bytes() == before
    code, _, _ = cli(capsys, *ROLLOUT, "--no-checks", "--seed", "4", "--overwrite", "--out", out)
    assert code in (0, 1) and meta(out)["seed"] == 4


# -- 10: hsi-sim check on a file that is not an npz -------------------------------------------------
def test_check_on_a_random_file(tmp_path, capsys):
    junk = tmp_path / "junk.npz"
    junk.write_bytes(np.random.default_rng(0).bytes(3000))
    code, _, err = cli(capsys, "check", junk)
    line = one_line_error(err)
    assert code == 2 and "is not an .npz file" in line and "pickle" not in line


# -- 11: internal faults are not disguised as the user's mistakes ----------------------------------
@pytest.mark.parametrize("fault", [ValueError("bad shape inside"), OSError(5, "I/O error", "/proc/nowhere"),
                                   KeyError("x"), RuntimeError("boom")])
def test_internal_faults_show_their_traceback(monkeypatch, capsys, fault):
    from hsi_sim.cli import info

    def broken(args):
        raise fault

    monkeypatch.setattr(info, "run", broken)
    code, _, err = cli(capsys, "info")
    assert code == 3 and "Traceback" in err and "internal error" in err and "hsi-sim: error:" not in err


def test_os_error_on_a_named_file_is_the_users(tmp_path, monkeypatch, capsys):
    from hsi_sim.cli import check

    def unreadable(args):
        raise PermissionError(13, "Permission denied", str(args.file))

    monkeypatch.setattr(check, "run", unreadable)
    code, _, err = cli(capsys, "check", tmp_path / "mine.npz")
    assert code == 2 and "Permission denied" in one_line_error(err)


# -- 12: "go lie down"; a walk with a goal to a thing the scene does not have ----------------------
def test_go_before_any_verb_and_walk_to_a_goal():
    from hsi_sim.planner.decompose import decompose
    from hsi_sim.planner.planner import Planner
    from hsi_sim.planner.stages import CharacterState
    from hsi_sim.scene import load_scene

    assert [s.verb for s in decompose("go lie down on the bed")] == ["lie"]
    assert [s.verb for s in decompose("go and sit on the sofa")] == ["sit"]
    assert [s.verb for s in decompose("go pick up the cup")] == ["pick_up"]
    plan = Planner(load_scene(SCENE)).plan("walk to the window", CharacterState(np.array([0.0, 0.6]), 0.0),
                                           np.array([1.0, 0.8, 0.0]))
    assert [s.kind for s in plan.stages] == ["locomotion"] and np.allclose(plan.stages[0].pelvis_goal, [1.0, 0.8])


# -- 13: the loader hides anchor sites ----------------------------------------------------------------
def test_anchor_sites_are_hidden(tmp_path):
    from hsi_sim.scene import format as fmt
    from hsi_sim.scene import load_scene

    scene = load_scene(write_room(tmp_path / "seen.xml", **{' group="3"': ""}))
    sites = [a.site_id for a in scene.index.anchors]
    assert len(sites) == 3 and (scene.model.site_group[sites] == fmt.ANCHOR_GROUP).all()


# -- 14: a failed episode exits 1 with its reason ----------------------------------------------------
def test_failed_episode_exits_1_with_the_reason(tmp_path, capsys):
    from hsi_sim.cli.rollout import episode_outcome
    from hsi_sim.rollout.engine import RolloutSettings
    from hsi_sim.rollout.session import Instruction, run_episode

    out = tmp_path / "ep"
    code = episode_outcome(lambda: run_episode(SCENE, [Instruction(WALK)], out, str(default_policy()), checks=False,
                                               settings=RolloutSettings(max_windows=1)), out, False)
    err = capsys.readouterr().err
    assert code == 1 and "hsi-sim: the episode failed: stage 1 locomotion 'walk to the sofa'" in err
    assert meta(out)["success"] is False


def test_a_later_refused_instruction_keeps_the_episode(tmp_path, capsys):
    spec = tmp_path / "ep.yaml"
    spec.write_text(f"scene: {SCENE}\nsteps:\n  - {WALK}\n  - sit on the piano\n")
    code, _, err = cli(capsys, "run", spec, "--policy", default_policy(), "--no-checks", "--out", tmp_path / "ep")
    line = one_line_error(err)
    assert code == 2 and "instruction 2: no object like 'piano'" in line and "the episode up to it is saved" in line
    m = meta(tmp_path / "ep")
    assert m["refused"]["instruction"] == 2 and m["success"] is False and len(m["plans"]) == 1


# -- scenes check -----------------------------------------------------------------------------------
def test_scenes_check_reports_and_warns(tmp_path, capsys):
    good = write_room(tmp_path / "good.xml")
    code, out, _ = cli(capsys, "scenes", "check", good, "--json")
    report = json.loads(out)
    assert code == 0 and report["warnings"] == [] and report["room_type"] == "office"
    assert report["bounds"] == [-2.0, -2.0, 2.0, 2.0] and report["walkable_m2"] > 5
    assert {o["name"]: o.get("mass_kg") for o in report["objects"] if o["dynamic"]} == {"cup_1": 0.3}
    assert {a["kind"] for a in report["anchors"]} == {"place", "sit", "grasp"}
    bad = write_room(tmp_path / "bad.xml", **{
        '<geom name="floor" type="plane" size="0 0 0.05"/>': "",  # no floor
        '<site name="chair_1:sit" pos="0 0 0.54" group="3"/>': '<site name="chair_1:sit" pos="0 0 0.2"/>',  # buried
        'mass="0.3"': "",  # no mass given
        'data="-2 -2 2 2"': 'data="-2 -2 1.0 2"',  # the table's anchors outside
    })
    code, out, _ = cli(capsys, "scenes", "check", bad)
    warnings = [line for line in out.splitlines() if line.startswith("warning")]
    assert code == 1 and len(warnings) == 6, out
    for words in ("no floor", "chair_1:sit is inside geometry", "cup_1 has no mass given", "table_1:place at (1.20, 1.20) lies outside",
                  "anchor site(s) in a drawn site group"):
        assert any(words in w for w in warnings), (words, out)
    code, _, err = cli(capsys, "scenes", "check", tmp_path / "missing.xml")
    assert code == 2 and "not found" in one_line_error(err)
