"""A fuzzed command line (hypothesis): instructions, goals and starts, mutated MJCF, corrupted
npz / safetensors / yaml. Whatever comes in, the command never shows a traceback, exits 0, 1 or 2
(2 with one line ``hsi-sim: error: ...``) and never leaves a half-written file.

``make test`` runs a small fixed budget (derandomized, so the same examples every run); for a
longer search: ``HSI_SIM_FUZZ=long .venv/bin/python -m pytest tests/test_fuzz_cli.py`` (10x the
examples, random seeds; about 15 minutes on 2 cores)."""

from __future__ import annotations

import json
import os
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from hsi_sim.planner.planner import Planner
from hsi_sim.planner.stages import CharacterState
from hsi_sim.errors import UserError
from reliability_helpers import ROOM_XML, SCENE, cli, no_partial_files, tiny_policy

LONG = os.environ.get("HSI_SIM_FUZZ") == "long"
_COMMON = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                                     HealthCheck.data_too_large], database=None)


def budget(n: int):
    """``n`` examples in make test (fixed), 10 n random ones with HSI_SIM_FUZZ=long."""
    return settings(max_examples=10 * n if LONG else n, derandomize=not LONG, **_COMMON)


def assert_clean(code: int, err: str, *folders: Path) -> None:
    assert code in (0, 1, 2), (code, err)
    assert "Traceback" not in err and "internal error" not in err, err
    if code == 2:
        lines = [line for line in err.strip().splitlines() if line.strip()]
        assert len(lines) == 1 and lines[0].startswith("hsi-sim: error: "), err
    for f in folders:
        assert no_partial_files(f), sorted(p.name for p in f.rglob("*"))
        if (f / "episode.json").exists():  # a record is whole: both files, both readable
            from hsi_sim.episode.record import load_episode
            assert load_episode(f).frames >= 1


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return tiny_policy(tmp_path_factory.mktemp("tiny") / "policy")


@pytest.fixture(scope="module")
def planner():
    from hsi_sim.scene import load_scene
    return Planner(load_scene(SCENE))


@pytest.fixture
def fresh(tmp_path_factory):
    """A new empty folder per example (function-scoped fixtures are shared across examples)."""
    return lambda: tmp_path_factory.mktemp("ex")


WORDS = ["walk", "go", "to", "the", "sofa", "sit", "on", "pick", "up", "cup", "put", "it", "table", "and", "then", ",",
         "lie", "bed", "down", "wave", "drink", "from", "book", "carry", "near", "by", "piano", "please", "stand",
         "turn", "around", "shelf", "coffee", "go and", "there", "it", "them", "über", "椅子", "🙂", "\x00", "\t"]
instructions = st.one_of(
    st.lists(st.sampled_from(WORDS), min_size=0, max_size=14).map(" ".join),
    st.text(max_size=80),
    st.text(alphabet=st.characters(blacklist_categories=("Cs",)), min_size=900, max_size=1200),
)
coords = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-3.5, 3.5),
                   st.sampled_from([0.0, -0.0, 1e-300, 1e308, -1e9]))


# -- instructions -------------------------------------------------------------------------------
@budget(60)
@given(text=instructions)
def test_planner_takes_any_text(planner, text):
    try:
        plan = planner.plan(text, CharacterState(np.array([0.0, 0.6]), 0.0))
    except UserError as e:
        assert str(e) and "\n" not in str(e)
    else:
        assert plan.stages is not None


@budget(6)
@given(text=instructions)
def test_rollout_takes_any_instruction(tiny, fresh, capsys, text):
    out = fresh() / "ep"
    code, _, err = cli(capsys, "rollout", "--scene", SCENE, "--instruction", text, "--policy", tiny, "--no-checks",
                       "--out", out)
    assert_clean(code, err, out.parent)


# -- goals and starts ----------------------------------------------------------------------------
@budget(60)
@given(goal=st.tuples(coords, coords, coords), verb=st.sampled_from(["walk to the sofa", "pick up the cup", "walk",
                                                                     "put it down", "touch the table"]))
def test_planner_takes_any_goal(planner, goal, verb):
    from hsi_sim import validate
    try:
        plan = planner.plan(verb, CharacterState(np.array([0.0, 0.6]), 0.0), validate.goal(goal))
    except UserError as e:
        assert str(e) and "\n" not in str(e)
    else:
        assert all(np.isfinite(s.pelvis_goal).all() for s in plan.stages if s.pelvis_goal is not None)


