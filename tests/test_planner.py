"""The instruction planner: decomposition, grounding (synonyms, embeddings, qualifiers), stages."""

import math

import numpy as np
import pytest

from hsi_sim.corpus.seating import sit_target
from hsi_sim.errors import UserError
from hsi_sim.planner.decompose import Decomposer, Ref, RuleDecomposer, decompose, steps_from_json
from hsi_sim.planner.grounding import LIST_NAMES, THRESHOLD
from hsi_sim.planner.placing import TOUCH_M
from hsi_sim.planner.planner import APPROACH_NEAR, REACH_ARRIVE, Planner, stage_text
from hsi_sim.planner.stages import CharacterState
from hsi_sim.scene import load_scene
from hsi_sim.vocabulary.actions import PLAN_CLEARANCE
from hsi_sim.vocabulary.texts import TEMPLATES


@pytest.fixture(scope="module")
def living():
    return Planner(load_scene("living_room_01"))


@pytest.fixture(scope="module")
def office():
    return Planner(load_scene("office_01"))


@pytest.fixture(scope="module")
def dining():
    return Planner(load_scene("dining_room_01"))


@pytest.fixture(autouse=True)
def _fresh(request):
    """Every test starts with the objects where the scene files put them."""
    yield
    for name in ("living", "office", "dining"):
        if name in request.fixturenames:
            request.getfixturevalue(name).reset()


def standing(x, y, heading=0.0):
    return CharacterState(np.array([x, y], float), heading)


def verbs(text):
    return [s.verb for s in decompose(text)]


def site_xpos(scene, site):
    return scene.make_data().site_xpos[scene.model.site(site).id].copy()


# -- decomposition -------------------------------------------------------------------------------
def test_splits_instructions_into_steps():
    steps = decompose("Pick up the cup and sit on the sofa.")
    assert [(s.verb, s.obj) for s in steps] == [("pick_up", Ref("cup")), ("sit", Ref("sofa"))]
    assert verbs("go to the table, then grab the mug and then put it on the shelf") == ["walk", "pick_up", "put_down"]
    assert verbs("please stand up; wave, after that look around") == ["stand", "wave_right_hand", "look_around"]
    # "and" inside one corpus sentence does not split it
    assert verbs("reach for the mug and pick it up") == ["pick_up"]
    assert verbs("squat and stand up") == ["squat"]


def test_objects_destinations_and_qualifiers():
    (s,) = decompose("sit on the chair by the desk")
    assert s.obj == Ref("chair", near="desk")
    (s,) = decompose("put the cup on the table next to the sofa")
    assert s.verb == "put_down" and s.obj == Ref("cup") and s.dest == Ref("table", near="sofa")
    (s,) = decompose("pick up the book from the shelf")
    assert s.obj == Ref("book", near="shelf")
    (s,) = decompose("bring the remote over to the coffee table")
    assert s.verb == "carry" and s.obj == Ref("remote") and s.dest == Ref("coffee table")
    assert decompose("drink from it")[0].obj.is_pronoun


@pytest.mark.parametrize("text, verb", [
    ("take a seat on the couch", "sit"), ("have a seat in the armchair", "sit"), ("sit down", "sit"),
    ("lie down on the bed", "lie"), ("lay on the sofa", "lie"), ("get up", "stand"), ("stand up from the chair", "stand"),
    ("grab the mug", "pick_up"), ("fetch the book", "pick_up"), ("take the cup", "pick_up"),
    ("place the cup on the table", "put_down"), ("set it down on the desk", "put_down"), ("put the cup down", "put_down"),
    ("carry the cup to the table", "carry"), ("bring it to the desk", "carry"), ("walk to the desk with the laptop", "carry"),
    ("head over to the fridge", "walk"), ("go to the sofa", "walk"), ("approach the table", "walk"),
    ("drink from the cup", "drink"), ("have a sip", "drink"), ("eat the apple", "eat"), ("read the book", "read_book"),
    ("make a phone call", "phone_call"), ("play video games", "play_gamepad"), ("type on the laptop", "type_laptop"),
    ("change the channel", "use_remote"), ("use the remote", "use"), ("wipe the table", "wipe"), ("pour a drink", "pour"),
    ("wave with your left hand", "wave_left_hand"), ("wave both hands", "wave_both_hands"), ("wave hello", "wave_right_hand"),
    ("raise your hand", "raise_right_hand"), ("raise both hands", "raise_both_hands"), ("take a bow", "bow"),
    ("point over there", "point"), ("stretch your arms", "stretch"), ("look around the room", "look_around"),
    ("crouch down", "squat"), ("turn around", "turn"), ("wait a moment", "idle"), ("touch the table", "touch"),
])
def test_paraphrases_name_the_motion(text, verb):
    assert verbs(text) == [verb]


