import numpy as np
import pytest

from hsi_sim.paths import mocap_root

pytestmark = pytest.mark.skipif(mocap_root() is None, reason="motion data not found (HSI_SIM_MOCAP)")


def test_sequence_is_multi_stage_and_consistent():
    from hsi_sim.corpus.build import build_one
    from hsi_sim.vocabulary.stages import STAGES

    corpus = build_one(3, "living_room_01", seed=11, split="train", seconds=(40.0, 41.0))
    seq = corpus.sequences[0]
    assert seq.frames >= 40 * 30 and seq.scene == "living_room_01"
    segs = corpus.segments
    assert len({s.stage for s in segs}) >= 3 and all(s.stage in STAGES for s in segs)
    # segments tile the sequence in order after the first frame, each with paraphrases
    assert segs[0].start <= 1 and segs[-1].end == seq.frames
    assert all(a.end == b.start for a, b in zip(segs[:-1], segs[1:]))
    assert all(len(s.texts) >= 1 and s.texts[0] for s in segs)
    # no jumps: the pelvis moves less than 10 cm between frames (30 fps)
    step = np.linalg.norm(np.diff(seq.joints[:, 0], axis=0), axis=1)
    assert step.max() < 0.1
    # feet stay near the floor level: the lowest joint of every frame within [-2 cm, 0.6 m]
    low = seq.joints[:, :, 2].min(axis=1)
    assert low.min() > -0.02
    for s in segs:
        if s.stage == "reach" and s.hand_goal is not None:
            hand = s.right_hand if s.right_hand is not None else s.left_hand
            finger = seq.joints[hand, 24 if s.left_hand is not None else 26]
            assert np.linalg.norm(finger - np.array(s.hand_goal)) < 0.08
        if s.motion_type == "sit_down" and s.key_frame is not None:
            assert np.linalg.norm(seq.joints[s.key_frame, 0, :2] - np.array(s.pelvis_goal)) < 0.1


def test_build_is_deterministic_and_resumable(tmp_path):
    from hsi_sim.corpus.build import build_corpus
    from hsi_sim.corpus.format import Corpus

    a = build_corpus(tmp_path / "a", "eval", hours=0.01, seed=5, generated=0, progress=False)
    assert a.meta["split"] == "eval" and "non-commercial" in a.meta["licence"]
    assert {s.scene for s in a.sequences} <= {"bedroom_02", "office_02", "dining_room_02"}
    b = build_corpus(tmp_path / "b", "eval", hours=0.01, seed=5, generated=0, progress=False)
    np.testing.assert_array_equal(a.sequences[0].joints, b.sequences[0].joints)
    shards = sorted((tmp_path / "a" / "shards").iterdir())
    mtime = shards[0].stat().st_mtime_ns
    again = build_corpus(tmp_path / "a", "eval", hours=0.01, seed=5, generated=0, progress=False)  # resumes: nothing new
    assert shards[0].stat().st_mtime_ns == mtime and len(again.sequences) == len(a.sequences)
    assert Corpus.load(tmp_path / "a").segments == a.segments


def test_held_objects_follow_the_hand_and_rest_after_release():
    from hsi_sim.corpus.build import build_one
    from hsi_sim.rotations import quat_to_matrix
    from hsi_sim.scene import load_scene

    corpus = build_one(0, "kitchen_01", seed=2, split="train", seconds=(60.0, 61.0))
    seq = corpus.sequences[0]
    scene = load_scene(seq.scene)
    grasps = [s for s in corpus.segments if s.stage == "reach" and s.object in seq.object_names]
    assert grasps, "the sequence picks something up"
    checked = 0
    for g in grasps:
        hand = "left" if g.left_hand is not None else "right"
        start = g.left_hand if hand == "left" else g.right_hand
        assert g.start <= start < g.end  # contact frame inside its segment
        rel = next((s for s in corpus.segments if s.stage == "release" and s.object == g.object and s.start >= g.end), None)
        if rel is None:
            continue
        stop = rel.left_hand if hand == "left" else rel.right_hand
        assert rel.start <= stop < rel.end
        k = seq.object_names.index(g.object)
        site = scene.object(g.object).anchor("grasp").site_id
        local = scene.model.site_pos[site]
        pose = seq.object_pose[start: stop + 1, k].astype(float)
        point = np.einsum("tij,j->ti", quat_to_matrix(pose[:, 3:]), local) + pose[:, :3]
        finger = seq.joints[start: stop + 1, 24 if hand == "left" else 26]
        assert np.linalg.norm(finger - point, axis=1).max() < 0.03  # held: the grasp point stays at the finger
        after = seq.object_pose[rel.end - 1:, k]
        assert np.abs(after - after[0]).max() < 1e-5  # released: it rests where it was put
        assert after[0, 2] > 0.3  # on a support surface, not on the floor
        checked += 1
    assert checked >= 1


