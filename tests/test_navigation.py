import mujoco
import numpy as np
import pytest

from hsi_sim.errors import UserError
from hsi_sim.scene import load_scene
from hsi_sim.scene.navigation import WalkableMap, off_path, remaining_length, remaining_path, steering_point
from hsi_sim.scene.occupancy import build_grid
from hsi_sim.scene.room import build_room


@pytest.fixture(scope="module")
def blocked_room():
    """A 6 x 4 m room with a long table across the middle, leaving a gap at one end."""
    spec = build_room(size=(6.0, 4.0), furnished=False)
    t = spec.worldbody.add_body(name="table_1", pos=[0.0, -0.4, 0.0])
    t.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.4, 1.6, 0.37], pos=[0, 0, 0.37])
    scene = load_scene(spec)
    grid = build_grid(scene.model, scene.make_data(), scene.index.bounds, height=2.0)
    return WalkableMap.from_grid(grid)


def test_path_goes_around_a_blocking_table(blocked_room):
    nav = blocked_room
    start, goal = np.array([-2.0, -0.5]), np.array([2.0, -0.5])
    assert nav.is_walkable(start) and nav.is_walkable(goal)
    assert not nav.line_walkable(start, goal)  # the table is in the way
    path = nav.shortest_path(start, goal)
    np.testing.assert_allclose(path[0], start)
    np.testing.assert_allclose(path[-1], goal)
    assert all(nav.line_walkable(a, b) for a, b in zip(path[:-1], path[1:]))
    assert path[:, 1].max() > 1.2 + 0.25 - 0.05  # around the free end of the table (y > 1.2)
    length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
    assert 5.0 < length < 7.0


def test_clearance_from_furniture_and_walls(blocked_room):
    nav = blocked_room
    assert not nav.is_walkable(np.array([0.0, 0.0]))  # on the table
    assert not nav.is_walkable(np.array([0.55, 0.0]))  # 0.15 m from its side: too close
    assert nav.is_walkable(np.array([0.75, 0.0]))
    assert not nav.is_walkable(np.array([2.85, 1.0]))  # against the wall


def test_subgoal_is_straight_walkable_towards_the_goal(blocked_room):
    nav = blocked_room
    start, goal = np.array([-2.0, -0.5]), np.array([2.0, -0.5])
    path = nav.shortest_path(start, goal)
    sub = nav.subgoal(start, path, lookahead=1.5)
    assert nav.line_walkable(start, sub)
    assert 0.5 < np.linalg.norm(sub - start) <= 1.5 + 1e-9
    open_goal = np.array([-2.0, 1.0])
    sub2 = nav.subgoal(start, nav.shortest_path(start, open_goal), lookahead=3.0)
    np.testing.assert_allclose(sub2, open_goal, atol=0.03)


def test_subgoal_ignores_the_part_of_the_path_already_walked(blocked_room):
    """Halfway along a path planned from the start, the sub-goal lies ahead (closer to the goal than
    the character), never back towards the start."""
    nav = blocked_room
    start, goal = np.array([-2.0, -0.5]), np.array([2.0, -0.5])
    path = nav.shortest_path(start, goal)
    lengths = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))]
    for frac in (0.3, 0.5, 0.7):
        s = frac * lengths[-1]
        k = int(np.searchsorted(lengths, s)) - 1
        here = path[k] + (path[k + 1] - path[k]) * (s - lengths[k]) / (lengths[k + 1] - lengths[k])
        sub = nav.subgoal(here, path, lookahead=1.5)
        assert remaining_length(sub, path) < remaining_length(here, path) - 0.3
        point = steering_point(nav, here, path, 1.5, 0.8)
        assert remaining_length(point, path) < remaining_length(here, path)


def test_steering_from_inside_the_clearance_band_follows_the_path(blocked_room):
    """A walk along the table's side that cut in 0.15 m from it (inside the 0.25 m clearance band, off
    the map) still steers along the path; tested from its own position no line was walkable, and the
    goal pointed across the way, back and forth between the band and the path (office_02's walks)."""
    nav = blocked_room
    path = nav.shortest_path(np.array([0.75, -1.5]), np.array([0.75, 1.0]))
    here = np.array([0.55, -0.5])
    assert not nav.is_walkable(here)
    way = steering_point(nav, here, path, 1.5, 0.8) - here
    assert way[0] > 0.0 and way[1] > 0.4  # back onto the map and on up the side of the table
    assert np.degrees(np.arctan2(way[0], way[1])) < 60.0  # at a slant, not straight out to the path beside it