@budget(8)
@given(goal=st.tuples(coords, coords, coords), start=st.tuples(coords, coords, coords),
       which=st.sampled_from(["goal", "start", "both"]))
def test_rollout_takes_any_numbers(tiny, fresh, capsys, goal, start, which):
    out = fresh() / "ep"
    argv = ["rollout", "--scene", SCENE, "--instruction", "walk", "--policy", tiny, "--no-checks", "--out", out]
    if which in ("goal", "both"):
        argv += ["--goal", *map(repr, goal)]
    if which in ("start", "both"):
        argv += ["--start", *map(repr, start)]
    code, _, err = cli(capsys, *argv)
    assert_clean(code, err, out.parent)
    used = (goal if which != "start" else ()) + (start if which != "goal" else ())
    if not np.isfinite(used).all():
        assert code == 2 and "not finite" in err and not out.exists()


# -- mutated MJCF --------------------------------------------------------------------------------
MJCF_MUTATIONS = {
    "no floor": ('<geom name="floor" type="plane" size="0 0 0.05"/>', ""),
    "zero mass": ('mass="0.3"', 'mass="0"'),
    "tiny mass": ('mass="0.3"', 'mass="1e-9"'),
    "no mass": ('mass="0.3"', ""),
    "wrong anchor kind": ("chair_1:sit", "chair_1:sitt"),
    "anchor of another body": ("chair_1:sit", "table_1:sit"),
    "anchor of no body": ("cup_1:grasp", "ghost:grasp"),
    "broken mesh": ("<worldbody>", '<asset><mesh name="m" file="missing.stl"/></asset><worldbody>'),
    "bad mesh vertices": ("<worldbody>", '<asset><mesh name="m" vertex="0 0 0 1 1 1"/></asset><worldbody>'
                                         '<geom type="mesh" mesh="m"/>'),
    "bad bounds": ('data="-2 -2 2 2"', 'data="2 2 -2 -2"'),
    "nan bounds": ('data="-2 -2 2 2"', 'data="nan 0 1 1"'),
    "unclosed": ("</mujoco>", ""),
    "not xml": ("<mujoco", "mujoco"),
}


@budget(14)
@given(names=st.lists(st.sampled_from(sorted(MJCF_MUTATIONS)), min_size=1, max_size=3, unique=True),
       cut=st.one_of(st.none(), st.integers(0, len(ROOM_XML))), data=st.data())
def test_scene_tools_take_any_mjcf(fresh, capsys, names, cut, data):
    xml = ROOM_XML.format(name="fuzzed")
    for n in names:
        old, new = MJCF_MUTATIONS[n]
        xml = xml.replace(old, new)
    if cut is not None:
        xml = xml[:cut] + data.draw(st.text(max_size=8))
    path = fresh() / "fuzzed.xml"
    path.write_text(xml)
    code, _, err = cli(capsys, "scenes", "check", path)
    assert_clean(code, err, path.parent)
    code, _, err = cli(capsys, "navigate", "--scene", path, "--start", "-1", "-1", "--goal", "0", "-1")
    assert_clean(code, err, path.parent)


# -- corrupted npz -------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def trajectory(tmp_path_factory):
    from hsi_sim.humanoid.model import Humanoid

    h = Humanoid()
    qpos = np.repeat(h.rest_qpos()[None], 4, axis=0)
    qpos[:, :2] = [0.0, 0.6]
    path = tmp_path_factory.mktemp("traj") / "t.npz"
    np.savez(path, scene=np.array(SCENE), qpos=qpos, fps=np.float64(30.0))
    return path