def test_every_corpus_sentence_is_understood():
    expect = {"sit_down": "sit", "stand_up": "stand", "get_up": "stand", "lie_down": "lie", "read": "read_book",
              "reach": "touch", "wave": "wave_right_hand", "raise_hand": "raise_right_hand"}
    ambiguous = {"use the cup", "raise both hands", "hands up"}  # "use": the object decides; both hands: more exact
    for key, forms in TEMPLATES.items():
        for form in forms:
            text = form.format(obj="cup", dest="table")
            if text not in ambiguous:
                assert verbs(text) == [expect.get(key, key)], text


def test_unknown_clause_is_a_user_error():
    with pytest.raises(UserError, match="cannot understand 'juggle three balls'"):
        decompose("walk to the sofa and juggle three balls")


def test_a_replacement_decomposer_is_used(living):
    class Canned:
        def decompose(self, instruction):
            return steps_from_json([{"verb": "sit", "obj": "the couch"}])

    assert isinstance(Canned(), Decomposer) and isinstance(RuleDecomposer(), Decomposer)
    plan = Planner(living.scene, decomposer=Canned(), grounder=living.grounder).plan("anything", standing(1.5, 0.5))
    assert [s.motion_type for s in plan.stages] == ["walk", "sit_down"] and plan.stages[-1].target == "sofa_0"


# -- grounding -----------------------------------------------------------------------------------
def test_synonyms_and_embeddings_find_objects(living, office):
    at = standing(1.5, 0.5)
    g = living.grounder
    assert g.ground("couch", None, at.pelvis_xy) == "sofa_0"
    assert g.ground("settee", None, at.pelvis_xy) == "sofa_0"
    assert g.ground("mug", None, at.pelvis_xy) == "mug_0"  # a mug and a cup in this room: the word decides
    assert office.grounder.ground("cup", None, at.pelvis_xy) == "mug_0"  # only a mug: "cup" is its synonym
    # no synonym lists these: the sentence embedding finds them
    for phrase, name in (("bookcase", "bookshelf_0"), ("television", "tv_stand_0"), ("teacup", "cup_0")):
        assert g.ground(phrase, None, at.pelvis_xy) == name, phrase
        assert g.category_scores(phrase)[living.scene.index.objects[name].category] >= THRESHOLD
    assert office.grounder.ground("seat", None, at.pelvis_xy).startswith("chair_")


def test_paraphrases_ground_to_the_same_stages(living):
    at = standing(1.5, 0.5)
    ref = living.plan("sit on the sofa", at).as_json()["stages"]
    for text in ("take a seat on the couch", "have a seat on the settee", "sit down on the sofa"):
        assert living.plan(text, at).as_json()["stages"] == ref, text


def test_qualifier_picks_the_chair_near_the_named_furniture(office):
    by_table, by_desk = standing(1.9, -0.5), standing(-0.3, 0.9)
    assert office.plan("sit on the chair by the desk", by_table).stages[-1].target.startswith("office_chair_")
    assert office.plan("sit on the chair next to the dining table", by_desk).stages[-1].target in ("chair_1", "chair_2")
    # without a qualifier: the plain name first, then the nearest
    assert office.plan("sit on the chair", by_desk).stages[-1].target.startswith("chair_")


def test_nearest_candidate_without_qualifier(dining):
    assert dining.plan("sit on a chair", standing(1.9, -0.1)).stages[-1].target == "chair_5"
    assert dining.plan("sit on a chair", standing(-1.9, -0.1)).stages[-1].target == "chair_4"


def test_unknown_object_error_lists_the_scene(living):
    names = list(living.scene.index.objects)
    listed = ", ".join(names[:LIST_NAMES]) + " …"
    with pytest.raises(UserError) as e:
        living.plan("sit on the piano", standing(1.5, 0.5))
    assert str(e.value) == f"no object like 'piano' in living_room_01; objects: {listed}"
    with pytest.raises(UserError, match=r"cannot pick up the sofa \(sofa_0\)"):
        living.plan("pick up the sofa", standing(1.5, 0.5))


# -- stages --------------------------------------------------------------------------------------
def _check_floor(planner, plan):
    for s in plan.stages:
        if s.kind == "locomotion":
            assert planner.scene.index.inside(s.pelvis_goal), s.text
            assert planner.nav.is_walkable(s.pelvis_goal), s.text


