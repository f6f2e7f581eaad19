"""Training windows: canonical motion, normalization, labels, goals, voxels, mirroring.

A tiny synthetic corpus in the test room (hsi_sim.scene.room) plus a free box: a straight walk
that stops 0.4 m in front of the table, then a wave; a turn in place towards the box, reach and
lift; standing in front of the box where the file puts it. Poses are the humanoid's rest pose
with the left arm moved forward (so mirroring shows). The same corpus in the room mirrored in y
gives the reference for mirrored items.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from hsi_sim import skeleton as sk
from hsi_sim.corpus.format import Corpus, Segment, Sequence
from hsi_sim.corpus.windows import (STATS_FILE, CorpusWindows, WindowSpec, canonical_window, compute_stats, denormalize,
                                    load_stats, mirror_item, swap_sides, window_index)
from hsi_sim.humanoid.shape import BodyShape
from hsi_sim.scene import load_scene
from hsi_sim.scene.room import build_room
from hsi_sim.vocabulary.stages import STAGES

J = sk.INDEX
FLIP = np.array([1.0, -1.0, 1.0])
BOX_XML = np.array([-2.5, -2.0, 0.1])  # where the file puts the box; the corpus moves it
BOX_AT = np.array([-1.0, -0.1, 0.6])  # where the corpus has it during the reach
SPEC = WindowSpec()


def _pose() -> np.ndarray:
    """Rest pose (28, 3) with the left arm swung forward and down (asymmetric in y)."""
    p = BodyShape.default().rest.copy()
    for n in ("left_elbow", "left_wrist", "left_index1", "left_ring1"):
        p[J[n]] += (0.15, -0.1, -0.3)
    return p


def _room_spec(mirror: bool) -> mujoco.MjSpec:
    spec = build_room()
    box = spec.worldbody.add_body(name="box_0", pos=BOX_XML)
    box.add_freejoint()
    box.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, 0.1, 0.1], mass=0.5)
    if mirror:  # y -> -y of every body and geom (all boxes, unrotated: their sizes are symmetric)
        bodies = [spec.worldbody, *spec.worldbody.bodies]
        for b in bodies:
            b.pos = np.asarray(b.pos) * FLIP
            for g in b.geoms:
                g.pos = np.asarray(g.pos) * FLIP
    return spec


def _corpus(scene: str, mirror: bool) -> Corpus:
    pose = _pose()
    # sequence 0: walk along +x at y = 1.2 from x = -1.5, easing to a stop at x = 0.6 (frame 120), then wave
    t = np.clip(np.arange(180) / 120.0, 0.0, 1.0)
    x = -1.5 + 2.1 * (3 * t ** 2 - 2 * t ** 3)
    walk = pose[None] + np.stack([x, np.full(180, 1.2), 0.02 * np.sin(np.arange(180) / 5.0)], axis=1)[:, None]
    # sequence 1: turn in place at (-1, -0.5) from heading 0 to 90 deg over 60 frames, reach the box, lift it
    h = np.deg2rad(90.0) * np.clip(np.arange(120) / 60.0, 0.0, 1.0)
    turn = np.einsum("nij,kj->nki", sk.yaw_matrix(h), pose - pose[sk.PELVIS] * (1, 1, 0)) + np.array([-1.0, -0.5, 0.0])
    # sequence 2: stand facing -x 0.4 m from where the file puts the box (it does not move it)
    stand = np.repeat(((pose - pose[sk.PELVIS] * (1, 1, 0)) @ sk.yaw_matrix(np.pi).T + BOX_XML * (1, 1, 0)
                       + (0.4, 0, 0))[None], 50, axis=0)
    box = np.tile(np.r_[BOX_AT, 1.0, 0.0, 0.0, 0.0], (120, 1))
    box[80:, 2] = np.linspace(0.6, 0.9, 40)
    texts = [["walk to the table"], ["wave your left hand", "wave hello"],
             ["pick up the box with your left hand", "grab the box"], ["put the box down"]]
    walk_goal, reach_goal, put_goal = np.array([0.6, 1.2, 0.0]), BOX_AT, box[-1, :3].copy()
    if mirror:  # the same takes in the world mirrored in y
        walk, turn, stand = (m[:, sk.MIRROR] * FLIP for m in (walk, turn, stand))
        box[:, :3] *= FLIP
        box[:, 3:] *= (1.0, -1.0, 1.0, -1.0)  # quaternion of M R M, M = diag(1, -1, 1)
        walk_goal, reach_goal, put_goal = walk_goal * FLIP, reach_goal * FLIP, put_goal * FLIP
        texts = [[swap_sides(t) for t in ts] for ts in texts]
    sequences = [Sequence("walk", scene, walk), Sequence("reach", scene, turn, ["box_0"], box[:, None]),
                 Sequence("stand", scene, stand)]
    segments = [
        Segment(0, 0, 120, "locomotion", "walk", texts[0], key_frame=110, end_range=110,
                pelvis_goal=walk_goal[:2].tolist()),
        Segment(0, 120, 180, "hand_held", "wave_left_hand", texts[1], need_scene=False),
        Segment(1, 0, 80, "reach", "pick_up", texts[2], key_frame=70, left_hand=70, object="box_0",
                hand_goal=reach_goal.tolist()),
        Segment(1, 80, 120, "release", "put_down", texts[3], key_frame=110, left_hand=110, object="box_0",
                hand_goal=put_goal.tolist()),
        Segment(2, 0, 50, "hand_held", "look_around", ["look around"]),
    ]
    return Corpus(sequences, segments)


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    root = tmp_path_factory.mktemp("windows")
    out = {}
    for mirror in (False, True):
        xml = root / f"room{'_mirror' if mirror else ''}.xml"
        xml.write_text(_room_spec(mirror).to_xml())
        folder = root / f"corpus{'_mirror' if mirror else ''}"
        _corpus(str(xml), mirror).save(folder)
        out[mirror] = folder
    return out


@pytest.fixture(scope="module")
def plain(world):
    return CorpusWindows(world[False], normalize=False)


@pytest.fixture(scope="module")
def normed(world):
    return CorpusWindows(world[False])


def _equal(a: dict, b: dict, atol: float = 0.0) -> None:
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], str):
            assert a[k] == b[k], k
        elif a[k].dtype == torch.bool:
            assert torch.equal(a[k], b[k]), k
        else:
            torch.testing.assert_close(a[k], b[k], atol=atol, rtol=0.0, msg=k)


def test_index_boundaries(world):
    corpus = Corpus.load(world[False])
    index = window_index(corpus, SPEC)
    expected = set()
    for k, seg in enumerate(corpus.segments):
        n = corpus.sequences[seg.sequence].frames
        expected |= {(seg.sequence, g - 6, k) for g in range(seg.start, seg.end) if g - 6 >= 0 and g - 6 + 46 <= n}
    assert set(map(tuple, index.tolist())) == expected and len(index) == len(expected)
    assert (SPEC.step, SPEC.span, SPEC.first_generated) == (3, 46, 6)
    # windows straddle a segment's end (the walk's last window generates 14 frames of the wave)
    assert (0, 113, 0) in expected
    assert len(window_index(corpus, WindowSpec(stride=4))) < len(index) / 3


def test_item_fields(plain):
    item = plain[0]
    shapes = {"motion": ((16, 28, 3), torch.float32), "history_mask": ((16,), torch.bool),
              "voxels": ((64, 32, 32), torch.float32), "progress": ((), torch.int64), "stage": ((), torch.int64),
              "hand_goal": ((3,), torch.float32), "has_hand_goal": ((), torch.bool),
              "pelvis_goal": ((2,), torch.float32), "has_pelvis_goal": ((), torch.bool),
              "facing_goal": ((2,), torch.float32), "has_facing_goal": ((), torch.bool),
              "stage_end": ((), torch.float32), "need_scene": ((), torch.bool), "mirrored": ((), torch.bool)}
    assert set(item) == set(shapes) | {"text"}
    for k, (shape, dtype) in shapes.items():
        assert tuple(item[k].shape) == shape and item[k].dtype == dtype, k
    assert isinstance(item["text"], str)
    assert item["history_mask"].tolist() == [True] * 2 + [False] * 14
    assert set(torch.unique(item["voxels"]).tolist()) <= {0.0, 1.0}


def test_canonical_frame_and_progress(plain):
    corpus = plain.corpus
    for i in range(0, len(plain), 7):
        s, start, k = plain.index[i]
        seq, seg = corpus.sequences[s], corpus.segments[k]
        item = plain[i]
        m = item["motion"].double().numpy()
        np.testing.assert_allclose(m[0, sk.PELVIS], [0.0, 0.0, seq.joints[start, sk.PELVIS, 2]], atol=1e-6)
        assert abs(sk.heading(m[0])) < 1e-6
        origin, yaw = sk.canonical_transform(seq.joints[start: start + 1])
        world = sk.from_frame(m, origin, yaw)  # every frame, the history included, is a source frame at 10 fps
        np.testing.assert_allclose(world, seq.joints[start: start + 46: 3], atol=1e-5)
        assert int(item["progress"]) == start + 6 - seg.start >= 0
        assert int(item["stage"]) == STAGES.index(seg.stage)
        assert bool(item["need_scene"]) == seg.need_scene
        assert item["text"] in seg.texts


def test_normalization_round_trip_and_stats_file(world, plain, normed):
    stats = load_stats(world[False])
    assert (world[False] / STATS_FILE).is_file() and stats["windows"] == len(plain)
    np.testing.assert_allclose(stats["mean"], normed.stats["mean"])
    for i in (0, 50, len(plain) - 1):
        back = denormalize(normed[i]["motion"], normed.stats)
        torch.testing.assert_close(back, plain[i]["motion"], atol=1e-5, rtol=0)
    # the statistics: all frames of all windows and of their mirror images
    frames = np.concatenate([canonical_window(plain.corpus.sequences[s].joints, st)[0] for s, st, _ in plain.index])
    both = np.concatenate([frames, frames[:, sk.MIRROR] * FLIP])
    np.testing.assert_allclose(stats["mean"], both.mean(0), atol=1e-9)
    np.testing.assert_allclose(stats["std"], np.maximum(both.std(0), 1e-3), atol=1e-9)
    assert np.all(stats["std"] >= 1e-3)
    # a second dataset reads the file; a file made for another spec is recomputed
    again = CorpusWindows(world[False])
    np.testing.assert_array_equal(again.stats["std"], normed.stats["std"])
    CorpusWindows(world[False], WindowSpec(stride=2))
    assert load_stats(world[False])["spec"]["stride"] == 2
    assert load_stats(world[False])["windows"] == compute_stats(plain.corpus, WindowSpec(stride=2))["windows"]
    np.testing.assert_array_equal(CorpusWindows(world[False]).stats["std"], normed.stats["std"])


def test_stage_end_labels(plain):
    corpus = plain.corpus
    for seg_k, seg in enumerate(corpus.segments):
        rows = np.flatnonzero(plain.index[:, 2] == seg_k)
        labels = [float(plain[int(i)]["stage_end"]) for i in rows]
        for i, lab in zip(rows, labels):
            start = int(plain.index[i, 1])
            if start + 6 <= seg.end_range <= start + 45:  # end_range among the generated frames
                assert lab == 1.0
            elif seg.end_range > start + 45:
                assert lab == 0.0
            else:  # the window begins after end_range: finished too
                assert lab == 1.0
        assert labels == sorted(labels) and labels[-1] == 1.0  # 0 ... 0 1 ... 1
    walk = [float(plain[int(i)]["stage_end"]) for i in np.flatnonzero(plain.index[:, 2] == 0)]
    assert walk.index(1.0) == 110 - 45  # the first window whose last frame is the arrival


def test_goals(plain):
    corpus = plain.corpus
    n_far = 0
    for i in range(len(plain)):
        s, start, k = plain.index[i]
        seg, item = corpus.segments[k], plain[i]
        origin, yaw = sk.canonical_transform(corpus.sequences[s].joints[start: start + 1])
        if seg.stage == "locomotion":
            full = sk.to_frame(np.array([[[*seg.pelvis_goal, 0.0]]]), origin, yaw)[0, 0, :2]
            goal = item["pelvis_goal"].double().numpy()
            assert item["has_pelvis_goal"] and np.linalg.norm(goal) <= 0.8 + 1e-6
            np.testing.assert_allclose(goal, full * min(1.0, 0.8 / np.linalg.norm(full)), atol=1e-5)
            n_far += np.linalg.norm(full) > 0.8
            assert not item["has_hand_goal"] and not item["hand_goal"].any()
        elif seg.stage == "hand_held":
            assert not item["has_pelvis_goal"] and not item["has_hand_goal"]
            assert not item["pelvis_goal"].any() and not item["hand_goal"].any()
        else:
            full = sk.to_frame(np.array([[seg.hand_goal]]), origin, yaw)[0, 0]
            assert item["has_hand_goal"] and not item["has_pelvis_goal"]
            np.testing.assert_allclose(item["hand_goal"].double().numpy(), full, atol=1e-5)
    assert n_far > 10  # the clamp was exercised


def test_voxels_see_the_table_and_the_box(world, plain):
    # a wave window: pelvis at (0.6, 1.2), heading 0; the table top (z 0.71..0.75) spans x 1.0..2.2, y 0.8..1.6
    (i,) = np.flatnonzero((plain.index[:, 2] == 1) & (plain.index[:, 1] == 120))
    i = int(i)
    v = plain[i]["voxels"].numpy().astype(bool)
    spec = SPEC.grid
    c = (np.arange(32) + 0.5) * spec.size / 32 - spec.size / 2  # cell centre offsets, m
    z = spec.z_range[0] + (np.arange(32) + 0.5) * (spec.z_range[1] - spec.z_range[0]) / 32
    (k_top,) = np.flatnonzero((z > 0.71) & (z < 0.75))
    top = v[k_top]
    in_x, in_y = 0.6 + c > 1.02, np.abs(c) < 0.38
    assert top[np.ix_(in_x, in_y)].all()
    assert not top[0.6 + c < 0.98].any()  # free in front of the table, and behind the character
    k_low = int(np.argmin(np.abs(z - 0.3)))
    assert v[k_low, 27, 25] and v[k_low, 27, 6]  # the two front legs at (1.05, 1.2 +- 0.35)
    assert not v[k_low, 27, 16] and not v[k_low, :26].any()  # between the legs, and nearer
    np.testing.assert_array_equal(v[32:], v[:32])  # hand-held: the predictive grid copies the current one

    # the reach: the box where the corpus puts it (not where the file does), in both grids
    corpus = plain.corpus
    for i in np.flatnonzero(plain.index[:, 2] == 2)[::10]:
        s, start, _ = plain.index[i]
        v = plain[int(i)]["voxels"].numpy().astype(bool)
        origin, yaw = sk.canonical_transform(corpus.sequences[s].joints[start: start + 1])
        bx, by, _ = sk.to_frame(BOX_AT[None, None], origin, yaw)[0, 0]
        cell = lambda q: int(np.floor((q + 0.6) / 0.0375))
        k_box = int(np.argmin(np.abs(z - 0.6)))
        assert v[k_box, cell(bx), cell(by)]
        assert v[32 + k_box, 15:17, 15:17].all()  # predictive grid centred on the hand goal (the box)
    # after the reach moved it, a sequence that does not move the box sees it where the file puts it
    (stand,) = np.flatnonzero((plain.index[:, 0] == 2) & (plain.index[:, 1] == 0))
    v = plain[int(stand)]["voxels"].numpy().astype(bool)
    assert v[:3, 26, 15:17].all() and not v[:3, 20:23, 10:22].any()  # box at canonical (0.4, 0), z 0..0.2
    scene = load_scene(str(corpus.sequences[1].scene))
    grids = CorpusWindows(corpus, normalize=False, grids={corpus.sequences[1].scene: scene.grid()})
    bare = grids[int(np.flatnonzero(plain.index[:, 2] == 2)[0])]["voxels"]
    assert bare.sum() < plain[int(np.flatnonzero(plain.index[:, 2] == 2)[0])]["voxels"].sum()  # no box on a bare grid


def test_mirroring(world, plain, normed):
    mirrored = CorpusWindows(world[False], mirror=True, seed=0)
    flags = np.array([bool(mirrored[i]["mirrored"]) for i in range(len(mirrored))])
    assert 0.35 < flags.mean() < 0.65
    for i in range(0, len(mirrored), 5):
        a, b = normed[i], mirrored[i]
        _equal(b, mirror_item(a) if flags[i] else a, atol=1e-6)
        _equal(mirror_item(mirror_item(a)), a)
    i = int(np.flatnonzero(flags)[0])
    a, b = plain[i], mirror_item(plain[i])
    m, ma = b["motion"].double().numpy(), a["motion"].double().numpy()
    assert abs(sk.heading(m[0])) < 1e-6 and abs(m[0, sk.PELVIS, 1]) < 1e-7
    np.testing.assert_allclose(m[:, J["right_wrist"]], ma[:, J["left_wrist"]] * FLIP, atol=0)
    np.testing.assert_allclose(m[:, J["left_index1"]], ma[:, J["right_index1"]] * FLIP, atol=0)
    torch.testing.assert_close(b["voxels"], a["voxels"].flip(-1))
    assert swap_sides("Wave your LEFT hand, the left one; right?") == "Wave your RIGHT hand, the right one; left?"
    # other epochs draw other coins
    mirrored.set_epoch(1)
    assert np.any([bool(mirrored[i]["mirrored"]) != flags[i] for i in range(40)])


def test_mirrored_item_is_an_item_of_the_mirrored_world(world, plain):
    other = CorpusWindows(world[True], normalize=False)
    np.testing.assert_array_equal(other.index, plain.index)
    for i in range(0, len(plain), 3):
        a, b = mirror_item(plain[i]), other[i]
        torch.testing.assert_close(a["voxels"], b["voxels"], atol=0, rtol=0)
        _equal(a | {"mirrored": b["mirrored"]}, b, atol=2e-5)


def test_dataloader_batches(plain):
    batch = next(iter(DataLoader(plain, batch_size=8, shuffle=True, num_workers=0)))
    assert batch["motion"].shape == (8, 16, 28, 3) and batch["voxels"].shape == (8, 64, 32, 32)
    assert batch["progress"].shape == (8,) and batch["stage_end"].dtype == torch.float32
    assert isinstance(batch["text"], list) and len(batch["text"]) == 8
    back = mirror_item(mirror_item(batch))
    assert torch.equal(back["motion"], batch["motion"]) and back["text"] == batch["text"]


def test_path_locomotion_goal_matches_the_stage_goal_in_the_open(world):
    """WindowSpec(locomotion_goal="path"): on a free straight walk the rollout's steering point is
    the stage goal's direction and length, and other stages keep their goals."""
    stage = CorpusWindows(world[False], normalize=False)
    path = CorpusWindows(world[False], WindowSpec(locomotion_goal="path"), normalize=False)
    seen = 0
    for i in range(0, len(stage), 7):
        a, b = stage[i], path[i]
        if STAGES[int(a["stage"])] == "locomotion":
            seen += 1
            torch.testing.assert_close(b["pelvis_goal"], a["pelvis_goal"], atol=0.06, rtol=0.0)
        else:
            torch.testing.assert_close(b["pelvis_goal"], a["pelvis_goal"])
        torch.testing.assert_close(b["motion"], a["motion"])
    assert seen > 0
    with pytest.raises(ValueError, match="locomotion_goal"):
        WindowSpec(locomotion_goal="straight")
