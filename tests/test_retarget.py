import numpy as np
import pytest

from hsi_sim import skeleton as sk
from hsi_sim.humanoid.kinematics import forward_kinematics, normal_equations, position_jacobian
from hsi_sim.humanoid.model import Humanoid
from hsi_sim.humanoid.retarget import Retargeter, fit_shape, noise_level, retarget
from hsi_sim.humanoid.shape import BodyShape
from hsi_sim.rotations import rotation_angle


def test_normal_equations_match_the_jacobian(fk_motion, rng):
    _, joints = fk_motion
    j = joints[:4]
    e = rng.normal(size=j.shape)
    h, g = normal_equations(j, e)
    jac = position_jacobian(j)
    np.testing.assert_allclose(h, np.swapaxes(jac, 1, 2) @ jac, atol=1e-12)
    np.testing.assert_allclose(g, (np.swapaxes(jac, 1, 2) @ e.reshape(4, -1, 1))[..., 0], atol=1e-12)
    # finite differences: rotating the subtree of body b about its origin moves joints by J
    from hsi_sim.rotations import exp_map
    qpos = fk_motion[0][:1]
    hum = Humanoid()
    root, local = hum.qpos_to_pose(qpos)
    world, p0 = forward_kinematics(hum.shape.offsets, root, local)
    b, w = sk.INDEX["left_shoulder"], np.array([0.0, 1e-6, 2e-6])
    local2 = local.copy()
    local2[:, b] = local[:, b] @ exp_map(world[:, b].swapaxes(-1, -2) @ w)
    _, p1 = forward_kinematics(hum.shape.offsets, root, local2)
    pred = (position_jacobian(p0)[0][:, 3 + 3 * b: 6 + 3 * b] @ w).reshape(28, 3)
    np.testing.assert_allclose(p1[0] - p0[0], pred, atol=1e-11)


def test_fk_poses_are_recovered_below_1mm(humanoid, fk_motion):
    qpos, joints = fk_motion
    res = Retargeter(humanoid).solve(joints)
    assert res.qpos.shape == (400, humanoid.nq)
    assert res.mean_error_mm < 1.0
    assert np.percentile(res.error, 99) < 1e-3
    per_joint = res.per_joint_error_mm()
    assert set(per_joint) == set(sk.NAMES) and max(per_joint.values()) < 2.0
    np.testing.assert_allclose(humanoid.joints_from_qpos(res.qpos), res.joints, atol=1e-12)
    one = Retargeter(humanoid).solve(joints[10])  # a single pose (28, 3)
    assert one.qpos.shape == (1, humanoid.nq) and one.mean_error_mm < 1.0


def test_scale_fit_recovers_bone_lengths(humanoid, fk_motion):
    _, joints = fk_motion
    shape = fit_shape(joints * 1.03)
    np.testing.assert_allclose(shape.bone_lengths()[1:], 1.03 * humanoid.shape.bone_lengths()[1:], rtol=1e-9)
    assert shape.scale == pytest.approx(1.03, rel=1e-9)
    rng = np.random.default_rng(5)
    noisy = fit_shape(joints * 0.97 + rng.normal(0, 0.01, joints.shape))
    assert noisy.scale == pytest.approx(0.97, rel=0.02)


def test_noisy_scaled_poses_within_15mm_and_no_twist_flips(humanoid, fk_motion):
    qpos, joints = fk_motion
    rng = np.random.default_rng(1)
    truth = joints * 1.03
    noisy = truth + rng.normal(0.0, 0.01, joints.shape)
    assert noise_level(noisy) == pytest.approx(0.01, rel=0.15)
    assert noise_level(truth) < 1e-9
    res = retarget(noisy)
    assert np.linalg.norm(res.joints - truth, axis=-1).mean() < 0.015
    root, local = res.humanoid.qpos_to_pose(res.qpos)
    world, _ = forward_kinematics(res.humanoid.shape.offsets, root, local)
    jump = np.degrees(rotation_angle(np.swapaxes(world[:-1], -1, -2) @ world[1:]))
    # the clean motion turns any body by < 3 degrees per frame; no body may flip on noisy input
    assert jump.max() < 45.0, f"body rotation jumped {jump.max():.0f} deg in one frame"
    assert np.percentile(jump, 99) < 20.0


