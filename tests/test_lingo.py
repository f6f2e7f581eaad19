"""The LINGO release reader on a small fixture written here in the release's format.

Fixture (LINGO / SMPL-X frame: y up, a canonical character faces +z with its left at +x):
sequence A (frames 0..179, scene_a): walk 100 frames along +z at 0.9 m/s, then sit down onto a
chair box; 10 unlabelled frames; sequence B (frames 190..309, scene_b): standing, facing +x,
pick up with the right hand (contact 225), put down with the left hand (contact 285).
"""

from __future__ import annotations

import os
import pickle
from dataclasses import asdict

import numpy as np
import pytest

from hsi_sim import skeleton as sk
from hsi_sim.corpus.format import Corpus
from hsi_sim.corpus.lingo import load_lingo, load_plain_pickle, stage_from_text
from hsi_sim.humanoid.shape import BodyShape

N = 310
VOXEL = 0.02
SEQ_A, SEQ_B = (0, 180), (190, 310)
STAGES = [  # start, end, end_range, text, need_pelvis_dir, need_pi, left contact, right contact, scene
    (0, 100, 99, "walk to the chair", True, False, -1, -1, "scene_a"),
    (100, 180, 150, "sit down on the chair", True, True, -1, -1, "scene_a"),
    (190, 250, 240, "pick up the cup with right hand", False, True, -1, 225, "scene_b"),
    (250, 310, 300, "put down the cup with left hand", False, True, 285, -1, "scene_b"),
]
CHAIR_L = ((0.4, 0.8), (0.0, 0.44), (1.2, 1.6))  # LINGO x, y, z bounds of the chair box, m
TABLE_L = ((-0.7, -0.3), (0.7, 0.76), (-1.3, -0.7))
J = sk.INDEX


def _smooth(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3 - 2 * u)


def lingo_motion() -> np.ndarray:
    """(N, 28, 3) joints in the LINGO frame, built from our rest pose."""
    rest = BodyShape.default().rest[:, [1, 2, 0]]  # ours (x fwd, y left, z up) -> SMPL-X (x left, y up, z fwd)
    out = np.repeat(rest[None], N, axis=0)
    legs_l = [J["left_knee"], J["left_ankle"], J["left_foot"]]
    legs_r = [J["right_knee"], J["right_ankle"], J["right_foot"]]
    upper = [j for j in range(sk.NUM_JOINTS) if j not in legs_l + legs_r]
    f = np.arange(N)
    # sequence A: walk along +z (x = 0.6), then sit: upper body 0.3 m forward, 0.4 m down
    a = f < SEQ_B[0]
    out[a, :, 0] += 0.6
    out[a, :, 2] += (-2.0 + 0.03 * np.minimum(f[a], 100))[:, None]
    walking = f < 100
    swing = 0.2 * np.sin(2 * np.pi * f[walking] / 30.0)
    lift = 0.05 * np.maximum(np.sin(2 * np.pi * f[walking] / 30.0), 0.0)
    out[np.ix_(walking, legs_l, [2])] += swing[:, None, None]
    out[np.ix_(walking, legs_r, [2])] -= swing[:, None, None]
    out[np.ix_(walking, legs_l[1:], [1])] += lift[:, None, None]
    u = _smooth((f - 100) / 50.0) * a
    out[:, upper, 2] += 0.3 * u[:, None]
    out[:, upper, 1] -= 0.4 * u[:, None]
    out[:, [J["left_knee"], J["right_knee"]], 2] += 0.45 * u[:, None]
    # sequence B: rotate by +90 deg about y (faces +x), stand at x = z = -1, move the arms down
    b = f >= SEQ_B[0]
    rot = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # R_y(90): z -> x
    out[b] = (rest @ rot.T) + np.array([-1.0 - rest[0, 2], 0.0, -1.0 + rest[0, 0]])
    for hand, (t0, t1) in (("right", (190, 225)), ("left", (250, 285))):
        arm = [J[f"{hand}_{n}"] for n in ("elbow", "wrist", "index1", "ring1")]
        out[:, arm, 1] -= 0.5 * (_smooth((f - t0) / (t1 - t0)) * b)[:, None]
    return out


