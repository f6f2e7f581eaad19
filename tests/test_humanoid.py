import mujoco
import numpy as np
import pytest

from hsi_sim import skeleton as sk
from hsi_sim.humanoid.mjcf import GEOM_GROUP, attach_humanoid, build_humanoid_spec
from hsi_sim.humanoid.model import Humanoid
from hsi_sim.humanoid.placement import scene_qpos_index
from hsi_sim.humanoid.shape import BodyShape
from hsi_sim.scene.room import HUMANOID_PREFIX, build_room, room_with_humanoid


def test_compiles_alone_with_tree_limits_and_mass(humanoid):
    m = humanoid.model
    assert m.nbody == 23 and m.nq == 7 + 4 * 21 and m.nv == 6 + 3 * 21 and m.nsite == 28
    assert np.all(m.body_mass[1:] > 0), "every moving body has mass"
    assert 50.0 < m.body_mass.sum() < 90.0
    assert np.all(m.geom_group == GEOM_GROUP)
    balls = m.jnt_type == mujoco.mjtJoint.mjJNT_BALL
    assert balls.sum() == 21 and np.all(m.jnt_limited[balls]) and np.all(m.jnt_range[balls, 1] > 0)
    for j in range(1, 22):  # SMPL tree: each body's parent is the body of the parent joint
        b = m.body(sk.NAMES[j])
        assert m.body(b.parentid[0]).name == sk.NAMES[sk.PARENTS[j]]
    eye, index = m.site("left_eye"), m.site("left_index1")
    assert m.body(eye.bodyid[0]).name == "head" and m.body(index.bodyid[0]).name == "left_wrist"


def test_standing_height_is_about_170cm(humanoid):
    d = mujoco.MjData(humanoid.model)
    d.qpos[:] = humanoid.rest_qpos()
    mujoco.mj_forward(humanoid.model, d)
    head = humanoid.model.geom("head_geom").id
    top = d.geom_xpos[head][2] + humanoid.model.geom_size[head][2]
    assert top == pytest.approx(1.70, abs=0.02)
    assert humanoid.shape.height == pytest.approx(1.70, abs=1e-9)
    feet = [humanoid.model.geom(n + "_geom").id for n in ("left_ankle", "right_foot")]
    bottoms = [d.geom_xpos[g][2] - humanoid.model.geom_size[g][2] for g in feet]
    np.testing.assert_allclose(bottoms, 0.0, atol=2e-3)  # soles on the floor


def test_numpy_fk_matches_mujoco_sites(humanoid, fk_motion):
    qpos, joints = fk_motion
    d = mujoco.MjData(humanoid.model)
    for t in (0, 150, 399):
        d.qpos[:] = qpos[t]
        mujoco.mj_kinematics(humanoid.model, d)
        np.testing.assert_allclose(d.site_xpos[humanoid.site_ids], joints[t], atol=1e-10)


def test_built_for_given_bone_lengths():
    base = BodyShape.default()
    lengths = base.bone_lengths() * np.linspace(0.9, 1.1, 28)
    shape = base.with_bone_lengths(lengths)
    np.testing.assert_allclose(shape.bone_lengths()[1:], lengths[1:], rtol=1e-12)
    h = Humanoid(shape)
    d = mujoco.MjData(h.model)
    d.qpos[:] = h.rest_qpos()
    mujoco.mj_kinematics(h.model, d)
    np.testing.assert_allclose(d.site_xpos[h.site_ids], shape.rest, atol=1e-12)
    big = Humanoid(base.scaled(1.1))
    assert big.model.body_mass.sum() > 1.25 * Humanoid().model.body_mass.sum()  # volume ~ 1.1^3
    with pytest.raises(ValueError, match="bone lengths"):
        base.with_bone_lengths(np.zeros(28))


def test_attaches_into_a_scene_with_prefix(humanoid):
    model, _ = room_with_humanoid()
    assert model.body(HUMANOID_PREFIX + "pelvis").id > 0
    assert model.site(HUMANOID_PREFIX + "right_index1").id >= 0
    idx = scene_qpos_index(model, humanoid, HUMANOID_PREFIX)
    d = mujoco.MjData(model)
    d.qpos[idx] = humanoid.rest_qpos()
    mujoco.mj_kinematics(model, d)
    sites = [model.site(HUMANOID_PREFIX + n).id for n in sk.NAMES]
    np.testing.assert_allclose(d.site_xpos[sites], humanoid.shape.rest, atol=1e-12)
    # a second humanoid under another prefix in any MjSpec scene
    spec = build_room(furnished=False)
    attach_humanoid(spec, prefix="a/")
    attach_humanoid(spec, BodyShape.default().scaled(0.9), prefix="b/")
    m2 = spec.compile()
    assert m2.nq == 2 * humanoid.nq
    with pytest.raises(ValueError, match="prefix"):
        scene_qpos_index(m2, humanoid, "c/")


def test_spec_is_mjspec_not_a_template():
    spec = build_humanoid_spec()
    assert isinstance(spec, mujoco.MjSpec)
    xml = spec.to_xml()
    assert "left_index1" in xml and 'type="ball"' in xml