def test_turn_on_the_spot_steps_to_the_new_heading():
    from hsi_sim import skeleton as sk
    from hsi_sim.corpus import interactions as act
    from hsi_sim.corpus.stats import _bone_std_mm

    start = act.rest_pose((1.0, -0.5), 0.3)
    piece = act.turn(start, 0.3 + 2.6, np.random.default_rng(4))
    assert piece.motion_type == "turn" and piece.frames >= 20
    np.testing.assert_allclose(piece.joints[0], start, atol=0.01)
    end_yaw = float(sk.heading(piece.joints[-1]))
    assert abs((end_yaw - (0.3 + 2.6) + np.pi) % (2 * np.pi) - np.pi) < np.deg2rad(5)
    assert np.linalg.norm(piece.joints[-1, 0, :2] - start[0, :2]) < 0.25  # on the spot
    assert _bone_std_mm(piece.joints) < 1.0 and piece.joints[:, :, 2].min() > -0.01


def test_seated_hold_is_checked_and_recorded():
    from hsi_sim.corpus.build import _source, seated_hold_range
    from hsi_sim.errors import UserError

    assert seated_hold_range(None) is None and seated_hold_range([2, 4]) == (2.0, 4.0)
    for bad in ([4, 2], [0.1, 1.0], [2, 30]):
        with pytest.raises(UserError, match="--seated-hold .*0.5 <= LO <= HI <= 10"):
            seated_hold_range(bad)
    assert _source(3, 7, None) == "hsi-sim corpus build, seed 3, sequence 7"  # default builds: unchanged
    assert _source(3, 7, None, (2.0, 4.0)).endswith(", seated hold 2-4 s")


def test_seat_approach_widens_where_focused_sits_start():
    """--seat-approach: a tucked desk chair is approached within 75 degrees of its facing by default,
    from beside and behind it (beyond 90 degrees) when the build allows 170; bad values are refused."""
    import math

    from hsi_sim.corpus.build import SEAT_ANGLE, SequenceBuilder, _database, _source, seat_approach_angle
    from hsi_sim.errors import UserError
    from hsi_sim.scene.loader import load_scene

    assert seat_approach_angle(None, None) is None and seat_approach_angle(170, ("sit_down",)) == 170.0
    with pytest.raises(UserError, match="--seat-approach 200: .*30-180 degrees"):
        seat_approach_angle(200, ("sit_down",))
    with pytest.raises(UserError, match="add --focus sit_down"):
        seat_approach_angle(120, ("reach",))
    assert _source(3, 7, ("sit_down",), None, 170.0).endswith("focus sit_down, seats approached within 170 deg")
    scene = load_scene("office_01")
    a = next(a for a in scene.object("chair_0").anchors if a.kind == "sit")
    u = np.array([math.cos(a.facing), math.sin(a.facing)])
    angles = {}
    for deg in (math.degrees(SEAT_ANGLE), 170.0):
        b = SequenceBuilder(scene, _database(), np.random.default_rng(0), focus=("sit_down",),
                            seat_angle=math.radians(deg))
        spots = [s for s in (b._seat_approach(a) for _ in range(12)) if s is not None]  # None: no free way found
        assert len(spots) >= 6
        rel = np.array([s - a.pos[:2] for s in spots])
        angles[deg] = np.degrees(np.arccos(rel @ u / np.linalg.norm(rel, axis=1)))
    assert angles[75.0].max() <= 75.5
    assert angles[170.0].max() <= 170.5 and (angles[170.0] > 90.0).mean() >= 0.5