def _box_grid(box: tuple[tuple[float, float], ...]) -> np.ndarray:
    """A (300, 100, 400) LINGO grid (x -3..3, y 0..2, z -4..4) with ``box`` occupied."""
    occ = np.zeros((300, 100, 400), dtype=bool)
    lo = np.array([-3.0, 0.0, -4.0])
    idx = [(int(round((b0 - lo[d]) / VOXEL)), int(round((b1 - lo[d]) / VOXEL))) for d, (b0, b1) in enumerate(box)]
    occ[idx[0][0]:idx[0][1], idx[1][0]:idx[1][1], idx[2][0]:idx[2][1]] = True
    return occ


def _records(scene: bool = True) -> dict[int, dict]:
    out = {}
    for i, (s, e, er, text, pdir, npi, left, right, scn) in enumerate(STAGES):
        out[i] = dict(start_idx=s, end_idx=e, end_range=er, text=text, need_scene=pdir, need_pelvis_dir=pdir,
                      pi=0, need_pi=npi, left_hand_inter_frame=left if left >= 0 else None,
                      right_hand_inter_frame=right)
        if scene:
            out[i]["scene"] = scn
    return out


def _windows() -> dict[str, object]:
    """The release's layout: a dict of columns, one row per 48-frame window (stride 12)."""
    rows = []
    for s, e, er, text, pdir, npi, left, right, scn in STAGES:
        starts = sorted(set(range(s, e - 48 + 1, 12)) | {e - 48})
        for w in starts:
            rows.append((w, w + 48, er, [text], pdir, w - s, npi, left, right, 0 if s < SEQ_B[0] else 1))
    cols = list(zip(*rows))
    names = ("start_idx", "end_idx", "end_range", "text", "need_pelvis_dir", "pi", "need_pi",
             "left_hand_inter_frame", "right_hand_inter_frame", "ori_sequence_idx")
    out = {k: (list(v) if k == "text" else np.array(v)) for k, v in zip(names, cols)}
    out["need_scene"] = out["need_pelvis_dir"].copy()
    return out


def write_fixture(folder, layout: str = "records") -> None:
    """LINGO release files in ``folder``: layout "records" (dict of segments with scene keys),
    "windows" (the release's column dict + start_idx.npy / end_idx.npy / scene_name.pkl),
    "list" (list of segments, no scene information)."""
    folder.mkdir(parents=True, exist_ok=True)
    np.save(folder / "human_joints_aligned.npy", lingo_motion().astype(np.float32))
    (folder / "Scene").mkdir(exist_ok=True)
    np.save(folder / "Scene" / "scene_a.npy", _box_grid(CHAIR_L))
    np.save(folder / "Scene" / "scene_b.npy", _box_grid(TABLE_L))
    if layout == "records":
        (folder / "language_motion_dict").write_bytes(pickle.dumps(_records()))
    elif layout == "list":
        (folder / "language_motion_dict.pkl").write_bytes(pickle.dumps(list(_records(scene=False).values())))
    else:
        (folder / "language_motion_dict").mkdir()
        (folder / "language_motion_dict" / "language_motion_dict__inter_and_loco__16.pkl").write_bytes(
            pickle.dumps(_windows(), protocol=5))
        np.save(folder / "start_idx.npy", np.array([SEQ_A[0], SEQ_B[0]]))
        np.save(folder / "end_idx.npy", np.array([SEQ_A[1], SEQ_B[1]]))
        names = ["scene_a" if f < SEQ_B[0] else "scene_b" for f in range(N)]
        (folder / "scene_name.pkl").write_bytes(pickle.dumps(names))


@pytest.fixture
def release(tmp_path):
    write_fixture(tmp_path / "lingo")
    return tmp_path / "lingo"


# -- coordinates -------------------------------------------------------------------------------
def test_fixture_is_in_the_smplx_frame():
    j = lingo_motion()
    assert j[0, J["left_hip"], 0] > j[0, J["right_hip"], 0]  # left at +x
    assert j[0, J["head"], 1] > j[0, J["pelvis"], 1] > 0.5  # y up
    assert j[0, J["left_foot"], 2] > j[0, J["left_ankle"], 2]  # toes forward: +z
    assert j[99, J["pelvis"], 2] - j[0, J["pelvis"], 2] > 2.5  # walks forward


