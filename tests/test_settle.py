import numpy as np
import pytest

from hsi_sim import skeleton as sk
from hsi_sim.corpus import settle as st
from hsi_sim.scene.occupancy import OccupancyGrid

_PARENTS = np.array(sk.PARENTS[1:])
BOUNDS = np.array([-1.5, -1.5, 1.5, 1.5])


def _block(lo, hi, voxel: float = 0.02) -> OccupancyGrid:
    """A 3 x 3 x 2.4 m grid with one occupied box [lo, hi] (m)."""
    shape = (150, 150, 120)
    origin = np.array([-1.5, -1.5, 0.0])
    grid = OccupancyGrid(np.zeros(shape, dtype=bool), origin, voxel)
    c = [grid.centres(a) for a in range(3)]
    inside = [(ci >= l) & (ci <= h) for ci, l, h in zip(c, lo, hi)]
    grid.occupied[np.ix_(*inside)] = True
    return grid


def _penetration(joints: np.ndarray, grid: OccupancyGrid, bounds: np.ndarray = BOUNDS) -> np.ndarray:
    """P_t (T,) of the metric: sum of skin depths (m) of the fitted default humanoid."""
    from hsi_sim.checks.metrics import scene_sdf
    from hsi_sim.checks.surface import world_points

    r, surface, _ = st._skin()
    res = r.solve(joints)
    sdf = scene_sdf(grid, bounds, world_points(surface, res.humanoid, res.qpos))
    return np.maximum(-sdf, 0.0).sum(axis=1)


@pytest.fixture(scope="module")
def standing() -> np.ndarray:
    from hsi_sim.corpus.interactions import rest_pose
    from hsi_sim.paths import mocap_root

    if mocap_root() is None:  # the relaxed standing pose is a frame of a real clip
        pytest.skip("motion data not found (HSI_SIM_MOCAP)")

    return np.repeat(rest_pose((0.0, 0.0), 0.0)[None], 40, axis=0)


def _lengths(j: np.ndarray) -> np.ndarray:
    return np.linalg.norm(j[:, 1:] - j[:, _PARENTS], axis=-1)


def test_settle_moves_a_standing_body_out_of_a_table_with_the_feet_in_place(standing):
    # a table-high block whose near face is a few cm into the front of the thighs and hands
    # (the knees and feet are clear below it)
    grid = _block((0.1, -0.6, 0.58), (0.7, 0.6, 0.9))
    before = _penetration(standing, grid)
    assert before.mean() > 3.0  # the setup does penetrate (m, summed over skin points)
    out = st.settle(standing, grid, BOUNDS, stride=1)
    after = _penetration(out.joints, grid)
    assert after.mean() < 0.05 * before.mean() and after.max() < 0.5
    # moved back (away from the block, -x), sideways and vertically only a little
    assert np.all(out.offset[:, 0] < -0.02) and np.abs(out.offset[:, 1:]).max() < 0.02
    # feet locked on the floor, bones keep their lengths
    np.testing.assert_allclose(out.joints[:, list(sk.FEET)], standing[:, list(sk.FEET)], atol=1e-9)
    np.testing.assert_allclose(_lengths(out.joints), _lengths(standing), atol=1e-6)


def test_apply_offset_keeps_a_locked_hand(standing):
    d = np.tile([0.0, 0.0, -0.04], (len(standing), 1))
    hands = np.tile([0.0, 1.0], (len(standing), 1))
    out = st.apply_offset(standing, d, st.foot_locks(standing), hands)
    right = [sk.INDEX[n] for n in ("right_wrist", "right_index1", "right_ring1")]
    np.testing.assert_allclose(out[:, right], standing[:, right], atol=1e-6)
    np.testing.assert_allclose(out[:, sk.INDEX["left_index1"]], standing[:, sk.INDEX["left_index1"]] + d, atol=1e-9)
    np.testing.assert_allclose(_lengths(out), _lengths(standing), atol=1e-6)
    # a locked hand the arm cannot reach any more bounds the offset (arm ball)
    c, r = st.arm_balls(standing, hands)
    away = st.constrain(np.tile([-0.1, 0.0, 0.0], (len(standing), 1)), c, r)
    assert np.all(np.linalg.norm(away - c[:, 1], axis=1) <= r[:, 1] + 1e-9)


def test_settle_leaves_a_clear_body_alone(standing):
    grid = _block((1.0, 1.0, 0.0), (1.4, 1.4, 0.5))
    out = st.settle(standing, grid, BOUNDS)
    np.testing.assert_array_equal(out.joints, standing)
    assert not out.offset.any()


def test_smooth_offsets_hold_a_peak_and_ease_in():
    d = np.zeros((81, 3))
    d[40, 0] = 0.05
    s = st.smooth_offsets(d)
    assert s[40, 0] > 0.045 and s[0, 0] < 1e-4 and np.all(np.abs(np.diff(s[:, 0])) < 0.01)


def test_sitting_on_a_sofa_rests_on_the_cushion():
    """The sofa of living_room_01 is deep (its base reaches 0.5 m in front of the anchor): the
    character sits forward with the shins clear, and after settling the seated frame neither
    sinks into the seat nor floats above it."""
    from hsi_sim.corpus import interactions as ia
    from hsi_sim.corpus.build import SequenceBuilder, _database
    from hsi_sim.corpus.seating import seat_front, sit_target
    from hsi_sim.scene import load_scene

    if not ia.mocap_available():
        pytest.skip("mocap clips (CMU, Bandai-Namco) not found")
    scene = load_scene("living_room_01")
    grid, bounds = scene.grid(), scene.index.bounds
    anchor = next(a for a in scene.object("sofa_0").anchors if a.kind == "sit")
    assert seat_front(grid, bounds, anchor.pos, anchor.facing) > 0.35
    target = sit_target(grid, bounds, anchor.pos, anchor.facing)
    assert 0.1 < np.linalg.norm(target[:2] - anchor.pos[:2]) <= 0.3
    b = SequenceBuilder(scene, _database(), np.random.default_rng(4), settle_motion=False)
    b.start(b._approach(anchor.pos, 1.5, 3.0), 0.0)
    assert b.sit("sofa_0")
    joints = np.concatenate(b.pieces)
    seated = next(s.key_frame for s in b.segments if s.motion_type == "sit_down")
    out = st.settle(joints, grid, bounds, b.hand_intervals(len(joints)))
    landing, hold = slice(seated, seated + 8), slice(seated + 8, seated + 20)
    assert _penetration(joints[hold], grid, bounds).min() > 1.0  # the synthesizer alone sinks in
    assert _penetration(out.joints[hold], grid, bounds).max() < 0.1
    assert _penetration(out.joints[landing], grid, bounds).max() < 2.0  # the offset eases in
    # resting on the seat: the lowest skin point over the cushion is within 2 cm of it
    from hsi_sim.checks.metrics import scene_sdf
    from hsi_sim.checks.surface import world_points

    r, surface, _ = st._skin()
    res = r.solve(out.joints[seated + 10: seated + 11])
    assert scene_sdf(grid, bounds, world_points(surface, res.humanoid, res.qpos)).min() < 0.02