def test_pick_up_then_sit(living):
    scene = living.scene
    plan = living.plan("pick up the cup and sit on the sofa", standing(1.5, 0.5))
    assert [s.kind for s in plan.stages] == ["locomotion", "reach", "locomotion", "scene_interaction"]
    assert [s.motion_type for s in plan.stages] == ["walk", "pick_up", "carry", "sit_down"]
    assert [s.text for s in plan.stages] == ["walk to the cup", "pick up the cup", "carry the cup to the sofa",
                                             "sit on the sofa"]
    walk, reach, carry, sit = plan.stages
    assert plan.instruction == "pick up the cup and sit on the sofa"
    # the hand goal is the cup's grasp site; the walk ends 0.45-0.75 m from it on the planning map
    np.testing.assert_allclose(reach.hand_goal, site_xpos(scene, "cup_0:grasp"), atol=1e-9)
    assert reach.target == "cup_0" and reach.anchor == "grasp" and reach.hand in ("left", "right")
    assert 0.45 <= np.linalg.norm(walk.pelvis_goal - reach.hand_goal[:2]) <= 0.75
    # well within arm's reach when there is floor for it, and the walk must arrive close to its spot
    assert APPROACH_NEAR[0] <= np.linalg.norm(walk.pelvis_goal - reach.hand_goal[:2]) <= APPROACH_NEAR[1]
    assert walk.arrive_m == REACH_ARRIVE and carry.arrive_m is None
    assert scene.walkable(PLAN_CLEARANCE).is_walkable(walk.pelvis_goal)
    # sitting: the walk ends in front of the chosen anchor, the pelvis goal is the corpus's sit target
    a = next(a for a in scene.index.objects["sofa_0"].anchors if a.name == sit.anchor_site)
    front = a.pos[:2] + 0.6 * np.array([math.cos(a.facing), math.sin(a.facing)])
    assert np.linalg.norm(carry.pelvis_goal - front) <= 0.4 + 0.6
    np.testing.assert_allclose(sit.pelvis_goal, sit_target(scene.grid(), scene.index.bounds, a.pos, a.facing)[:2])
    assert sit.target == "sofa_0" and sit.anchor == "sit"
    final = plan.final_state
    assert (final.posture, final.held, final.seat) == ("sitting", "cup_0", "sofa_0")
    _check_floor(living, plan)


def test_it_is_the_held_object_and_objects_move(living):
    scene = living.scene
    first = living.plan("grab the remote", standing(1.5, 0.5))
    assert first.final_state.held == "remote_0"
    second = living.plan("put it on the side table", first.final_state)
    carry, release = second.stages
    assert (carry.motion_type, carry.text) == ("carry", "carry the remote to the side table")
    assert release.kind == "release" and release.target == "remote_0" and release.support == "side_table_0"
    assert release.text == "put the remote on the side table" and release.hand == first.final_state.hand
    place = scene.index.objects["side_table_0"].anchor("place")
    data = scene.make_data()
    body = scene.index.objects["remote_0"]
    offset = data.xpos[body.body_id][2] - body.aabb[0, 2]
    assert release.hand_goal[2] == pytest.approx(place.pos[2] + offset + 0.002)
    assert np.all(np.abs(release.hand_goal[:2] - place.pos[:2]) <= 0.7 * place.size[:2] + 1e-9)
    assert second.final_state.held is None
    # the remote now lies on the side table: picking it up again reaches there
    third = living.plan("pick up the remote", second.final_state)
    assert np.linalg.norm(third.stages[-1].hand_goal[:2] - place.pos[:2]) < 0.3
    # "it" after a pick up in the same instruction
    plan = living.plan("pick up the book and put it on the coffee table", standing(1.5, 0.5))
    assert plan.stages[-1].target == plan.stages[1].target and plan.stages[-1].support == "coffee_table_0"
    _check_floor(living, plan)