def test_joints_become_z_up_with_the_heading_convention(release):
    corpus, _ = load_lingo(release)
    a, b = corpus.sequences
    assert (a.frames, b.frames) == (180, 120)
    assert a.joints.dtype == np.float32 and a.joints.shape == (180, 28, 3)
    lingo = lingo_motion()
    np.testing.assert_allclose(a.joints[:, :, 2], lingo[:180, :, 1], atol=1e-6)  # height = LINGO y
    walk = a.joints[:100]
    assert walk[:, sk.PELVIS, 2].min() > 0.9
    feet = walk[:, list(sk.FEET), 2]
    assert feet.min() >= 0.0 and feet.min() < 0.03 and feet.max() < 0.15
    # canonical SMPL-X pose walking along its +z: faces +x, heading 0, moves along +x
    np.testing.assert_allclose(sk.heading(walk), 0.0, atol=1e-6)
    step = walk[-1, sk.PELVIS] - walk[0, sk.PELVIS]
    np.testing.assert_allclose(step, [2.97, 0.0, 0.0], atol=1e-5)
    # sequence B faces LINGO +x, i.e. our +y: heading +90 deg
    np.testing.assert_allclose(sk.heading(b.joints), np.pi / 2, atol=1e-6)


# -- segments ----------------------------------------------------------------------------------
def test_segments_round_trip(release):
    corpus, _ = load_lingo(release)
    a, b = corpus.sequences
    assert [s.scene for s in corpus.sequences] == ["scene_a", "scene_b"]
    got = [(s.sequence, s.start, s.end, s.stage, s.motion_type, s.texts) for s in corpus.segments]
    assert got == [(0, 0, 100, "locomotion", "walk", ["walk to the chair"]),
                   (0, 100, 180, "scene_interaction", "sit_down", ["sit down on the chair"]),
                   (1, 0, 60, "reach", "pick_up", ["pick up the cup with right hand"]),
                   (1, 60, 120, "release", "put_down", ["put down the cup with left hand"])]
    walk, sit, pick, put = corpus.segments
    assert (walk.key_frame, walk.end_range, walk.left_hand, walk.right_hand, walk.hand_goal) == (99, 99, None, None, None)
    np.testing.assert_allclose(walk.pelvis_goal, a.joints[99, sk.PELVIS, :2], atol=1e-6)
    assert (sit.key_frame, sit.end_range) == (150, 150)
    np.testing.assert_allclose(sit.pelvis_goal, [1.3, 0.6], atol=1e-5)  # seated pelvis, over the chair
    assert (pick.key_frame, pick.right_hand, pick.left_hand, pick.end_range, pick.pelvis_goal) == (35, 35, None, 50, None)
    np.testing.assert_allclose(pick.hand_goal, b.joints[35, J["right_index1"]], atol=1e-6)
    assert pick.hand_goal[2] == pytest.approx(lingo_motion()[225, J["right_index1"], 1], abs=1e-6)
    assert (put.key_frame, put.left_hand, put.right_hand, put.end_range) == (95, 95, None, 110)
    np.testing.assert_allclose(put.hand_goal, b.joints[95, J["left_index1"]], atol=1e-6)


def test_release_window_layout_merges_into_the_same_stages(tmp_path, release):
    write_fixture(tmp_path / "windows", "windows")
    windows, grids = load_lingo(tmp_path / "windows")
    records, _ = load_lingo(release)
    assert [asdict(s) for s in windows.segments] == [asdict(s) for s in records.segments]
    assert [(s.scene, s.frames) for s in windows.sequences] == [("scene_a", 180), ("scene_b", 120)]
    assert set(grids) == {"scene_a", "scene_b"}


def test_list_layout_splits_sequences_at_the_gap(tmp_path):
    write_fixture(tmp_path / "list", "list")
    corpus, _ = load_lingo(tmp_path / "list")
    assert [(s.scene, s.frames) for s in corpus.sequences] == [("", 180), ("", 120)]
    assert [s.sequence for s in corpus.segments] == [0, 0, 1, 1]


