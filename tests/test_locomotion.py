"""Locomotion by motion matching on real mocap: proportions, path following, stop, feet, speed.

Tests that need the Bandai-Namco clips skip when the mocap folder is missing."""

from __future__ import annotations

import time

import numpy as np
import pytest

from hsi_sim import skeleton as sk
from hsi_sim.checks.metrics import foot_sliding
from hsi_sim.humanoid.kinematics import forward_kinematics
from hsi_sim.humanoid.shape import BodyShape
from hsi_sim.paths import mocap_root

L_PATH = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 2.0]])
BONES = np.array(sk.PARENTS[1:])


def _walks_dir():
    root = mocap_root()
    if root is None or not (root / "bandai-namco" / "dataset-2" / "data").is_dir():
        pytest.skip("mocap folder not found (set HSI_SIM_MOCAP or provide ../shared/mocap)")
    return root / "bandai-namco" / "dataset-2" / "data"


def _bone_lengths(joints: np.ndarray) -> np.ndarray:
    return np.linalg.norm(joints[:, 1:] - joints[:, BONES], axis=-1)


def _distance_to_path(xy: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Distance (N,) of points (N, 2) to the polyline ``path`` (K, 2)."""
    a, ab = path[:-1], np.diff(path, axis=0)
    t = np.clip(np.einsum("nkj,kj->nk", xy[:, None] - a, ab) / np.sum(ab * ab, axis=1), 0.0, 1.0)
    return np.linalg.norm(xy[:, None] - (a + t[..., None] * ab), axis=-1).min(axis=1)


@pytest.fixture(scope="module")
def db():
    _walks_dir()
    from hsi_sim.corpus.locomotion import LocomotionDatabase

    return LocomotionDatabase.build()


@pytest.fixture(scope="module")
def walk(db):
    from hsi_sim.corpus.locomotion import synthesize_walk

    return synthesize_walk(db, L_PATH, speed=1.1, rng=np.random.default_rng(0))


# -- without data ------------------------------------------------------------------------------------
def test_mirror_image_is_a_motion_of_the_same_body(humanoid, fk_motion) -> None:
    from hsi_sim.corpus.locomotion import _mirror

    qpos, joints = fk_motion
    root, local = humanoid.qpos_to_pose(qpos)
    _, mirrored = forward_kinematics(BodyShape.default().offsets, *_mirror(root, local))
    expected = joints[:, list(sk.MIRROR)] * np.array([1.0, -1.0, 1.0])
    assert np.abs(mirrored - expected).max() < 1e-9


def test_two_bone_ik_keeps_lengths_and_reaches(rng) -> None:
    from hsi_sim.corpus.locomotion import _two_bone

    hip = rng.normal(size=(200, 3))
    target = hip + rng.normal(size=(200, 3)) * 0.4
    pole = rng.normal(size=(200, 3))
    knee, ankle = _two_bone(hip, target, pole, 0.4, 0.42)
    assert np.allclose(np.linalg.norm(knee - hip, axis=1), 0.4)
    assert np.allclose(np.linalg.norm(ankle - knee, axis=1), 0.42)
    reachable = np.linalg.norm(target - hip, axis=1) < 0.8
    assert np.abs(ankle - target)[reachable].max() < 1e-9
    u = (ankle - hip) / np.linalg.norm(ankle - hip, axis=1, keepdims=True)
    off_line = (knee - hip) - np.sum((knee - hip) * u, axis=1, keepdims=True) * u
    assert np.all(np.sum(off_line * pole, axis=1) > 0)  # the knee bends toward the pole


# -- proportions -------------------------------------------------------------------------------------
def test_normalized_clip_has_the_default_body_on_the_floor() -> None:
    from hsi_sim.corpus.proportions import FLOOR_PERCENTILE, normalize_clip
    from hsi_sim.mocap import load_clip

    clip = load_clip(_walks_dir() / "dataset-2_walk-turn-left_normal_001.bvh")
    out = normalize_clip(clip)
    default = BodyShape.default()
    assert out.shape == clip.shape
    assert np.abs(_bone_lengths(out) - default.bone_lengths()[1:]).max() < 1e-3
    lowest = np.percentile(out[:, list(sk.FEET), 2].min(axis=1), FLOOR_PERCENTILE)
    assert lowest == pytest.approx(default.rest[list(sk.TOES), 2].mean(), abs=1e-6)
    stance_ankle = np.percentile(out[:, list(sk.ANKLES), 2], 10)
    assert abs(stance_ankle - default.rest[sk.ANKLES[0], 2]) < 0.02  # flat feet as in the rest pose
    travel = np.linalg.norm(out[-1, 0, :2] - out[0, 0, :2]) / np.linalg.norm(clip[-1, 0, :2] - clip[0, 0, :2])
    assert 0.8 < travel < 1.25  # root scaled by a leg-length ratio, not moved


# -- the L-shaped walk -------------------------------------------------------------------------------
def test_walk_reaches_the_goal_along_the_path(walk) -> None:
    pelvis = walk.joints[:, sk.PELVIS, :2]
    assert walk.motion_type == "walk" and "dataset-2_walk" in walk.source
    assert np.linalg.norm(pelvis[-1] - L_PATH[-1]) < 0.3
    assert _distance_to_path(pelvis, L_PATH).max() < 0.35
    start, arrive = walk.events["start_walk"], walk.events["arrive"]
    assert 0 < start < arrive < walk.frames
    assert np.linalg.norm(pelvis[arrive] - L_PATH[-1]) <= 0.15
    assert np.all(np.linalg.norm(pelvis[:arrive] - L_PATH[-1], axis=1) > 0.15)
    still = np.linalg.norm(np.diff(pelvis[-8:], axis=0), axis=1) * 30.0
    assert still.max() < 0.05  # it stopped


def test_walk_speed_and_heading_are_human(walk) -> None:
    pelvis = walk.joints[:, sk.PELVIS, :2]
    mid = slice(walk.events["start_walk"] + 30, walk.events["arrive"] - 30)
    speed = np.linalg.norm(pelvis[10:] - pelvis[:-10], axis=1) * 3.0  # m/s over 1/3 s
    assert 0.5 <= speed[mid].min() and speed[mid].max() <= 1.8
    heading = sk.heading(walk.joints)
    checked = 0
    for a, b in zip(L_PATH[:-1], L_PATH[1:]):
        d = b - a
        u = d / np.linalg.norm(d)
        along = (pelvis - a) @ u
        inside = (along > 0.6) & (along < np.linalg.norm(d) - 0.6) & (_distance_to_path(pelvis, L_PATH) < 0.35)
        err = np.abs((heading[inside] - np.arctan2(d[1], d[0]) + np.pi) % (2 * np.pi) - np.pi)
        assert np.degrees(err).max() < 30.0
        checked += int(inside.sum())
    assert checked > 30


def test_walk_keeps_one_body_and_feet_on_the_floor(walk) -> None:
    assert np.abs(_bone_lengths(walk.joints) - BodyShape.default().bone_lengths()[1:]).max() < 1e-3
    lowest = walk.joints[:, list(sk.FEET), 2].min(axis=1)
    assert lowest.min() > -0.01 and lowest.max() < 0.06
    assert np.median(lowest) < 0.04


def test_foot_sliding_is_at_the_level_of_the_source_clips(walk) -> None:
    from hsi_sim.corpus.proportions import normalize_clip
    from hsi_sim.mocap import load_clip

    folder = _walks_dir().parents[1]
    names = sorted({n.strip().removesuffix(" (mirrored)") for n in walk.source.split(",")})
    paths = [next(folder.glob(f"dataset-*/data/{n}.bvh")) for n in names]
    source = np.mean([foot_sliding(normalize_clip(load_clip(p)))["foot_sliding_cm"] for p in paths])
    ours = foot_sliding(walk.joints)["foot_sliding_cm"]
    print(f"foot sliding: walk {ours:.4f} cm/frame, its {len(paths)} source clips {source:.4f}")
    assert ours <= 1.5 * source


# -- behaviour -----------------------------------------------------------------------------------
def test_rng_varies_the_walk_and_a_seed_repeats_it(db) -> None:
    from hsi_sim.corpus.locomotion import synthesize_walk

    a = synthesize_walk(db, L_PATH, rng=np.random.default_rng(7)).joints
    b = synthesize_walk(db, L_PATH, rng=np.random.default_rng(7)).joints
    c = synthesize_walk(db, L_PATH, rng=np.random.default_rng(8)).joints
    assert a.shape == b.shape and np.array_equal(a, b)
    assert a.shape != c.shape or np.abs(a - c).max() > 0.05
    assert np.array_equal(synthesize_walk(db, L_PATH).joints, synthesize_walk(db, L_PATH).joints)


def test_walk_without_a_stop_ends_walking_at_the_goal(db) -> None:
    from hsi_sim.corpus.locomotion import synthesize_walk

    piece = synthesize_walk(db, np.array([[0.0, 0.0], [2.5, 1.0]]), speed=1.4, stop_at_end=False)
    pelvis = piece.joints[:, sk.PELVIS, :2]
    assert np.linalg.norm(pelvis[-1] - [2.5, 1.0]) < 0.3
    assert np.linalg.norm(pelvis[-1] - pelvis[-11]) * 3.0 > 0.7  # still walking
    assert piece.events["arrive"] >= piece.frames - 5


def test_bad_requests_are_refused(db) -> None:
    from hsi_sim.corpus.locomotion import synthesize_walk

    with pytest.raises(ValueError, match="speed"):
        synthesize_walk(db, L_PATH, speed=2.5)
    with pytest.raises(ValueError, match="two distinct points"):
        synthesize_walk(db, np.array([[1.0, 1.0], [1.0, 1.0]]))


def test_database_cache_round_trip(tmp_path) -> None:
    from hsi_sim.corpus.locomotion import LocomotionDatabase

    folder = _walks_dir()
    clips = [folder / "dataset-2_walk_normal_001.bvh", folder / "dataset-2_walk-turn-right_normal_002.bvh"]
    file = tmp_path / "walks.npz"
    built = LocomotionDatabase.build(clips, cache=file)
    assert file.is_file() and len(built.names) == 4 and len(built.idle) == 2
    loaded = LocomotionDatabase.build(clips, cache=file)
    assert np.array_equal(built.features, loaded.features) and list(built.names) == list(loaded.names)
    assert np.array_equal(built.twin, [1, 0, 3, 2])


def test_ten_second_walk_runtime(db) -> None:
    from hsi_sim.corpus.locomotion import synthesize_walk

    path = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [0.5, 3.0]])  # 10.5 m
    synthesize_walk(db, path[:2])  # warm-up
    t0 = time.perf_counter()
    piece = synthesize_walk(db, path, rng=np.random.default_rng(1))
    seconds = time.perf_counter() - t0
    print(f"{piece.frames / 30:.1f} s walk synthesized in {seconds:.3f} s")
    assert piece.frames >= 300