def test_joint_limits_hold(humanoid, fk_motion):
    _, joints = fk_motion
    bent = joints.copy()
    knee, ankle = sk.INDEX["left_knee"], sk.INDEX["left_ankle"]
    bent[:, ankle] = 2 * bent[:, knee] - bent[:, ankle]  # impossible: shin folded straight up
    res = Retargeter(humanoid).solve(bent)
    _, local = humanoid.qpos_to_pose(res.qpos)
    assert np.all(rotation_angle(local[:, 1:]) <= humanoid.limits[1:] + 1e-9)


@pytest.mark.parametrize("bad, match", [
    (np.zeros((5, 22, 3)), "shape"),
    (np.full((3, 28, 3), np.nan), "NaN"),
])
def test_bad_joint_input_is_refused(bad, match):
    with pytest.raises(ValueError, match=match):
        retarget(bad)


def test_coincident_joints_are_refused():
    with pytest.raises(ValueError, match="zero length"):
        fit_shape(np.zeros((3, 28, 3)))


def test_shape_from_real_clip_is_human_sized():
    from hsi_sim.mocap import load_clip, mocap_root

    root = mocap_root()
    if root is None:
        pytest.skip("motion data not found (HSI_SIM_MOCAP)")
    clip = load_clip(root / "bandai-namco/dataset-2/data/dataset-2_walk_normal_001.bvh")[:90]
    res = retarget(clip)
    assert 1.4 < res.humanoid.shape.height < 1.95
    assert res.mean_error_mm < 15.0
    assert isinstance(res.humanoid.shape, BodyShape)


def test_weighted_normal_equations_match_the_weighted_jacobian(fk_motion, rng):
    _, joints = fk_motion
    j = joints[:3]
    e = rng.normal(size=j.shape)
    w = rng.uniform(0.5, 30.0, size=(3, 28))
    h, g = normal_equations(j, e, w)
    jac = position_jacobian(j)
    big = np.repeat(w, 3, axis=1)[..., None]  # one weight per coordinate row of J
    np.testing.assert_allclose(h, np.swapaxes(jac, 1, 2) @ (big * jac), atol=1e-9)
    np.testing.assert_allclose(g, (np.swapaxes(jac, 1, 2) @ (big * e.reshape(3, -1, 1)))[..., 0], atol=1e-9)


def test_weighting_a_joint_pulls_the_fit_onto_it(fk_motion, rng):
    """Noisy targets: a weighted index knuckle ends much closer to its target than unweighted."""
    _, joints = fk_motion
    noisy = joints[:60] + rng.normal(scale=0.02, size=joints[:60].shape)
    k = sk.INDEX["right_index1"]
    plain = Retargeter().solve(noisy)
    w = np.ones((60, 28))
    w[:, k] = 30.0
    weighted = Retargeter().solve(noisy, w, rounds=1)
    err = lambda fit: np.linalg.norm(fit.joints[:, k] - noisy[:, k], axis=-1).mean()  # noqa: E731
    assert err(weighted) < 0.5 * err(plain)


def test_a_body_at_its_joint_limit_is_held_so_the_others_reach(humanoid):
    """A straight arm 12 cm beyond where the chest puts its shoulder: the collar alone would need more
    than its 40° limit. Refinement steps that keep pushing the clamped collar stall 1 cm short; holding
    it once it is at its limit lets the spine take the knuckle there."""
    rest = humanoid.shape.rest
    arm = [sk.INDEX[f"left_{n}"] for n in ("shoulder", "elbow", "wrist", "index1", "ring1")]
    forward = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # the left arm turned from +y to +x
    targets = rest.copy()
    targets[arm] = rest[arm[0]] + (rest[arm] - rest[arm[0]]) @ forward.T + [0.12, 0.0, 0.0]
    k = sk.INDEX["left_index1"]
    w = np.ones((1, 28))
    w[:, k] = 30.0
    errors = {}
    for damping in (Retargeter.AT_LIMIT_DAMPING, 0.0):
        r = Retargeter(humanoid)
        r.AT_LIMIT_DAMPING = damping
        fit = r.solve(targets[None], w, rounds=1)
        _, local = humanoid.qpos_to_pose(fit.qpos)
        assert rotation_angle(local[0, sk.INDEX["left_collar"]]) <= humanoid.limits[sk.INDEX["left_collar"]] + 1e-9
        errors[damping] = float(np.linalg.norm(fit.joints[0, k] - targets[k]))
    assert errors[Retargeter.AT_LIMIT_DAMPING] < 0.004 < 0.008 < errors[0.0]