def test_seat_turn_starts_focused_sits_at_headings_their_walk_did_not_choose():
    """--seat-turn: focused sits first step round on the spot (a turn segment of their own) to a random
    heading, so the sit-down starts facing elsewhere than the walk left it, and still sits; bad values
    and builds without a sit focus are refused."""
    from hsi_sim import skeleton as sk
    from hsi_sim.corpus.build import SEAT_TURN_MIN, _source, build_one, seat_turn_share
    from hsi_sim.errors import UserError

    assert seat_turn_share(None, None) is None and seat_turn_share(0.7, ("sit_down",)) == 0.7
    for bad in (0.0, 1.5):
        with pytest.raises(UserError, match="--seat-turn .*above 0 and at most 1"):
            seat_turn_share(bad, ("sit_down",))
    with pytest.raises(UserError, match="add --focus sit_down"):
        seat_turn_share(0.5, ("reach",))
    assert _source(3, 7, ("sit_down",), None, None, 0.7).endswith("focus sit_down, 0.7 of sits turned first")

    corpus = build_one(1, "living_room_01", seed=13, split="train", seconds=(60.0, 61.0), focus=["sit_down"],
                       seat_turn=1.0)
    seq, segs = corpus.sequences[0], corpus.segments
    assert seq.source.endswith(", 1 of sits turned first")
    assert all(a.end == b.start for a, b in zip(segs[:-1], segs[1:]))
    turned = 0
    for k, s in enumerate(segs):
        if s.motion_type != "sit_down":
            continue
        before = segs[k - 1]
        assert before.motion_type in ("turn", "walk") and s.key_frame is not None
        if before.motion_type == "turn" and segs[k - 2].motion_type == "walk":
            turned += 1
            j = seq.joints[before.start: before.end]
            h = np.unwrap(sk.heading(j))
            assert abs(h[-1] - h[0]) >= SEAT_TURN_MIN - 1e-3  # the sit starts facing elsewhere ...
            assert np.linalg.norm(j[:, sk.PELVIS, :2] - j[0, sk.PELVIS, :2], axis=1).max() < 0.3  # ... on the spot
    assert turned >= 2


def test_focused_sequence_favours_the_chosen_motion_types():
    from collections import Counter

    from hsi_sim.corpus.build import ACTIVITIES, ACTIVITY_P, FOCUS_SHARE, activity_weights, build_one, focus_motions
    from hsi_sim.errors import UserError

    with pytest.raises(UserError, match="unknown motion type 'fly' for --focus; known: .*sit_down"):
        focus_motions(["sit_down", "fly"])
    assert focus_motions(["reach", "sit_down", "reach"]) == ("sit_down", "reach") and focus_motions([]) is None
    np.testing.assert_array_equal(activity_weights(None, set()), ACTIVITY_P)
    p = dict(zip(ACTIVITIES, activity_weights(("sit_down", "lie_down"), set(ACTIVITIES) - {"lie"})))
    assert p["lie"] == 0.0 and p["sit"] == pytest.approx(FOCUS_SHARE) and sum(p.values()) == pytest.approx(1.0)

    corpus = build_one(0, "bedroom_01", seed=11, split="train", seconds=(60.0, 61.0),
                       focus=["sit_down", "lie_down", "reach"])
    seq, segs = corpus.sequences[0], corpus.segments
    assert seq.source.endswith("focus sit_down lie_down reach") and seq.frames >= 60 * 30
    assert segs[0].start <= 1 and segs[-1].end == seq.frames
    assert all(a.end == b.start for a, b in zip(segs[:-1], segs[1:]))
    motions = Counter(s.motion_type for s in segs)
    interactions = sum(v for k, v in motions.items() if k not in ("walk", "turn"))
    assert motions["sit_down"] + motions["lie_down"] + motions["reach"] >= 3
    assert sum(motions[m] for m in ("sit_down", "stand_up", "lie_down", "get_up", "reach")) >= 0.6 * interactions
    for k, s in enumerate(segs):  # multi-stage: walked to, and the stage after it
        if s.motion_type in ("sit_down", "lie_down"):
            assert segs[k - 1].motion_type == "walk"
            assert segs[k + 1].motion_type == {"sit_down": "stand_up", "lie_down": "get_up"}[s.motion_type]
        if s.motion_type == "reach":
            hand = s.right_hand if s.right_hand is not None else s.left_hand
            finger = seq.joints[hand, 24 if s.left_hand is not None else 26]
            assert np.linalg.norm(finger - np.array(s.hand_goal)) < 0.08 and 0.3 <= s.hand_goal[2] <= 1.5
        if s.motion_type == "sit_down":
            assert np.linalg.norm(seq.joints[s.key_frame, 0, :2] - np.array(s.pelvis_goal)) < 0.1
    assert np.linalg.norm(np.diff(seq.joints[:, 0], axis=0), axis=1).max() < 0.1