@pytest.mark.parametrize("text, flags, expected", [
    ("walk to the sofa", {}, ("locomotion", "walk")),
    ("sit down on the sofa", {"need_pelvis_dir": True}, ("scene_interaction", "sit_down")),
    ("lie down on the bed", {}, ("scene_interaction", "lie_down")),
    ("stand up from the chair", {}, ("scene_interaction", "stand_up")),
    ("Pick up the cup with right hand", {"contact": True}, ("reach", "pick_up")),
    ("put down the book on the table", {"contact": True}, ("release", "put_down")),
    ("drink water from the cup with right hand", {}, ("hand_held", "drink")),
    ("type on the keyboard", {}, ("hand_held", "type")),
    ("go around the table", {"need_pelvis_dir": True}, ("locomotion", "walk")),
    ("take the book", {"contact": True}, ("reach", "reach")),
    ("play the earlier song", {}, ("hand_held", "play")),  # "lie" only as a whole word
])
def test_stage_from_text(text, flags, expected):
    assert stage_from_text(text, **flags) == expected


# -- scene grids -------------------------------------------------------------------------------
def test_grid_axes_and_box_position(release):
    corpus, grids = load_lingo(release)
    chair = grids["scene_a"]
    assert chair.shape == (400, 300, 100) and chair.voxel == pytest.approx(VOXEL)
    np.testing.assert_allclose(chair.origin, [-4.0, -3.0, 0.0])
    np.testing.assert_allclose(chair.extent, [4.0, 3.0, 2.0])
    idx = np.argwhere(chair.occupied)
    lo, hi = chair.origin + idx.min(0) * VOXEL, chair.origin + (idx.max(0) + 1) * VOXEL
    np.testing.assert_allclose(lo, [1.2, 0.4, 0.0], atol=1e-9)  # ours (x, y, z) = LINGO (z, x, y)
    np.testing.assert_allclose(hi, [1.6, 0.8, 0.44], atol=1e-9)
    probes = np.array([[1.4, 0.6, 0.2], [1.4, -0.6, 0.2], [-1.4, 0.6, 0.2], [0.6, 1.4, 0.2], [1.4, 0.6, 0.6]])
    assert chair.lookup(probes).tolist() == [True, False, False, False, False]
    table = grids["scene_b"]
    idx = np.argwhere(table.occupied)
    np.testing.assert_allclose(table.origin + idx.min(0) * VOXEL, [-1.3, -0.7, 0.7], atol=1e-9)
    np.testing.assert_allclose(table.origin + (idx.max(0) + 1) * VOXEL, [-0.7, -0.3, 0.76], atol=1e-9)
    # joints and grid agree: the seated pelvis is above the chair, 0.15 m lower is inside it
    seated = corpus.sequences[0].joints[170, sk.PELVIS].astype(np.float64)
    assert chair.lookup(np.array([seated, seated - [0.0, 0.0, 0.15]])).tolist() == [False, True]


# -- corpus files ------------------------------------------------------------------------------
def test_corpus_save_load_round_trip(release, tmp_path):
    corpus, _ = load_lingo(release)
    back = Corpus.load(corpus.save(tmp_path / "corpus"))
    assert [asdict(s) for s in back.segments] == [asdict(s) for s in corpus.segments]
    assert [(s.name, s.scene, s.source) for s in back.sequences] == [(s.name, s.scene, s.source) for s in corpus.sequences]
    for s, t in zip(back.sequences, corpus.sequences):
        np.testing.assert_array_equal(s.joints, t.joints)
    assert back.meta == corpus.meta


# -- the restricted unpickler ------------------------------------------------------------------
class _Shell:
    def __reduce__(self):
        return (os.system, ("echo hi",))


def test_refuses_a_pickle_that_runs_a_command(release, capfd):
    (release / "language_motion_dict").write_bytes(pickle.dumps({0: {"start_idx": 0, "end_idx": 10, "text": _Shell()}}))
    with pytest.raises(ValueError, match=r"refusing to load global (posix|nt|os)\.system") as err:
        load_lingo(release)
    assert "language_motion_dict" in str(err.value) and "\n" not in str(err.value)
    assert "hi" not in capfd.readouterr().out


