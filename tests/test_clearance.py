import numpy as np
import pytest

from hsi_sim import skeleton as sk
from hsi_sim.corpus import clearance as cl
from hsi_sim.corpus import interactions as ia

mocap = pytest.mark.skipif(not ia.mocap_available(), reason="mocap clips (CMU, Bandai-Namco) not found")

#: a kitchen counter 0.9 m high whose front is 0.45 m ahead of a character at the origin facing +x
COUNTER = ((0.45, -1.0, 0.0), (1.1, 1.0, 0.9))
#: a jar standing 0.3 m deep on it, grasped at 0.98 m
JAR = np.array([0.75, -0.15, 0.98, 1.0, 0.0, 0.0, 0.0])


def boxes_sdf(*boxes: tuple[tuple[float, float, float], tuple[float, float, float]]) -> cl.SDF:
    """Exact signed distance (m) to a union of axis-aligned boxes (lo, hi)."""
    def sdf(p: np.ndarray) -> np.ndarray:
        p = np.asarray(p, dtype=np.float64).reshape(-1, 3)
        out = np.full(len(p), np.inf)
        for lo, hi in boxes:
            lo, hi = np.array(lo), np.array(hi)
            q = np.abs(p - 0.5 * (lo + hi)) - 0.5 * (hi - lo)
            out = np.minimum(out, np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0))
        return out
    return sdf


def test_swivel_turns_the_pole_about_the_chain_axis():
    pole = np.array([1.0, 0.0, 0.0])
    out = cl.swivel(pole, np.zeros(3), np.array([0.0, 0.0, -0.5]), np.array([0.0, 90.0, 180.0, 37.0]))
    assert np.allclose(out[0], pole)
    assert np.allclose(np.abs(out[1]), [0.0, 1.0, 0.0])
    assert np.allclose(out[2], -pole)
    assert np.allclose(np.linalg.norm(out, axis=1), 1.0) and np.allclose(out[:, 2], 0.0)


def test_scene_sdf_takes_the_nearer_of_walls_and_furniture():
    class Grid:  # an empty room: the grid is 1 m from everything
        def signed_distance(self, p):
            return np.ones(p.shape[:-1])

    sdf = cl.scene_sdf(Grid(), np.array([-2.0, -1.0, 2.0, 1.0]))
    d = sdf(np.array([[0.0, 0.0, 1.0], [1.9, 0.0, 1.0], [0.0, 1.2, 1.0]]))
    assert np.allclose(d, [1.0, 0.1, -0.2])


@mocap  # the relaxed standing pose is a frame of a real clip
def test_skin_depth_is_zero_in_the_open_and_grows_inside():
    pose = ia.rest_pose((0.0, 0.0), 0.0)[None]
    assert cl.skin_depth(pose, boxes_sdf(((2.0, 2.0, 0.0), (3.0, 3.0, 1.0))))[0] == 0.0
    shallow = cl.skin_depth(pose, boxes_sdf(((0.10, -1.0, 0.0), (1.0, 1.0, 2.0))))[0]
    deep = cl.skin_depth(pose, boxes_sdf(((0.05, -1.0, 0.0), (1.0, 1.0, 2.0))))[0]
    assert 0.0 < shallow < deep
    arms = cl.skin_depth(pose, boxes_sdf(((0.05, -1.0, 0.0), (1.0, 1.0, 2.0))), cl.arm_bodies("right"))[0]
    assert arms < deep


@mocap
@pytest.mark.parametrize("hand", ["right", "left"])
def test_pick_up_from_a_counter_keeps_the_body_out_of_it(hand):
    """Without the scene the jar 0.3 m deep is reached through the counter (forearm and legs inside);
    with it the character stands back, lifts the hand over the edge and keeps the arm out."""
    sdf = boxes_sdf(COUNTER)
    start = ia.rest_pose((0.0, 0.0), 0.0)
    blind = ia.pick_up(start, JAR, None, hand, np.random.default_rng(3), "jar")
    seen = ia.pick_up(start, JAR, None, hand, np.random.default_rng(3), "jar", sdf=sdf)
    forearm = cl.arm_bodies(hand)[1:2]
    assert cl.skin_depth(blind.joints[::2], sdf).mean() > 2.0
    assert cl.skin_depth(blind.joints[::2], sdf, forearm).max() > 5.0
    assert cl.skin_depth(seen.joints[::2], sdf).mean() < 0.5
    assert cl.skin_depth(seen.joints[::2], sdf, forearm).max() < 1.5
    c = seen.events[f"contact_{hand}"]
    assert np.linalg.norm(seen.joints[c, sk.INDEX[f"{hand}_index1"]] - JAR[:3]) < 0.01
    assert np.abs(seen.joints[0] - start).max() < 0.01
    # no elbow flip from the re-solved hand path (a flip moves the elbow ~0.2 m in one frame)
    elbow = seen.joints[:, sk.INDEX[f"{hand}_elbow"]]
    assert np.linalg.norm(np.diff(elbow, axis=0), axis=1).max() < 0.15


@mocap
def test_put_down_on_a_counter_keeps_the_body_out_of_it():
    sdf = boxes_sdf(COUNTER)
    start = ia.rest_pose((0.0, 0.0), 0.0)
    held = ia.pick_up(start, np.array([-0.5, 0.1, 0.8, 1.0, 0.0, 0.0, 0.0]), None, "right", np.random.default_rng(4), "cup")
    place = np.array([0.72, -0.1, 0.95])
    blind = ia.put_down(held.joints[-1], held.object_pose[-1], place, "right", np.random.default_rng(5), "cup")
    seen = ia.put_down(held.joints[-1], held.object_pose[-1], place, "right", np.random.default_rng(5), "cup", sdf=sdf)
    assert cl.skin_depth(blind.joints[::2], sdf).mean() > 5.0
    assert cl.skin_depth(seen.joints[::2], sdf).mean() < 0.5
    r = seen.events["release_right"]
    assert np.linalg.norm(seen.object_pose[r, :3] - place) < 1e-6
