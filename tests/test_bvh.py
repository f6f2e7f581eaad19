"""BVH reader (exact FK on hand-made files, error messages) and the mapping of real mocap to 28 joints."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hsi_sim import skeleton as sk
from hsi_sim.mocap import bvh_to_joints, detect_rig, load_clip, mocap_root, read_bvh, resample
from hsi_sim.mocap.to_skeleton import BVH_TO_WORLD

# root (6 channels), a (3 channels, Z X Y order), b (6 channels on a non-root joint, Y X Z order)
TINY = """HIERARCHY
ROOT root
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT a
  {
    OFFSET 1 0 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT b
    {
      OFFSET 0 2 0
      CHANNELS 6 Xposition Yposition Zposition Yrotation Xrotation Zrotation
      End Site
      {
        OFFSET 0 0 1
      }
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0333333
1 2 3 0 0 0  0 0 0  0 2 0 0 0 0
0 0 0 90 0 0  90 90 0  0 3 0 90 0 0
"""


def write(tmp_path: Path, text: str, name: str = "clip.bvh") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_tiny_hierarchy(tmp_path: Path) -> None:
    m = read_bvh(write(tmp_path, TINY))
    assert m.names == ["root", "a", "b", "b_end"]
    assert [j.parent for j in m.joints] == [-1, 0, 1, 2]
    assert m.joints[3].channels == ()
    assert m.num_frames == 2 and m.channels.shape == (2, 15)
    assert m.fps == 30.0


def test_forward_kinematics_by_hand(tmp_path: Path) -> None:
    pos = read_bvh(write(tmp_path, TINY)).global_positions()
    # frame 0: no rotation; root at its position channels, b's position channels equal its offset
    np.testing.assert_allclose(pos[0], [[1, 2, 3], [2, 2, 3], [2, 4, 3], [2, 4, 4]], atol=1e-12)
    # frame 1: root Rz(90): a = Rz90 (1,0,0) = (0,1,0).  a: R = Rz90 Rx90 (Z X Y order), so
    # R_a = Rz90 Rz90 Rx90 globally.  b's position channels (0,3,0) replace its offset (0,2,0):
    # Rx90 (0,3,0) = (0,0,3), Rz180 leaves it -> b = (0,1,3).  b: Ry(90) (Y X Z order) maps the
    # end site (0,0,1) to (1,0,0); Rx90 keeps it; Rz180 -> (-1,0,0) -> end = (-1,1,3).
    np.testing.assert_allclose(pos[1], [[0, 0, 0], [0, 1, 0], [0, 1, 3], [-1, 1, 3]], atol=1e-12)


def test_rotation_order_is_honoured(tmp_path: Path) -> None:
    def child_position(order: str) -> np.ndarray:
        text = (
            "HIERARCHY\nROOT r\n{\n OFFSET 0 0 0\n CHANNELS 3 " + order + "\n"
            " End Site\n {\n  OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.01\n90 90 0\n"
        )
        return read_bvh(write(tmp_path, text, "order.bvh")).global_positions()[0, 1]

    # values (90, 90, 0) in the listed order: R = R1(90) R2(90) applied to (0, 1, 0)
    np.testing.assert_allclose(child_position("Zrotation Xrotation Yrotation"), [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(child_position("Xrotation Zrotation Yrotation"), [-1, 0, 0], atol=1e-12)


def test_global_rotations_are_rotations(tmp_path: Path) -> None:
    rot = read_bvh(write(tmp_path, TINY)).global_rotations()
    assert rot.shape == (2, 4, 3, 3)
    eye = np.broadcast_to(np.eye(3), rot.shape)
    np.testing.assert_allclose(rot @ np.swapaxes(rot, -1, -2), eye, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(rot), 1.0)


@pytest.mark.parametrize(
    ("broken", "message"),
    [
        (TINY.replace("MOTION", "MOTON"), "no MOTION section"),
        (TINY.replace("0 0 0 90 0 0  90 90 0", "0 0 0 90 0 0  90 90"),
         "motion row 1 has 14 values, expected 15"),
        (TINY.replace("Frames: 2", "Frames: 3"), "header says 3 frames but MOTION has 2 rows"),
        (TINY.replace("90 90 0  0 3 0", "90 abc 0  0 3 0"), "motion row 1 has a non-numeric value 'abc'"),
        (TINY.replace("90 90 0  0 3 0", "90 nan 0  0 3 0"), "motion row 1 has a non-finite value 'nan'"),
        (TINY.replace("CHANNELS 3 Zrotation", "CHANNELS 3 Wrotation"), "unknown channel 'Wrotation'"),
        (TINY.replace("Frame Time: 0.0333333", ""), "lacks 'Frames:' and 'Frame Time:'"),
        (TINY.replace("      }\n    }\n  }\n}", "      }\n    }\n  }\n"), "unclosed braces"),
    ],
)
def test_malformed_files_name_file_and_fault(tmp_path: Path, broken: str, message: str) -> None:
    path = write(tmp_path, broken, "broken_clip.bvh")
    with pytest.raises(ValueError, match="broken_clip.bvh") as err:
        read_bvh(path)
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_missing_file_raises_file_not_found(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        read_bvh(tmp_path / "nope.bvh")


def test_resample() -> None:
    ramp = np.arange(9.0)[:, None, None] * np.ones((1, 2, 3))
    down = resample(ramp, 120.0, 30.0)
    assert down.shape == (3, 2, 3)
    np.testing.assert_allclose(down[:, 0, 0], [0, 4, 8])
    np.testing.assert_allclose(resample(np.arange(3.0), 30.0, 60.0), [0, 0.5, 1, 1.5, 2])
    np.testing.assert_allclose(resample(np.arange(4.0), 30.0, 30.0), np.arange(4.0))


def test_unknown_skeleton_names_its_joints(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"unknown BVH skeleton.*root, a, b"):
        bvh_to_joints(read_bvh(write(tmp_path, TINY)))
    with pytest.raises(ValueError, match=r"clip\.bvh: unknown BVH skeleton"):
        load_clip(write(tmp_path, TINY))


def test_mocap_root_from_env(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HSI_SIM_MOCAP", str(tmp_path))
    assert mocap_root() == tmp_path.resolve()
    monkeypatch.setenv("HSI_SIM_MOCAP", str(tmp_path / "absent"))
    assert mocap_root() is None


def test_bvh_to_world_is_a_proper_rotation() -> None:
    np.testing.assert_allclose(BVH_TO_WORLD @ BVH_TO_WORLD.T, np.eye(3))
    assert np.isclose(np.linalg.det(BVH_TO_WORLD), 1.0)
    np.testing.assert_allclose(BVH_TO_WORLD @ [0, 1, 0], [0, 0, 1])  # y up -> z up
    np.testing.assert_allclose(BVH_TO_WORLD @ [0, 0, 1], [1, 0, 0])  # rest facing +z -> +x


# ---------------------------------------------------------------- real data (skipped when absent)

BN_WALK = "bandai-namco/dataset-1/data/dataset-1_walk_normal_001.bvh"
CMU_SIT = "cmu/113_15.bvh"


def real(rel: str) -> Path:
    root = mocap_root()
    if root is None:
        pytest.skip("mocap folder not found (set HSI_SIM_MOCAP or provide ../shared/mocap)")
    path = root / rel
    if not path.exists():
        pytest.skip(f"{path} not present")
    return path


def bn_files(step: int = 1) -> list[Path]:
    real(BN_WALK)
    return sorted((mocap_root() / "bandai-namco").glob("dataset-*/data/*.bvh"))[::step]


def facing(joints: np.ndarray) -> np.ndarray:
    """Unit horizontal facing (..., 3) from skeleton.heading."""
    h = sk.heading(joints)
    return np.stack([np.cos(h), np.sin(h), np.zeros_like(h)], axis=-1)


def upright(joints: np.ndarray) -> np.ndarray:
    """Frames whose pelvis -> neck direction is within 30 degrees of vertical."""
    trunk = joints[:, sk.INDEX["neck"]] - joints[:, sk.PELVIS]
    return trunk[:, 2] > np.cos(np.deg2rad(30)) * np.linalg.norm(trunk, axis=1)


def hanging(joints: np.ndarray, k: int) -> np.ndarray:
    """Upright frames whose forearm ``k`` (0 left, 1 right) points within 25 degrees of down."""
    elbow, wrist = (sk.INDEX["left_elbow"], sk.INDEX["right_elbow"])[k], sk.HANDS[k]
    fa = joints[:, wrist] - joints[:, elbow]
    return upright(joints) & (-fa[:, 2] > np.cos(np.deg2rad(25)) * np.linalg.norm(fa, axis=1))


def test_all_real_files_parse() -> None:
    files = bn_files() + sorted(real(CMU_SIT).parent.glob("*.bvh"))
    assert len(files) >= 600
    for path in files:
        m = read_bvh(path)
        assert m.num_frames > 0 and np.all(np.isfinite(m.channels))


@pytest.mark.parametrize(("rel", "rig"), [(BN_WALK, "bandai-namco"), (CMU_SIT, "cmu")])
def test_real_clip_plausible(rel: str, rig: str) -> None:
    path = real(rel)
    motion = read_bvh(path)
    assert detect_rig(motion) == rig
    j = load_clip(path)
    assert j.dtype == np.float64 and j.ndim == 3 and j.shape[1:] == (28, 3)
    assert np.all(np.isfinite(j))
    if rig == "cmu":  # frame 0 (T-pose) dropped, then 120 -> 30 fps
        assert abs(len(j) - (motion.num_frames - 1) / 4) <= 1
    else:
        assert len(j) == motion.num_frames

    first = j[0]  # both clips start standing
    z = first[:, 2]
    assert 0.8 <= z[sk.PELVIS] <= 1.1
    assert z[sk.INDEX["head"]] > z[sk.INDEX["left_shoulder"]] > z[sk.PELVIS]
    assert z[sk.INDEX["head"]] > z[sk.INDEX["right_shoulder"]] > z[sk.PELVIS]
    assert z[sk.INDEX["neck"]] > z[sk.INDEX["spine3"]] > z[sk.INDEX["spine2"]] > z[sk.INDEX["spine1"]] > z[0]

    feet_z = j[:, list(sk.FEET), 2]
    assert abs(feet_z.min()) < 0.03
    assert np.isclose(np.percentile(feet_z.min(axis=1), 5), 0.02)

    rigid = [("left_hip", "left_knee"), ("left_knee", "left_ankle"), ("right_hip", "right_knee"),
             ("right_knee", "right_ankle"), ("left_ankle", "left_foot"), ("left_shoulder", "left_elbow"),
             ("left_elbow", "left_wrist"), ("right_elbow", "right_wrist"), ("pelvis", "left_hip"),
             ("head", "left_eye"), ("left_wrist", "left_index1"), ("right_wrist", "right_ring1")]
    for a, b in rigid:
        length = np.linalg.norm(j[:, sk.INDEX[a]] - j[:, sk.INDEX[b]], axis=1)
        assert length.std() < 1e-3, (a, b, length.std())
    thigh = np.linalg.norm(first[sk.INDEX["left_hip"]] - first[sk.INDEX["left_knee"]])
    assert 0.3 < thigh < 0.5


@pytest.mark.parametrize("rel", [BN_WALK, CMU_SIT, "cmu/79_38.bvh"])
def test_eyes_in_front_of_head(rel: str) -> None:
    j = load_clip(real(rel))
    first = j[0]
    head = first[sk.INDEX["head"]]
    left, right = first[sk.INDEX["left_eye"]], first[sk.INDEX["right_eye"]]
    fwd = facing(first)
    assert np.dot(0.5 * (left + right) - head, fwd) > 0.03
    assert 0.5 * (left + right)[2] > head[2]
    side = np.cross([0.0, 0.0, 1.0], fwd)  # the character's left
    assert np.dot(left - right, side) > 0.02  # 0.064 m apart; CMU 113_15 looks 50 deg to the right


def test_eyes_in_front_across_bandai_namco() -> None:
    """Per clip, the median eye offset along the facing over upright frames is forward."""
    ahead = []
    for path in bn_files(step=8):
        j = load_clip(path)
        keep = upright(j)
        eyes = j[keep][:, list(sk.EYES)].mean(axis=1) - j[keep, sk.INDEX["head"]]
        ahead.append(np.median(np.sum(eyes * facing(j[keep]), axis=1)) > 0.03)
    assert np.mean(ahead) > 0.95


def finger_geometry(j: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(wrist, index1, ring1) positions of hand ``k``."""
    return j[:, sk.HANDS[k]], j[:, sk.INDEX_FINGERS[k]], j[:, sk.RING_FINGERS[k]]


@pytest.mark.parametrize("rel", [BN_WALK, CMU_SIT])
def test_fingers_beyond_wrist_on_both_sides(rel: str) -> None:
    j = load_clip(real(rel))
    for k, elbow_name in enumerate(("left_elbow", "right_elbow")):
        elbow = j[:, sk.INDEX[elbow_name]]
        wrist, index, ring = finger_geometry(j, k)
        forearm = np.linalg.norm(wrist - elbow, axis=1)
        assert np.all(np.linalg.norm(index - elbow, axis=1) > forearm + 0.04)
        assert np.all(np.linalg.norm(ring - elbow, axis=1) > forearm + 0.04)
        # across the hand axis (wrist -> midpoint of index1 and ring1), index and ring lie opposite
        axis = 0.5 * (index + ring) - wrist
        axis /= np.linalg.norm(axis, axis=1, keepdims=True)
        off_i = (index - wrist) - np.sum((index - wrist) * axis, 1, keepdims=True) * axis
        off_r = (ring - wrist) - np.sum((ring - wrist) * axis, 1, keepdims=True) * axis
        assert np.all(np.sum(off_i * off_r, axis=1) < 0)


def test_index_on_thumb_side_cmu() -> None:
    """CMU has real thumbs: the index1 - ring1 direction points to the thumb's side."""
    path = real(CMU_SIT)
    motion = read_bvh(path)
    j = load_clip(path)
    raw = motion.global_positions()[1::4] @ BVH_TO_WORLD.T  # same frames as the 30 fps output
    assert len(raw) == len(j)
    for k, (hand, thumb) in enumerate((("LeftHand", "LThumb_end"), ("RightHand", "RThumb_end"))):
        thumb_dir = raw[:, motion.index(thumb)] - raw[:, motion.index(hand)]
        _, index, ring = finger_geometry(j, k)
        # the thumb has its own joint, so its direction varies a little against the hand's
        assert np.mean(np.sum((index - ring) * thumb_dir, axis=1) > 0) > 0.9


def test_index_on_thumb_side_bandai_namco() -> None:
    """No thumbs in Bandai-Namco: with a hanging forearm a relaxed thumb points forward, so the
    index1 - ring1 direction should too, in most clips."""
    votes = []
    for path in bn_files(step=8):
        j = load_clip(path)
        for k in range(2):
            keep = hanging(j, k)
            if keep.sum() >= 10:
                _, index, ring = finger_geometry(j[keep], k)
                votes.append(np.median(np.sum((index - ring) * facing(j[keep]), axis=1)) > 0)
    assert len(votes) > 50
    assert np.mean(votes) > 0.9
