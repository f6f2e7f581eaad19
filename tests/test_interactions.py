import numpy as np
import pytest

from hsi_sim import skeleton as sk
from hsi_sim.corpus import interactions as ia
from hsi_sim.corpus.clip import FPS
from hsi_sim.humanoid.shape import BodyShape

pytestmark = pytest.mark.skipif(not ia.mocap_available(), reason="mocap clips (CMU, Bandai-Namco) not found")

_PARENTS = np.array(sk.PARENTS[1:])
_TOE_Z, _ANKLE_Z = 0.022, 0.08  # the default humanoid's flat-foot joint heights (m)


def _check_bones(joints: np.ndarray) -> None:
    lengths = np.linalg.norm(joints[:, 1:] - joints[:, _PARENTS], axis=-1)
    assert np.all(np.isfinite(joints))
    assert np.abs(lengths - BodyShape.default().bone_lengths()[1:]).max() < 1e-3


@pytest.fixture(scope="module")
def start() -> np.ndarray:
    return ia.rest_pose((0.0, 0.0), 0.0)


@pytest.fixture(scope="module", params=[0.42, 0.7])
def sat(request, start):
    h = request.param
    anchor = np.array([-0.9, 0.5, h + 0.1])
    facing = 2.4
    return anchor, facing, ia.sit_down(start, anchor, facing, h, np.random.default_rng(1))


def test_sit_down_lands_on_the_anchor_with_planted_feet(sat):
    anchor, facing, piece = sat
    j = piece.joints
    _check_bones(j)
    s = piece.events["seated"]
    assert np.linalg.norm(j[s, 0] - anchor) < 0.05
    assert abs(np.angle(np.exp(1j * (sk.heading(j[s]) - facing)))) < np.radians(15.0)
    seated = j[s:]
    assert np.abs(seated[:, list(sk.TOES), 2] - _TOE_Z).max() < 0.03
    assert np.abs(seated[:, list(sk.ANKLES), 2] - _ANKLE_Z).max() < 0.03
    assert np.linalg.norm(seated[:, list(sk.FEET), :2] - seated[0, list(sk.FEET), :2], axis=-1).max() < 0.02
    # the feet stay planted from the descent on, so there is no slide under the seated pose either
    assert np.linalg.norm(j[:, 0, :2] - anchor[:2], axis=-1)[0] > 0.5
    assert 0.5 * FPS < piece.frames - s <= 1.5 * FPS


def test_a_longer_seated_hold_stays_seated_breathing(start):
    """hold=(3, 3): 3 s seated after the "seated" frame (the clip sits ~1.4 s: its last seated pose
    held), the pelvis on the anchor, the feet planted, the upper body still moving a little; the
    frames before the hold are those of the default draw's."""
    anchor = np.array([-0.9, 0.5, 0.55])
    base = ia.sit_down(start, anchor, 2.4, 0.45, np.random.default_rng(11))
    long = ia.sit_down(start, anchor, 2.4, 0.45, np.random.default_rng(11), hold=(3.0, 3.0))
    s = long.events["seated"]
    assert s == base.events["seated"] and long.frames - s == pytest.approx(3.0 * FPS, abs=2)
    _check_bones(long.joints)
    seated = long.joints[s:]
    assert np.linalg.norm(seated[:, 0] - anchor, axis=-1).max() < 0.10  # the clip settles into the seat
    assert np.ptp(seated[-int(1.5 * FPS):, 0], axis=0).max() < 0.01  # then stays there
    assert np.linalg.norm(seated[:, list(sk.FEET), :2] - seated[0, list(sk.FEET), :2], axis=-1).max() < 0.02
    head = seated[-int(FPS):, sk.INDEX["head"]]
    assert 1e-4 < np.ptp(head, axis=0).max() < 0.03  # breathing, not frozen, not moving off
    with pytest.raises(ValueError):
        ia.sit_down(start, np.array([-1.0, 0.0, 0.3]), 0.0, 0.45, np.random.default_rng(0), hold=(3.0, 3.0))


def test_stand_up_rises_over_the_seated_feet(sat):
    _, _, piece = sat
    seated = piece.joints[-1]
    up = ia.stand_up(seated, np.random.default_rng(2))
    j = up.joints
    _check_bones(j)
    assert np.abs(j[0] - seated).max() < 0.01
    assert j[up.events["stand"], 0, 2] > 0.85 and j[-1, 0, 2] > 0.88
    assert np.linalg.norm(j[:, list(sk.FEET), :2] - j[0, list(sk.FEET), :2], axis=-1).max() < 0.02
    rise = up.events["stand"] / FPS
    assert 0.5 <= rise <= 1.5


def test_sit_down_rejects_an_anchor_on_the_seat_surface(start):
    with pytest.raises(ValueError, match="pelvis target"):
        ia.sit_down(start, np.array([-1.0, 0.0, 0.3]), 0.0, 0.45, np.random.default_rng(0))


