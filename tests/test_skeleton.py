import numpy as np
import pytest

from hsi_sim import skeleton as sk


def test_layout_is_consistent():
    assert sk.NUM_JOINTS == 28 and len(sk.PARENTS) == 28 and len(sk.SMPLX_INDEX) == 28
    assert all(p < i for i, p in enumerate(sk.PARENTS) if i > 0), "parents precede children"
    assert sk.SMPLX_INDEX[22:] == (23, 24, 25, 34, 40, 49)
    assert [sk.NAMES[i] for i in sk.INDEX_FINGERS] == ["left_index1", "right_index1"]
    assert all(sk.MIRROR[sk.MIRROR[i]] == i for i in range(28))
    assert sk.NAMES[sk.MIRROR[sk.INDEX["left_wrist"]]] == "right_wrist"
    assert sk.PARENTS[sk.INDEX["left_eye"]] == sk.INDEX["head"]
    assert sk.PARENTS[sk.INDEX["right_ring1"]] == sk.INDEX["right_wrist"]


def test_heading_of_rest_pose_and_turned(humanoid):
    rest = humanoid.shape.rest
    assert sk.heading(rest) == pytest.approx(0.0, abs=1e-12)  # faces +x
    for angle in (0.5, -2.0, 3.0):
        turned = rest @ sk.yaw_matrix(angle).T
        assert sk.heading(turned) == pytest.approx(angle, abs=1e-9)


def test_canonicalize_round_trip_batched(fk_motion, rng):
    _, joints = fk_motion
    windows = joints[:320].reshape(20, 16, 28, 3)
    windows = windows @ sk.yaw_matrix(rng.uniform(-3, 3)).T + np.array([2.0, -1.0, 0.0])
    canon, origin, yaw = sk.canonicalize(windows)
    assert canon.shape == windows.shape and origin.shape == (20, 3) and yaw.shape == (20,)
    np.testing.assert_allclose(canon[:, 0, sk.PELVIS, :2], 0.0, atol=1e-12)
    np.testing.assert_allclose(canon[:, 0, sk.PELVIS, 2], windows[:, 0, sk.PELVIS, 2])  # height absolute
    np.testing.assert_allclose(sk.heading(canon[:, 0]), 0.0, atol=1e-12)
    np.testing.assert_allclose(sk.uncanonicalize(canon, origin, yaw), windows, atol=1e-12)
    one, o1, y1 = sk.canonicalize(windows[3])
    np.testing.assert_allclose(one, canon[3], atol=1e-12)


@pytest.mark.parametrize("bad, match", [
    (np.zeros((4, 27, 3)), "shape"),
    (np.zeros(3), "shape"),
    (np.full((2, 28, 3), np.nan), "NaN"),
    (np.full((2, 28, 3), np.inf), "NaN or infinite"),
])
def test_check_joints_rejects_bad_input(bad, match):
    with pytest.raises(ValueError, match=match):
        sk.check_joints(bad)


def test_fit_skeleton_restores_bones_and_rigid_groups_and_keeps_contacts(fk_motion, rng):
    _, joints = fk_motion
    poses = joints[:60]
    rest = poses[0]
    edges = sk.edge_lengths(rest)
    np.testing.assert_allclose(sk.edge_lengths(poses), np.broadcast_to(edges, (60, len(sk.EDGES))), atol=1e-9)  # FK
    assert np.abs(sk.fit_skeleton(poses, rest) - poses).max() < 1e-9  # a pose of this skeleton stays as it is
    noisy = poses + rng.normal(0.0, 0.01, poses.shape)  # 1 cm per joint: bones off by ~1.4 cm
    assert (sk.bone_lengths(noisy).std(axis=0) * 1e3).max() > 8.0
    fitted = sk.fit_skeleton(noisy, rest)
    # every bone at its length, and the hands, chest, pelvis and head in their shape (the sibling pairs)
    np.testing.assert_allclose(sk.edge_lengths(fitted), np.broadcast_to(edges, (60, len(sk.EDGES))), atol=1e-9)
    for b, kids in sk.RIGID_GROUPS:  # a group's shape up to a rotation: its offsets' Gram matrix
        off, off0 = fitted[:, list(kids)] - fitted[:, b, None], rest[list(kids)] - rest[b]
        np.testing.assert_allclose(off @ np.swapaxes(off, 1, 2), np.broadcast_to(off0 @ off0.T, (60,) + (len(kids),) * 2),
                                   atol=1e-9)
    moved = np.linalg.norm(fitted - noisy, axis=-1)
    assert moved.mean() < 0.02  # about the noise, not more
    contacts = list(sk.INDEX_FINGERS) + list(sk.ANKLES) + [sk.PELVIS]
    assert moved[:, contacts].mean() < moved[:, [sk.INDEX["left_elbow"], sk.INDEX["right_knee"]]].mean()
    np.testing.assert_allclose(sk.fit_skeleton(noisy[7], rest), fitted[7], atol=1e-9)  # one pose = batched
    feet = list(sk.FEET)  # the lowest foot joint of each pose keeps its height (stretched legs miss the floor)
    np.testing.assert_allclose(fitted[:, feet, 2].min(axis=1), noisy[:, feet, 2].min(axis=1), atol=1e-9)
    free = sk.fit_skeleton(noisy, rest, keep_feet_height=False)
    assert np.abs(free[:, feet, 2].min(axis=1) - noisy[:, feet, 2].min(axis=1)).max() > 1e-3


def test_blend_poses_turns_bones_and_rigid_groups_without_bending_them(fk_motion):
    _, joints = fk_motion
    a, b = joints[0], joints[30] @ sk.yaw_matrix(0.8).T  # a turned body: bones rotate between the two
    w = np.linspace(0.0, 1.0, 7)[:, None, None]
    out = sk.blend_poses(a, b, w)
    np.testing.assert_allclose(out[0], a, atol=1e-12)
    np.testing.assert_allclose(out[-1], b, atol=1e-12)
    np.testing.assert_allclose(sk.bone_lengths(out), np.broadcast_to(sk.bone_lengths(a), (7, 27)), atol=1e-9)
    edges = sk.edge_lengths(a)  # the hands, chest, pelvis and head turn as one: their sibling pairs keep too
    np.testing.assert_allclose(sk.edge_lengths(out), np.broadcast_to(edges, (7, len(edges))), atol=1e-9)
    linear = (1 - w) * a + w * b
    assert (sk.bone_lengths(a) - sk.bone_lengths(linear[3])).max() > 0.005  # what the linear blend loses
    np.testing.assert_allclose(out[:, sk.PELVIS], linear[:, sk.PELVIS], atol=1e-12)