@pytest.mark.parametrize("protocol", range(pickle.HIGHEST_PROTOCOL + 1))
def test_plain_data_loads_at_every_protocol(tmp_path, protocol):
    data = {"a": np.arange(5), "b": [np.float32(1.5), "text", None, True], "c": np.array([["x"]], dtype=object),
            "d": np.zeros((3, 2))[:, :1], (1, 2): (3.0, b"raw")}
    (tmp_path / "p.pkl").write_bytes(pickle.dumps(data, protocol=protocol))
    back = load_plain_pickle(tmp_path / "p.pkl")
    np.testing.assert_array_equal(back["a"], data["a"])
    assert back["b"] == data["b"] and back["c"][0, 0] == "x" and back[(1, 2)] == (3.0, b"raw")


def test_refuses_other_globals(tmp_path):
    from collections import OrderedDict

    (tmp_path / "p.pkl").write_bytes(pickle.dumps(OrderedDict(a=1)))
    with pytest.raises(ValueError, match="refusing to load global collections.OrderedDict"):
        load_plain_pickle(tmp_path / "p.pkl")


# -- errors ------------------------------------------------------------------------------------
def _error(folder, match: str) -> str:
    with pytest.raises(ValueError, match=match) as err:
        load_lingo(folder)
    msg = str(err.value)
    assert "\n" not in msg
    return msg


def test_missing_files(tmp_path, release):
    assert str(tmp_path / "nowhere") in _error(tmp_path / "nowhere", "is not a folder")
    (release / "language_motion_dict").unlink()
    _error(release, "has no language_motion_dict; copy language_motion_dict/")
    write_fixture(release)
    (release / "Scene" / "scene_a.npy").unlink()
    (release / "Scene" / "scene_b.npy").unlink()
    (release / "Scene").rmdir()
    assert "Scene" in _error(release, "Scene is missing")
    write_fixture(release)
    (release / "human_joints_aligned.npy").unlink()
    _error(release, "human_joints_aligned.npy is missing")


def test_wrong_shapes(release):
    np.save(release / "Scene" / "flat.npy", np.zeros((300, 400), dtype=bool))
    assert "flat.npy" in _error(release, r"has shape \(300, 400\); a LINGO scene grid is 3-D")
    np.save(release / "Scene" / "flat.npy", np.zeros((400, 300, 100), dtype=bool))  # z-up order
    _error(release, "axis 1 must be the height")
    np.save(release / "Scene" / "flat.npy", np.full((30, 10, 40), 2, dtype=np.uint8))
    _error(release, "values other than 0/1")
    (release / "Scene" / "flat.npy").unlink()
    np.save(release / "human_joints_aligned.npy", np.zeros((N, 22, 3), dtype=np.float32))
    _error(release, r"human_joints_aligned.npy has shape \(310, 22, 3\); LINGO joints are \(N, 28, 3\)")
    joints = lingo_motion()
    joints[5, 3] = np.nan
    np.save(release / "human_joints_aligned.npy", joints)
    _error(release, "has 1 frames with NaN")


@pytest.mark.parametrize("edit, match", [
    (lambda r: r[1].pop("text"), "segment 1 has text None"),
    (lambda r: r[0].update(text=""), "segment 0 has text ''"),
    (lambda r: r[2].update(end_idx=190), "segment 2 has start_idx 190, end_idx 190"),
    (lambda r: r[3].update(left_hand_inter_frame=12.5), "segment 3 has left_hand_inter_frame = 12.5"),
    (lambda r: r[3].update(left_hand_inter_frame=100), "segment 3 has left_hand_inter_frame 100 outside its sequence"),
    (lambda r: r[0].update(need_pelvis_dir="yes"), "segment 0 has need_pelvis_dir = 'yes'"),
    (lambda r: r[3].update(end_idx=400, end_range=399), "reach frame 399, human_joints_aligned.npy has 310 frames"),
    (lambda r: r.update({4: "walk"}), "segment 4 is a str"),
])
def test_malformed_entries(release, edit, match):
    records = _records()
    edit(records)
    (release / "language_motion_dict").write_bytes(pickle.dumps(records))
    assert "language_motion_dict" in _error(release, match)


def test_not_a_motion_dict(release):
    (release / "language_motion_dict").write_bytes(pickle.dumps("walk"))
    _error(release, "holds a str; expected the LINGO language motion dict")
    (release / "language_motion_dict").write_bytes(b"not a pickle")
    _error(release, "is not a readable pickle")