@pytest.fixture(scope="module")
def lain(start):
    anchor = np.array([-0.8, 0.0, 0.65])  # a 1.2 m wide bed along y, its edge 0.6 m from the start
    return anchor, ia.lie_down(start, anchor, np.pi / 2, 0.55, np.random.default_rng(3))


def test_lie_down_on_the_anchor_and_horizontal(lain):
    anchor, piece = lain
    j = piece.joints
    _check_bones(j)
    feet = j[:, list(sk.FEET)]
    assert np.all(feet[..., 0][feet[..., 2] < 0.5] > -0.2)  # below its top, no foot is inside the bed (x < -0.2)
    f = piece.events["lying"]
    assert np.linalg.norm(j[f, 0] - anchor) < 0.1
    assert abs(j[f, sk.INDEX["head"], 2] - j[f, 0, 2]) < 0.25
    toward = j[f, sk.INDEX["head"], :2] - j[f, 0, :2]
    assert np.degrees(np.arccos(toward[1] / np.linalg.norm(toward))) < 20.0  # head toward head_yaw = +y
    assert np.all(j[f:, list(sk.FEET), 2] > 0.55)  # feet up on the surface


def test_get_up_ends_standing_on_the_floor(lain):
    _, piece = lain
    up = ia.get_up(piece.joints[-1], 0.55, np.random.default_rng(4), toward=np.zeros(2))
    j = up.joints
    _check_bones(j)
    assert np.abs(j[0] - piece.joints[-1]).max() < 0.01
    s = up.events["stand"]
    assert j[s, 0, 2] > 0.85
    assert np.abs(j[s:, list(sk.TOES), 2] - _TOE_Z).max() < 0.03
    assert j[-1, 0, 0] > -0.2  # it got off on the side it came from


def test_lie_down_and_get_up_keep_the_legs_within_a_short_surface(start):
    """A surface 0.8 m long past the anchor toward the feet (a two-seat sofa's arm): straight legs
    would put the feet 0.85-0.95 m out, so the lying pose bends its knees up with the feet flat on the
    surface, and no foot joint (nor its toe tip, 0.065 m on) passes the line in the lying frames, the
    long sit of the get-up, or anywhere in between; with room to spare the legs lie straight."""
    anchor = np.array([-0.8, 0.0, 0.65])
    room = 0.8
    piece = ia.lie_down(start, anchor, np.pi / 2, 0.55, np.random.default_rng(3), room=room)
    j = piece.joints
    _check_bones(j)
    f = piece.events["lying"]
    feet = j[f:, list(sk.FEET)]
    assert feet[..., 1].min() > anchor[1] - room + ia.ROOM_MARGIN_M / 2  # +y is toward the head
    knees = j[f, [sk.INDEX["left_knee"], sk.INDEX["right_knee"]], 2]
    assert np.all(knees > j[f, 0, 2] + 0.15)  # knees up
    assert np.linalg.norm(j[f, 0] - anchor) < 0.1
    on_top = j[:, list(sk.FEET)]
    above = on_top[..., 2] > 0.6  # the feet up on the surface, from the swing on
    assert on_top[..., 1][above].min() > anchor[1] - room
    up = ia.get_up(j[-1], 0.55, np.random.default_rng(4), toward=np.zeros(2), room=room)
    _check_bones(up.joints)
    on_top = up.joints[:, list(sk.FEET)]
    assert on_top[..., 1][on_top[..., 2] > 0.6].min() > anchor[1] - room
    assert up.joints[up.events["stand"], 0, 2] > 0.85
    long_bed = ia.lie_down(start, anchor, np.pi / 2, 0.55, np.random.default_rng(3), room=1.4)
    np.testing.assert_allclose(long_bed.joints, ia.lie_down(start, anchor, np.pi / 2, 0.55,
                                                            np.random.default_rng(3)).joints)


def test_lie_room_finds_a_sofa_arm_and_an_open_bed_end():
    from hsi_sim.corpus.seating import LIE_SEARCH, lie_room
    from hsi_sim.scene.loader import load_scene

    rooms = {}
    for name in ("living_room_01", "bedroom_01"):
        scene = load_scene(name)
        for o in scene.index.objects.values():
            for a in o.anchors:
                if a.kind == "lie":
                    rooms[o.category] = lie_room(scene.grid(), scene.index.bounds, a.pos, a.facing,
                                                 float(a.pos[2] - ia.SIT_ABOVE))
    assert 0.85 <= rooms["sofa"] <= 0.95  # the 2.1 m sofa: its arm 0.94 m from the anchor, less the clearance
    assert rooms["bed"] == LIE_SEARCH  # nothing past the bed's foot end


