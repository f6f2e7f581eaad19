"""How movable objects may rest: tippy shelf books are put down lying on their broadest face."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hsi_sim.checks.metrics import drop_test
from hsi_sim.planner.placing import free_place_point, scene_object_poses
from hsi_sim.rollout.objects import ObjectTracker
from hsi_sim.scene import load_scene
from hsi_sim.scene.rests import TIP_DEG, body_box, box_centre, place_point, put_down_rotation, tip_angle, up_axes

UP = np.array([0.0, 0.0, 1.0])


@pytest.fixture(scope="module")
def scene():
    return load_scene("living_room_01")


def _tilt_deg(scene, name, start, pose) -> float:
    """The check's tilt: the nearest allowed up axis against world z (deg)."""
    now = Rotation.from_quat(pose[3:], scalar_first=True).apply(up_axes(scene, name, start[3:]))
    return float(np.degrees(np.arccos(np.clip(now[:, 2].max(), -1.0, 1.0))))


def test_shelf_books_are_tippy_and_lie_down_while_cups_and_vases_stand(scene):
    poses = scene_object_poses(scene)
    shelf = [o.name for o in scene.index.dynamic_objects if o.category == "book" and o.name != "book_0"]
    assert len(shelf) >= 10
    for name in shelf + ["book_0", "cup_0", "mug_0", "vase_0", "remote_0"]:
        body = scene.object(name).body_id
        rot, laid = put_down_rotation(scene, name, poses[name][3:])
        lo, hi = body_box(scene.model, body)
        thin = int(np.argmin(hi - lo))
        assert laid == (name in shelf), name  # standing on an edge: laid down; the rest stand as they are
        assert (tip_angle(scene.model, body, UP) < TIP_DEG) == laid
        if laid:
            assert np.argmax(hi - lo) == 2  # a standing book: its length is up
            np.testing.assert_allclose(rot.apply(np.eye(3)[thin]), UP, atol=1e-9)  # its broadest face down
        else:
            np.testing.assert_allclose(rot.as_quat(scalar_first=True) @ poses[name][3:], 1.0, atol=1e-9)


def test_a_standing_book_falls_over_alone_and_lies_still_laid_down(scene):
    """The physics behind the rule: a shelf book stood on the coffee table leaning 3 deg past its tip
    angle (a hand lets go with a few degrees of tilt) falls over; laid down as a put-down lays it and
    leaning as much, it settles flat."""
    poses = scene_object_poses(scene)
    name, top = "book_3", 0.42
    start = poses[name]
    tip = tip_angle(scene.model, scene.object(name).body_id, UP)
    assert tip < TIP_DEG
    lean = Rotation.from_euler("x", np.radians(tip + 3.0)) * Rotation.from_quat(start[3:], scalar_first=True)
    standing = np.r_[0.0, -0.6, top + 0.004, lean.as_quat(scalar_first=True)]
    fell = drop_test(scene, name, standing, object_poses={n: p for n, p in poses.items() if n != name})
    rot, _ = put_down_rotation(scene, name, start[3:])
    lo, hi = body_box(scene.model, scene.object(name).body_id)
    rot = Rotation.from_euler("x", np.radians(tip + 3.0)) * rot
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    flat = np.r_[0.0, -0.6, top + 0.004 - rot.apply(corners)[:, 2].min(), rot.as_quat(scalar_first=True)]
    lies = drop_test(scene, name, flat, object_poses={n: p for n, p in poses.items() if n != name})
    up_then = Rotation.from_quat(fell.qpos[3:], scalar_first=True).apply(
        Rotation.from_quat(start[3:], scalar_first=True).inv().apply(UP))
    assert fell.came_to_rest and np.degrees(np.arccos(np.clip(up_then[2], -1, 1))) > 60.0  # it fell over
    assert lies.came_to_rest and lies.support == "coffee_table_0" and lies.travelled_m < 0.05
    assert _tilt_deg(scene, name, start, lies.qpos) < 2.0  # the check's rule takes lying flat as upright


def test_a_shelf_book_is_turned_flat_about_its_grasp_and_placed_by_its_middle(scene):
    tr = ObjectTracker.start(scene, 30.0)
    name = "book_3"
    start = tr.poses[name].copy()
    held = np.r_[start[:3] + (0.0, 0.0, 0.3), start[3:]]
    flat = tr.upright(name, held, 1.0)
    site = scene.grasp_site(name)

    def world(pose, p):
        return Rotation.from_quat(pose[3:], scalar_first=True).apply(p) + pose[:3]
    np.testing.assert_allclose(world(flat, site), world(held, site), atol=1e-9)  # the hand keeps its grip
    assert _tilt_deg(scene, name, start, flat) < 1e-6
    assert _tilt_deg(scene, name, start, held) > 80.0  # standing is not a rest it is put down in
    centre = box_centre(scene, name)
    np.testing.assert_allclose(tr.place_point(name, flat)[:2], world(flat, centre)[:2], atol=1e-9)
    assert tr.place_point(name, flat)[2] == flat[2]
    np.testing.assert_allclose(tr.place_point("cup_0", tr.poses["cup_0"]), tr.poses["cup_0"][:3])
    # the planner's place point on the coffee table: the book lying there, middle at the point, in free room
    place = next(a for a in scene.object("coffee_table_0").anchors if a.name == "coffee_table_0:place_0")
    poses = scene_object_poses(scene)
    point = free_place_point(scene, place, name, poses[name], poses, np.array([0.0, -1.5]))
    lo, hi = body_box(scene.model, scene.object(name).body_id)
    thickness = float(np.min(hi - lo))
    assert point is not None and place.pos[2] < point[2] < place.pos[2] + thickness  # lying, not standing
    rot, _ = put_down_rotation(scene, name, start[3:])
    pose = np.r_[point, rot.as_quat(scalar_first=True)]
    pose[:2] -= rot.apply(centre)[:2]
    np.testing.assert_allclose(place_point(pose, centre), point, atol=1e-9)