def test_put_down_point_lies_inside_where_the_rollout_lets_go(living):
    """From every side of the (cleared) side table the place point is PLACE_MARGIN_M inside the region
    where the rollout lets go (OVER_SURFACE_M in from the edges): an object carried to within that of it
    is over the surface (the nearest point at 0.7 of a 15 cm half extent was 1.5 mm from that region's
    edge)."""
    from hsi_sim.vocabulary.actions import OVER_SURFACE_M, PLACE_MARGIN_M

    table = living.scene.index.objects["side_table_0"]
    place = next(a for a in table.anchors if a.kind == "place")
    c, s = np.cos(place.facing), np.sin(place.facing)
    for angle in np.linspace(0.0, 2 * np.pi, 8, endpoint=False):
        living.reset()
        mug = living.object_pose["mug_0"].copy()
        mug[:3] = (0.0, -0.6, 0.43)  # off the side table, onto the coffee table
        living.set_object_poses({"mug_0": mug})
        start = living.nav.nearest_walkable(place.pos[:2] + 1.2 * np.array([np.cos(angle), np.sin(angle)]), 3.0)
        first = living.plan("grab the remote", standing(*start))
        goal = living.plan("put it on the side table", first.final_state).stages[-1].hand_goal
        d = goal[:2] - place.pos[:2]
        local = np.abs([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
        assert np.all(local <= place.size[:2] - OVER_SURFACE_M - PLACE_MARGIN_M + 1e-9), (angle, local)
    living.reset()


def test_put_down_avoids_objects_already_on_the_surface(living):
    """A put-down target whose spot another object covers moves to a free part of the surface."""
    first = living.plan("grab the remote", standing(1.5, 0.5))
    free = living.plan("put it on the side table", first.final_state).stages[-1].hand_goal
    living.reset()
    first = living.plan("grab the remote", standing(1.5, 0.5))
    vase = living.object_pose["vase_0"].copy()
    vase[:3] = free  # the vase stands exactly where the remote would go
    living.set_object_poses({"vase_0": vase})
    moved = living.plan("put it on the side table", first.final_state).stages[-1].hand_goal
    assert float(np.linalg.norm(moved[:2] - vase[:2])) > 0.05
    rest = living._initial_pose["remote_0"]
    assert _depth_at_any_yaw(living, "remote_0", moved, rest) <= TOUCH_M  # into neither the vase nor the mug
    assert _depth_at_any_yaw(living, "remote_0", free, rest) > TOUCH_M  # where it went before, it would be
    place = living.scene.index.objects["side_table_0"].anchor("place")
    assert np.all(np.abs(moved[:2] - place.pos[:2]) <= 0.7 * place.size[:2] + 1e-9) and moved[2] == free[2]
    living.reset()


def _depth_at_any_yaw(planner, name, at, rest):
    """The deepest contact (m) of ``name`` standing as it rests at ``at`` (3,), over the YAWS the room search tries."""
    from scipy.spatial.transform import Rotation

    from hsi_sim.planner.placing import YAWS
    from hsi_sim.scene.contact import penetration

    turn = Rotation.from_quat(rest[3:], scalar_first=True)
    return max(penetration(planner.scene, name, np.r_[at, (Rotation.from_euler("z", a) * turn).as_quat(
        scalar_first=True)], planner.object_pose) for a in YAWS)


def test_a_put_down_needs_room_on_the_surface(living):
    """A side table the box covers has no room for the vase: the plan stops with one line that says so
    (and what to do); the bookshelf's shelves have room for the box between their sides, and the
    point the search gives puts it into nothing there; the eval samples only put-downs with room."""
    from hsi_sim.eval.trials import _candidates
    from hsi_sim.planner.placing import has_room

    table = living.scene.index.objects["side_table_0"].anchor("place")
    box, mug = living.object_pose["box_0"].copy(), living.object_pose["mug_0"].copy()
    box[:3] = (*table.pos[:2], table.pos[2] + 0.001)
    mug[:3] = (0.0, -0.6, 0.43)
    living.set_object_poses({"box_0": box, "mug_0": mug})
    first = living.plan("grab the cup", standing(1.5, 0.5))
    with pytest.raises(UserError, match=r"no room for the cup on the side table \(side_table_0\).*clear it first"):
        living.plan("put it on the side table", first.final_state)
    assert not has_room(living.scene, "cup_0", "side_table_0", living.object_pose)
    living.reset()
    assert has_room(living.scene, "cup_0", "side_table_0", living.object_pose)
    first = living.plan("grab the box", standing(1.5, 0.5))
    put = living.plan("put it on the bookshelf", first.final_state).stages[-1]
    assert put.support == "bookshelf_0"
    assert _depth_at_any_yaw(living, "box_0", put.hand_goal, living._initial_pose["box_0"]) <= TOUCH_M
    living.reset()
    pairs = {tuple(p) for p, _xy in _candidates(living.scene, "pick_and_place")}
    assert (("pick_up", "cup"), ("put_on", "side_table")) in pairs


def test_explicit_goals_override_grounding(living):
    at = standing(1.5, 0.5)
    (walk,) = living.plan("walk over there", at, np.array([-1.0, 1.0, 0.0])).stages
    np.testing.assert_allclose(walk.pelvis_goal, [-1.0, 1.0])
    assert walk.kind == "locomotion" and walk.text == "walk forward"
    (walk,) = living.plan("walk to the sofa", at, np.array([-1.0, 1.0])).stages
    np.testing.assert_allclose(walk.pelvis_goal, [-1.0, 1.0])
    goal = site_xpos(living.scene, "cup_0:grasp") + [0.02, 0.0, 0.03]
    reach = living.plan("pick up the cup", at, goal).stages[-1]
    np.testing.assert_allclose(reach.hand_goal, goal)
    reach = living.plan("pick up", at, goal).stages[-1]
    assert reach.target == "cup_0"
    put_goal = np.array([0.1, -0.5, 0.47])
    release = living.plan("pick up the cup and put it down", at, put_goal).stages[-1]
    np.testing.assert_allclose(release.hand_goal, put_goal)
    assert release.support == "coffee_table_0"
    with pytest.raises(UserError, match="inside furniture"):
        living.plan("walk", at, np.array([0.0, -2.0, 0.0]))  # the sofa
    with pytest.raises(UserError, match="outside the room"):
        living.plan("walk", at, np.array([9.0, 0.0, 0.0]))


def test_standing_up_follows_the_posture(living):
    sitting = CharacterState(np.array([0.58, -1.78]), math.pi / 2, "sitting", seat="sofa_0")
    (up,) = living.plan("get up", sitting).stages
    assert (up.kind, up.motion_type, up.target) == ("scene_interaction", "stand_up", "sofa_0")
    lying = CharacterState(np.array([-0.07, -1.83]), math.pi, "lying", seat="sofa_0")
    plan = living.plan("stand up and walk to the tv", lying)
    assert [s.motion_type for s in plan.stages] == ["get_up", "walk"]
    assert plan.final_state.posture == "standing"
    assert living.plan("stand up", standing(1.5, 0.5)).stages == []
    plan = living.plan("lie on the couch", standing(1.5, 0.5))
    assert [s.motion_type for s in plan.stages] == ["walk", "lie_down"]
    np.testing.assert_allclose(plan.stages[-1].pelvis_goal, living.scene.index.objects["sofa_0"].anchor("lie").pos[:2])
    _check_floor(living, plan)


def test_hand_held_actions_and_gestures(living):
    at = standing(1.5, 0.5)
    plan = living.plan("drink from the mug", at)
    assert [s.kind for s in plan.stages] == ["locomotion", "reach", "hand_held"]
    drink = plan.stages[-1]
    assert (drink.motion_type, drink.text, drink.target, drink.need_scene) == ("drink", "drink from the mug", "mug_0", False)
    # holding it already: only the action
    again = living.plan("take a sip from it", plan.final_state)
    assert [s.motion_type for s in again.stages] == ["drink"]
    assert [s.motion_type for s in living.plan("use the remote", at).stages][-1] == "use_remote"
    with pytest.raises(UserError, match="cannot drink from the vase"):
        living.plan("drink from the vase", at)
    (wave,) = living.plan("wave with your left hand", standing(-1.0, 1.0)).stages
    assert (wave.kind, wave.motion_type, wave.text, wave.need_scene, wave.target) == \
        ("hand_held", "wave_left_hand", "wave", False, None)


def test_stage_texts_are_training_sentences():
    assert stage_text("walk", "sofa") == "walk to the sofa"
    assert stage_text("put_down", "cup", "coffee_table") == "put the cup on the coffee table"
    assert stage_text("carry", "book", "bookshelf") == "carry the book to the bookshelf"
    assert stage_text("raise_both_hands") == "raise your hand"
    assert stage_text("walk_free") == "walk forward"


def test_unreachable_target_names_it(living):
    pose = living.object_pose["cup_0"].copy()
    pose[:3] = [6.0, 6.0, 0.5]  # far outside the room
    with pytest.raises(UserError, match=r"cannot reach the cup \(cup_0\)"):
        living.plan("pick up the cup", standing(1.5, 0.5), object_poses={"cup_0": pose})


def test_goals_stay_on_the_floor_in_several_rooms(office, dining):
    for planner, text, at in ((office, "get the bottle, then go to the desk and put it there", standing(-0.3, 0.9)),
                              (office, "walk to the desk and sit down", standing(1.9, -0.5)),
                              (dining, "pick up the plate and put it on the cabinet", standing(1.9, -1.5)),
                              (dining, "go to the bookshelf and bow", standing(1.9, 1.0))):
        plan = planner.plan(text, at)
        assert plan.stages, text
        _check_floor(planner, plan)


def test_walk_to_a_point_while_carrying_names_the_nearest_furniture():
    """"walk here" with a goal point and an object in hand: every corpus carry text names a
    destination, so the stage says the furniture nearest the point (this raised StopIteration)."""
    scene = load_scene("living_room_01")
    state = CharacterState(np.array([-1.3, -0.6]), 1.15, held="cup_0", hand="right")
    plan = Planner(scene).plan("walk here", state, np.array([1.0, -1.0]))
    (stage,) = plan.stages
    assert stage.motion_type == "carry" and stage.text.startswith("carry the cup to the ")
    np.testing.assert_allclose(stage.pelvis_goal, [1.0, -1.0])


def test_lie_down_where_both_sides_of_the_sofa_are_blocked(living, monkeypatch):
    """A sofa whose spots LIE_SIDE m to either side are not free (as with a coffee table in front of
    it in the procedural rooms) is still lain on: from the free floor cell LIE_AROUND m from its lie
    anchor most to one side of it, not refused."""
    from hsi_sim.planner.planner import LIE_AROUND

    start = standing(1.5, 0.5)
    usual = living.plan("lie down on the sofa", start).stages
    lie = next(a for a in living.scene.index.anchors if a.name == usual[-1].anchor_site)
    monkeypatch.setattr(living.nav, "nearest_walkable", lambda xy, radius: None)  # both sides blocked
    walk, down = living.plan("lie down on the sofa", start).stages
    assert down.motion_type == "lie_down" and down.anchor_site == lie.name
    d = float(np.linalg.norm(walk.pelvis_goal - lie.pos[:2]))
    assert LIE_AROUND[0] - 0.05 <= d <= LIE_AROUND[1] + 0.05
    side = np.array([-math.sin(lie.facing), math.cos(lie.facing)])
    assert abs((walk.pelvis_goal - lie.pos[:2]) @ side) / d >= 0.5  # beside it, not at its head or feet
    assert bool(living.nav.is_walkable(walk.pelvis_goal[None])[0])


def test_spots_are_the_ones_the_character_walks_to_soonest():
    """Behind a row of desks the touch spot nearest in a straight line is a long walk round them; the
    planner takes the spot in the band with the shortest walk (within a 4 cm cell of the least)."""
    from hsi_sim.planner.planner import TOUCH_APPROACH

    planner = Planner(load_scene("office_02"))
    start = standing(-0.8, 1.75, math.radians(-102.0))
    (walk, touch) = planner.plan("touch the mug", start).stages
    walks = planner.map.walking_distance(start.pelvis_xy, snap=1.0)[planner.map.walkable]
    band = np.linalg.norm(planner._map_xy - touch.hand_goal[:2], axis=1)
    band = (band >= TOUCH_APPROACH[0]) & (band <= TOUCH_APPROACH[1])
    chosen = int(np.argmin(np.linalg.norm(planner._map_xy - walk.pelvis_goal, axis=1)))
    assert walks[chosen] <= walks[band].min() + planner.map.cell
    straight = np.flatnonzero(band)[np.argmin(np.linalg.norm(planner._map_xy[band] - start.pelvis_xy, axis=1))]
    assert walks[straight] > walks[chosen] + 0.5  # the old choice: the nearest in a straight line


def test_of_several_the_one_picked_up_is_one_that_has_room_where_it_goes(living):
    """"pick up the book and put it on the side table": the nearest book lies flat and the mug leaves
    it no room there, so the planner takes the nearest book that has room (one standing on the shelf);
    "pick up the book" alone takes the nearest."""
    from hsi_sim.planner.placing import has_room

    start = standing(0.6, -1.2)
    assert living.plan("pick up the book", start).stages[-1].target == "book_0"
    living.reset()
    assert not has_room(living.scene, "book_0", "side_table_0", living.object_pose)
    plan = living.plan("pick up the book and put it on the side table", start)
    reach, release = (next(s for s in plan.stages if s.kind == k) for k in ("reach", "release"))
    assert reach.target != "book_0" and living.scene.index.objects[reach.target].category == "book"
    assert release.target == reach.target and release.support == "side_table_0"
    assert has_room(living.scene, reach.target, "side_table_0", living._initial_pose)
    living.reset()