@budget(16)
@given(kind=st.sampled_from(["truncate", "flip", "keys", "values"]), at=st.floats(0, 1), data=st.data())
def test_check_takes_any_npz(trajectory, fresh, capsys, kind, at, data):
    path = fresh() / "t.npz"
    raw = trajectory.read_bytes()
    k = int(at * (len(raw) - 1))
    if kind == "truncate":
        path.write_bytes(raw[:k])
    elif kind == "flip":
        path.write_bytes(raw[:k] + bytes([raw[k] ^ data.draw(st.integers(1, 255))]) + raw[k + 1:])
    else:
        with np.load(trajectory) as z:
            arrays = {n: z[n] for n in z.files}
        if kind == "keys":
            arrays.pop(data.draw(st.sampled_from(sorted(arrays))))
            arrays[data.draw(st.sampled_from(["rest", "object_names", "object_qpos", "x"]))] = np.zeros(3)
        else:
            name = data.draw(st.sampled_from(sorted(arrays)))
            arrays[name] = data.draw(st.sampled_from([np.array([]), np.array(np.nan), np.full((4, 91), np.inf),
                                                      np.zeros((4, 90)), np.array(["a", "b"]), np.array(b"x"),
                                                      np.array([{"a": 1}], dtype=object), np.array(-1.0)]))
        np.savez(path, **arrays, allow_pickle=True) if any(a.dtype == object for a in arrays.values()) \
            else np.savez(path, **arrays)
    code, _, err = cli(capsys, "check", path)
    assert_clean(code, err, path.parent)


# -- corrupted safetensors -----------------------------------------------------------------------
@budget(6)
@given(file=st.sampled_from(["generator.safetensors", "generator.json", "start_pose.json"]),
       kind=st.sampled_from(["truncate", "flip", "zero"]), at=st.floats(0, 1), bit=st.integers(1, 255))
def test_rollout_takes_any_policy_file(tiny, fresh, capsys, file, kind, at, bit):
    pol = fresh() / "policy"
    shutil.copytree(tiny, pol)
    raw = (pol / file).read_bytes()
    k = int(at * (len(raw) - 1))
    bad = {"truncate": raw[:k], "flip": raw[:k] + bytes([raw[k] ^ bit]) + raw[k + 1:],
           "zero": raw[:k] + b"\0" * min(64, len(raw) - k) + raw[k + 64:]}[kind]
    (pol / file).write_bytes(bad)
    out = pol.parent / "ep"
    code, _, err = cli(capsys, "rollout", "--scene", SCENE, "--instruction", "wave", "--policy", pol, "--no-checks",
                       "--out", out)
    assert_clean(code, err, out.parent)


# -- corrupted yaml ------------------------------------------------------------------------------
YAML = "scene: living_room_01\nseed: 0\nstart: [0.0, 0.6, 0]\nsteps:\n  - wave\n  - {instruction: walk, goal: [1.0, 0.8, 0]}\n"
YAML_VALUES = ["abc", "-1", "1e400", "[]", "{}", "[1, 2]", "[nan, 0, 0]", "[.inf, 0, 0]", "null", "99999999999999999999999",
               "!!binary aGk=", "&a [*a]", "'\x00'", "[1, x, 2]", "yes", "3.5"]


@budget(10)
@given(key=st.sampled_from(["scene", "seed", "start", "steps", "goal", "video", "policy", "extra"]),
       value=st.sampled_from(YAML_VALUES), cut=st.one_of(st.none(), st.integers(0, len(YAML))))
@example(key="scene", value="null", cut=None)  # found by the long run: `scene: null` was an internal error
def test_run_takes_any_yaml(tiny, fresh, capsys, key, value, cut):
    text = YAML
    if key == "goal":
        text = text.replace("[1.0, 0.8, 0]", value)
    elif key in ("video", "policy", "extra"):
        text += f"{key}: {value}\n"
    else:
        text = "\n".join(f"{key}: {value}" if line.startswith(f"{key}:") else line for line in text.split("\n"))
        if key == "steps":
            text = text.split("\n  -")[0]
    if cut is not None:
        text = text[:cut]
    folder = fresh()
    spec = folder / "episode.yaml"
    spec.write_text(text)
    code, _, err = cli(capsys, "run", spec, "--policy", tiny, "--no-checks", "--out", folder / "ep")
    assert_clean(code, err, folder)


def test_corrupt_zip_is_refused_as_npz(tmp_path, capsys):
    """An npz whose member is not an array (a zip of text) is a user's bad file too."""
    path = tmp_path / "z.npz"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("qpos.npy", "not an array")
        z.writestr("scene.npy", json.dumps("x"))
    code, _, err = cli(capsys, "check", path)
    assert_clean(code, err, tmp_path)
    assert code == 2
