import mujoco
import numpy as np
import pytest

from hsi_sim.errors import UserError
from hsi_sim.scene import format as fmt
from hsi_sim.scene import load_scene
from hsi_sim.scene.room import build_room


def _annotated_room() -> mujoco.MjSpec:
    spec = build_room()
    spec.add_text(name=fmt.ROOM_TYPE_TEXT, data="dining_room")
    spec.add_text(name=fmt.CATEGORY_PREFIX + "chair", data="chair")
    spec.body("chair").add_site(name="chair:sit", pos=[0.0, -0.05, 0.55], quat=[np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])
    spec.body("table").add_site(name="table:place_0", pos=[0.0, 0.0, 0.75], size=[0.5, 0.3, 0.001], type=mujoco.mjtGeom.mjGEOM_BOX)
    cup = spec.worldbody.add_body(name="mug_3", pos=[1.6, 1.2, 0.8])
    cup.add_freejoint()
    cup.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.04, 0.05, 0], mass=0.3, group=0)
    cup.add_site(name="mug_3:grasp", pos=[0.04, 0.0, 0.01])
    return spec


def test_semantic_index_and_welds():
    scene = load_scene(_annotated_room(), name="annotated")
    idx = scene.index
    assert idx.room_type == "dining_room"
    np.testing.assert_allclose(idx.bounds, [-3.0, -2.5, 3.0, 2.5])
    assert set(idx.objects) == {"table", "chair", "mug_3"}
    mug = scene.object("mug_3")
    assert mug.dynamic and mug.category == "mug" and not scene.object("table").dynamic
    assert idx.categories["mug"] == ["mug_3"]
    sit = scene.object("chair").anchor("sit")
    np.testing.assert_allclose(sit.pos, [1.6, 0.4, 0.55])
    assert sit.facing == pytest.approx(np.pi / 2)
    place = scene.object("table").anchor("place")
    assert place.pos[2] == pytest.approx(0.75) and place.size[0] == pytest.approx(0.5)
    np.testing.assert_allclose(mug.anchor("grasp").pos, [1.64, 1.2, 0.81])
    # groups: dynamic geoms 1 (even though the file said 0), static 0, humanoid 2
    m = scene.model
    assert m.geom_group[m.body("mug_3").geomadr[0]] == fmt.DYNAMIC_GROUP
    assert m.geom_group[m.geom("table_top").id] == fmt.STATIC_GROUP
    # inactive welds for each hand x dynamic object
    assert set(scene.welds) == {("left_wrist", "mug_3"), ("right_wrist", "mug_3")}
    assert not m.eq_active0[list(scene.welds.values())].any()
    with pytest.raises(UserError, match="no object 'piano'.*objects: table, chair, mug_3"):
        scene.object("piano")
    with pytest.raises(UserError, match="no 'lie' anchor"):
        scene.object("chair").anchor("lie")


def test_weld_carries_the_object_with_the_hand():
    scene = load_scene(_annotated_room())
    m = scene.model
    d = scene.make_data()
    root = scene.qpos_index[:3]
    hand = m.body(fmt.HUMANOID_PREFIX + "right_wrist").id
    mug = m.body("mug_3").id
    d.qpos[root] = [-1.0, 0.0, 0.95]  # the humanoid in free space, the mug at its right hand
    mujoco.mj_forward(m, d)
    mug_qpos = m.jnt_qposadr[m.body("mug_3").jntadr[0]]
    d.qpos[mug_qpos: mug_qpos + 3] = d.xpos[hand] + [0.06, 0.0, -0.02]
    mujoco.mj_forward(m, d)
    offset = d.xpos[mug] - d.xpos[hand]
    scene.grasp(d, "right_wrist", "mug_3")
    assert d.eq_active[scene.welds[("right_wrist", "mug_3")]]
    for step in range(300):  # carry it 0.6 m in +x and 0.3 m up; the humanoid is kinematic
        d.qpos[root] = [-1.0 + 0.002 * step, 0.0, 0.95 + 0.001 * step]
        d.qvel[:] = np.where(np.isin(np.arange(m.nv), _humanoid_dofs(scene)), 0.0, d.qvel)
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.xpos[mug] - d.xpos[hand], offset, atol=0.02)
    scene.release(d, "right_wrist", "mug_3")
    z = d.xpos[mug][2]
    for _ in range(100):
        mujoco.mj_step(m, d)
    assert d.xpos[mug][2] < z - 0.1  # released: it falls
    with pytest.raises(UserError, match="cannot grasp 'table'"):
        scene.grasp(d, "right_wrist", "table")


def _humanoid_dofs(scene):
    m = scene.model
    return [m.jnt_dofadr[j] + k for j in range(m.njnt) if m.joint(j).name.startswith(fmt.HUMANOID_PREFIX)
            for k in range(6 if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE else 3)]


def test_plain_mjcf_without_annotations_loads(tmp_path):
    xml = """<mujoco><worldbody><geom type="plane" size="2 3 0.1"/>
      <body name="crate_7" pos="0.5 0.5 0.2"><geom type="box" size="0.2 0.2 0.2"/></body>
    </worldbody></mujoco>"""
    path = tmp_path / "plain.xml"
    path.write_text(xml)
    scene = load_scene(path)
    assert scene.name == "plain" and scene.index.room_type == "unknown"
    np.testing.assert_allclose(scene.index.bounds, [-2, -3, 2, 3])
    assert scene.object("crate_7").category == "crate" and not scene.object("crate_7").dynamic
    assert scene.index.anchors == [] and scene.welds == {}


def test_bad_scene_inputs(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><geom type='sphere'/></worldbody>")
    with pytest.raises(UserError, match="malformed MJCF .*bad.xml"):
        load_scene(bad)
    with pytest.raises(UserError, match="unknown scene 'no_such_room'; known scenes"):
        load_scene("no_such_room")
    with pytest.raises(UserError, match="not found"):
        load_scene(tmp_path / "missing.xml")
    spec = build_room()
    spec.body("chair").add_site(name="chair:sit", pos=[9.0, 0.0, 0.5])
    with pytest.raises(UserError, match="outside the room bounds"):
        load_scene(spec)