@pytest.mark.parametrize("height", [0.1, 0.75, 1.4])
def test_reach_puts_the_index_finger_on_the_target(start, height):
    target = np.array([0.45, -0.2, height])
    piece = ia.reach(start, target, "right", np.random.default_rng(5))
    _check_bones(piece.joints)
    c = piece.events["contact_right"]
    assert np.linalg.norm(piece.joints[c, sk.INDEX["right_index1"]] - target) < 0.05
    assert np.abs(piece.joints[0] - start).max() < 0.01
    assert piece.source == ("cmu/111_18" if height < 1.0 else "procedural")


def test_reach_steps_to_a_target_behind_with_the_left_hand(start):
    target = np.array([-0.9, 0.6, 0.9])
    piece = ia.reach(start, target, "left", np.random.default_rng(6))
    _check_bones(piece.joints)
    c = piece.events["contact_left"]
    assert np.linalg.norm(piece.joints[c, sk.INDEX["left_index1"]] - target) < 0.05
    assert np.linalg.norm(piece.joints[c, 0, :2] - start[0, :2]) > 0.3  # it walked there


def test_pick_up_carries_the_object_rigidly_and_put_down_releases_it(start):
    cup = np.array([0.5, -0.15, 0.05, 1.0, 0.0, 0.0, 0.0])
    piece = ia.pick_up(start, cup, None, "right", np.random.default_rng(7), "cup")
    _check_bones(piece.joints)
    c = piece.events["contact_right"]
    wrist = piece.joints[:, sk.INDEX["right_wrist"]]
    dist = np.linalg.norm(piece.object_pose[:, :3] - wrist, axis=1)
    assert np.ptp(dist[c:]) < 0.01
    assert np.allclose(piece.object_pose[: c + 1], cup)
    assert piece.object_pose[-1, 2] > 0.7 and piece.object_name == "cup"
    shelf = np.array([0.45, 0.1, 1.2])
    put = ia.put_down(piece.joints[-1], piece.object_pose[-1], shelf, "right", np.random.default_rng(8), "cup")
    _check_bones(put.joints)
    r = put.events["release_right"]
    assert np.abs(put.joints[0] - piece.joints[-1]).max() < 0.01
    assert np.allclose(put.object_pose[0], piece.object_pose[-1], atol=1e-6)
    assert np.linalg.norm(put.object_pose[r:, :3] - shelf, axis=1).max() < 1e-6
    up = ia.quat_to_matrix(put.object_pose[r, 3:])[:, 2]
    assert up[2] > 0.999  # set down upright


@pytest.mark.parametrize("name", sorted(ia.ACTIONS))
def test_action_starts_and_ends_on_the_start_pose(start, name):
    piece = ia.ACTIONS[name](start, np.random.default_rng(9))
    j = piece.joints
    _check_bones(j)
    assert piece.motion_type == name
    assert 2.0 <= piece.frames / FPS <= 6.0
    assert np.linalg.norm(j[0] - start, axis=-1).max() < 0.01
    assert np.linalg.norm(j[-1] - start, axis=-1).max() < 0.05
    assert np.linalg.norm(j[:, list(sk.FEET)] - start[list(sk.FEET)], axis=-1).max() < 0.02
    assert piece.source == "procedural" or piece.source.startswith(("cmu/", "bandai-namco/"))


def test_held_object_rides_its_hand_and_one_hand_actions_mirror(start):
    rng = np.random.default_rng(10)
    pose = np.array([0.3, 0.25, 0.8, 1.0, 0.0, 0.0, 0.0])
    piece = ia.ACTIONS["drink"](start, rng, ia.HeldObject("cup", pose, "left"))
    assert "mirrored" in piece.source and piece.object_name == "cup"
    hand = piece.joints[:, sk.INDEX["left_wrist"]]
    assert np.ptp(np.linalg.norm(piece.object_pose[:, :3] - hand, axis=1)) < 1e-6
    finger, head = piece.joints[:, sk.INDEX["left_index1"]], piece.joints[:, sk.INDEX["head"]]
    assert np.linalg.norm(finger - head, axis=1).min() < 0.3  # the left hand brings the cup up to the mouth
    assert np.linalg.norm(finger[0] - head[0]) > 0.6


def test_same_seed_same_motion(start):
    a = ia.sit_down(start, np.array([-0.9, 0.5, 0.55]), 2.4, 0.45, np.random.default_rng(11))
    b = ia.sit_down(start, np.array([-0.9, 0.5, 0.55]), 2.4, 0.45, np.random.default_rng(11))
    c = ia.sit_down(start, np.array([-0.9, 0.5, 0.55]), 2.4, 0.45, np.random.default_rng(12))
    assert np.array_equal(a.joints, b.joints) and a.events == b.events
    assert a.joints.shape != c.joints.shape or not np.allclose(a.joints, c.joints)
    for name in ("wave_right_hand", "eat"):
        x = ia.ACTIONS[name](start, np.random.default_rng(13))
        y = ia.ACTIONS[name](start, np.random.default_rng(13))
        assert np.array_equal(x.joints, y.joints) and x.source == y.source