def test_segments_tested_together_match_one_by_one(blocked_room):
    """``lines_walkable`` samples each segment at the points a lone ``line_walkable`` test of it
    would (every cell/2, ends included): the same verdicts for segments of any length, crossing the
    table or not, from on and off the map."""
    nav = blocked_room
    rng = np.random.default_rng(3)

    def one(a, b):  # the lone test, written out
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / (0.5 * nav.cell))) + 1)
        return bool(np.all(nav.is_walkable(a + np.linspace(0.0, 1.0, n)[:, None] * (b - a))))
    for _ in range(40):
        a = rng.uniform([-2.8, -1.8], [2.8, 1.8])
        bs = a + rng.normal(0.0, 1.5, size=(25, 2)) * rng.uniform(0.0, 1.0, size=(25, 1))
        got = nav.lines_walkable(a, bs)
        assert got.tolist() == [one(a, b) for b in bs]
    assert 0 < sum(nav.lines_walkable(np.array([-2.0, -0.5]), rng.uniform(-3, 3, (200, 2)))) < 200


def test_off_path_and_remaining_path():
    path = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]])
    assert off_path(np.array([1.0, 0.3]), path) == pytest.approx(0.3)
    assert off_path(np.array([2.5, 1.0]), path) == pytest.approx(0.5)
    np.testing.assert_allclose(remaining_path(np.array([1.0, 0.3]), path), [[1.0, 0.0], [2.0, 0.0], [2.0, 2.0]])
    assert remaining_length(np.array([2.4, 1.0]), path) == pytest.approx(1.0)


def test_clear_errors_for_bad_goals(blocked_room):
    nav = blocked_room
    with pytest.raises(UserError, match="inside furniture"):
        nav.shortest_path(np.array([-2.0, -0.5]), np.array([0.0, 0.0]))
    with pytest.raises(UserError, match="start"):
        nav.shortest_path(np.array([0.0, 0.0]), np.array([2.0, -0.5]))
    with pytest.raises(UserError, match="off the floor|inside furniture"):
        nav.shortest_path(np.array([-2.0, -0.5]), np.array([9.0, 9.0]))
    snapped = nav.shortest_path(np.array([-2.0, -0.5]), np.array([0.55, 0.0]), snap=0.4)
    assert nav.is_walkable(snapped[-1])


def test_unreachable_goal():
    spec = build_room(size=(6.0, 4.0), furnished=False)
    wall = spec.worldbody.add_body(name="divider_1", pos=[0.0, 0.0, 0.0])
    wall.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.05, 2.0, 1.0], pos=[0, 0, 1.0])
    scene = load_scene(spec)
    nav = WalkableMap.from_grid(build_grid(scene.model, scene.make_data(), scene.index.bounds, height=2.0))
    with pytest.raises(UserError, match="cannot be reached"):
        nav.shortest_path(np.array([-2.0, 0.0]), np.array([2.0, 0.0]))


def test_blocked_pairs_protocol(blocked_room):
    pairs = blocked_room.sample_blocked_pairs(20, np.random.default_rng(0))
    assert len(pairs) == 20
    for a, b in pairs:
        assert blocked_room.is_walkable(a) and blocked_room.is_walkable(b)
        assert not blocked_room.line_walkable(a, b) and np.linalg.norm(a - b) >= 2.0


def test_navigate_cli(tmp_path, capsys):
    import json

    from hsi_sim.cli.main import main

    spec = build_room(size=(6.0, 4.0), furnished=False)
    t = spec.worldbody.add_body(name="table_1", pos=[0.0, -0.4, 0.0])
    t.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.4, 1.6, 0.37], pos=[0, 0, 0.37])
    path = tmp_path / "room.xml"
    path.write_text(spec.to_xml())
    assert main(["navigate", "--scene", str(path), "--start", "-2", "-0.5", "--goal", "2", "-0.5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["length_m"] > 5.0 and not out["straight_line_walkable"]
    assert main(["navigate", "--scene", str(path), "--start", "-2", "-0.5", "--goal", "0", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "inside furniture" in err[0]
    assert main(["navigate", "--scene", "atlantis_01", "--start", "0", "0", "--goal", "1", "1"]) == 2
    assert "unknown scene 'atlantis_01'" in capsys.readouterr().err
