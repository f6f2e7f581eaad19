"""Rollout: weld bookkeeping, the length guard, the episode record, interruption, end to end."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from hsi_sim import skeleton as sk
from hsi_sim.episode.record import load_episode, save_episode
from hsi_sim.errors import UserError
from hsi_sim.humanoid.shape import BodyShape
from hsi_sim.model.config import PRESETS
from hsi_sim.model.denoiser import MotionDenoiser
from hsi_sim.model.generator import MotionGenerator
from hsi_sim.model.stage_scheduler import StageScheduler
from hsi_sim.model.text import text_encoder
from hsi_sim.planner.stages import Stage
from hsi_sim.rollout.engine import RolloutEngine, RolloutSettings, start_pose
from hsi_sim.rollout.finish import finish
from hsi_sim.rollout.objects import ObjectTracker, lift_clear
from hsi_sim.rollout.policy import Policy
from hsi_sim.scene import load_scene
from hsi_sim.scene.navigation import steering_point
from hsi_sim.vocabulary.grasp import hand_transform

SCENE = "living_room_01"


@pytest.fixture(scope="module")
def scene():
    s = load_scene(SCENE)
    s.grid()
    return s


@pytest.fixture(scope="module")
def tiny_policy():
    torch.manual_seed(0)
    g, s = PRESETS["tiny"]["generator"], PRESETS["tiny"]["scheduler"]
    stats = {"mean": np.zeros((28, 3)), "std": np.full((28, 3), 0.3)}
    pose = BodyShape.default().rest - BodyShape.default().rest[0] * (1, 1, 0)
    return Policy(None, MotionGenerator(MotionDenoiser(g), stats, guide_steps=1), StageScheduler(s).eval(), stats,
                  text_encoder("minilm"), pose)


def _pose_at(xy, yaw=0.0):
    rest = BodyShape.default().rest
    return start_pose(rest - rest[0] * (1, 1, 0), np.asarray(xy), yaw)


def test_weld_follows_the_hand_and_release_rests(scene):
    tr = ObjectTracker.start(scene, 30.0)
    cup = next(o.name for o in scene.index.dynamic_objects if o.category in ("cup", "mug"))
    start_pose_cup = tr.poses[cup].copy()
    grasp = tr.grasp_point(cup)
    pose = _pose_at(grasp[:2] - (0.4, 0.0))
    tr.grasp(cup, "right", pose, frame=10)
    assert tr.held is not None and tr.held.name == cup and tr.held.frame == 10
    # move the body 0.5 m up and 0.3 m along y: the cup moves rigidly with the hand
    moved = np.stack([pose + np.array([0.0, 0.3 * t, 0.5 * t]) for t in np.linspace(0, 1, 5)])
    poses = tr.follow(moved)
    np.testing.assert_allclose(poses[0, :3], start_pose_cup[:3], atol=1e-9)
    np.testing.assert_allclose(poses[-1, :3] - poses[0, :3], [0.0, 0.3, 0.5], atol=1e-9)
    rel_first = np.linalg.inv(hand_transform(moved[:1], "right")[0])[:3, :3]
    assert np.isfinite(rel_first).all()
    # put it back on its table and let go: it comes to rest there, not in the floor
    tr.poses[cup] = start_pose_cup + np.r_[0, 0, 0.02, 0, 0, 0, 0]
    rel = tr.release(frame=20)
    assert tr.held is None and rel.frame == 20 and rel.drop.came_to_rest and not rel.drop.fell_through
    assert rel.drop.path is not None and len(rel.drop.path) >= 2
    assert abs(tr.poses[cup][2] - start_pose_cup[2]) < 0.03


def test_put_down_levels_the_object_and_lifts_it_clear(scene):
    """A tilted box let go with its corners in a table is first lifted clear, so it rests on the table
    (not thrown off it); upright() keeps the yaw and restores the resting tilt, turning about the
    grasp site (the part in the hand stays where the hand is)."""
    tr = ObjectTracker.start(scene, 30.0)
    cup = next(o.name for o in scene.index.dynamic_objects if o.category in ("cup", "mug"))
    rest = tr.poses[cup].copy()
    yaw = Rotation.from_euler("z", 0.7) * Rotation.from_quat(rest[3:], scalar_first=True)
    tilted = (Rotation.from_euler("x", 1.1) * yaw).as_quat(scalar_first=True)
    level = tr.upright(cup, np.r_[rest[:3], tilted], 1.0)
    np.testing.assert_allclose(np.abs(level[3:] @ yaw.as_quat(scalar_first=True)), 1.0, atol=1e-6)
    np.testing.assert_allclose(tr.upright(cup, np.r_[rest[:3], tilted], 0.0)[3:], tilted)
    half = tr.upright(cup, np.r_[rest[:3], tilted], 0.5)[3:]
    assert 0.5 < abs(half @ tilted) < 1.0
    site = scene.grasp_site(cup)
    assert np.linalg.norm(site) > 0.01  # a site off the origin, so turning about the origin would move it

    def site_at(pose):
        return Rotation.from_quat(pose[3:], scalar_first=True).apply(site) + pose[:3]
    np.testing.assert_allclose(site_at(level), site_at(np.r_[rest[:3], tilted]), atol=1e-9)
    sunk = rest + np.r_[0.0, 0.0, -0.03, 0, 0, 0, 0]  # 3 cm into its table
    lifted = lift_clear(scene, cup, sunk, {n: p for n, p in tr.poses.items() if n != cup})
    assert lifted[2] > sunk[2] + 0.02
    np.testing.assert_allclose(lift_clear(scene, cup, lifted, {n: p for n, p in tr.poses.items() if n != cup}), lifted)
    tr.grasp(cup, "right", _pose_at(rest[:2] - (0.4, 0.0)), frame=0)
    tr.poses[cup] = sunk
    rel = tr.release(frame=5)
    support = next(o.name for o in scene.index.objects.values()
                   if not o.dynamic and np.all(rest[:2] >= o.aabb[0, :2]) and np.all(rest[:2] <= o.aabb[1, :2]))
    assert rel.drop.came_to_rest and rel.drop.support.startswith(support) and rel.drop.travelled_m < 0.05


def test_length_guard_stops_a_stage_that_never_ends(scene, tiny_policy):
    engine = RolloutEngine(scene, tiny_policy, RolloutSettings(seed=0, max_stage_s=2.0))
    nav = scene.walkable(0.25)
    state = engine.begin(_pose_at(nav.nearest_walkable(np.array([0.0, 0.0]), 3.0)))
    tiny_policy.scheduler.head.bias.data.fill_(-50.0)  # p(end) ~ 0: the stage never ends by itself
    try:
        engine.run(state, [Stage("hand_held", "wave_right_hand", "wave your right hand", need_scene=False),
                           Stage("hand_held", "bow", "bow")])
    finally:
        tiny_policy.scheduler.head.bias.data.zero_()
    assert len(state.stages) == 1  # the failed stage skips the rest
    r = state.stages[0]
    assert not r.success and "length guard" in r.reason and r.windows == 2  # ceil(2 s * 10 / 14)
    assert len(state.joints) == 1 + 2 * 42 and len(state.object_poses) == len(state.joints)


def test_start_inside_furniture_is_refused(scene, tiny_policy):
    engine = RolloutEngine(scene, tiny_policy)
    sofa = next(o for o in scene.index.objects.values() if o.category == "sofa")
    centre = 0.5 * (sofa.aabb[0] + sofa.aabb[1])
    with pytest.raises(UserError, match="inside furniture"):
        engine.begin(_pose_at(centre[:2]))


def test_episode_round_trip_and_check(scene, tiny_policy, tmp_path):
    from hsi_sim.checks.trajectory import run_checks
    engine = RolloutEngine(scene, tiny_policy, RolloutSettings(seed=1, max_windows=1))
    nav = scene.walkable(0.25)
    state = engine.begin(_pose_at(nav.nearest_walkable(np.array([0.0, 0.0]), 3.0)))
    engine.run(state, [Stage("hand_held", "bow", "bow", need_scene=False)])
    ep = finish(scene, state, {"scene": scene.name, "stages": [r.as_json() for r in state.stages]}, checks=False)
    npz, js = save_episode(tmp_path / "ep", ep)
    assert not list((tmp_path / "ep").glob(".*partial*"))
    back = load_episode(tmp_path / "ep")
    np.testing.assert_array_equal(back.joints, ep.joints.astype(np.float32))
    np.testing.assert_array_equal(back.qpos, ep.qpos)
    assert back.meta == json.loads(json.dumps(ep.meta)) and back.stage.tolist() == ep.stage.tolist()
    assert back.frames == 43 and (back.stage[1:] == 0).all() and back.stage[0] == -1
    report = run_checks(npz)  # an episode is a trajectory file of `hsi-sim check`
    assert report["frames"] == 43
    with pytest.raises(UserError, match="holds no episode"):
        load_episode(tmp_path / "nothing")


def test_remaining_path_length():
    from hsi_sim.scene.navigation import remaining_length
    path = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 3.0]])
    assert remaining_length(np.array([0.0, 0.0]), path) == pytest.approx(5.0)
    assert remaining_length(np.array([1.0, 0.4]), path) == pytest.approx(4.0)
    assert remaining_length(np.array([2.3, 2.0]), path) == pytest.approx(1.0)
    assert remaining_length(np.array([5.0, 5.0]), path) == pytest.approx(0.0)


def _arms_down(pose):
    pose = pose.copy()
    for side in ("left", "right"):
        top = pose[sk.INDEX[f"{side}_shoulder"]].copy()
        for name, drop in (("elbow", 0.28), ("wrist", 0.52), ("index1", 0.6), ("ring1", 0.6)):
            pose[sk.INDEX[f"{side}_{name}"]] = top - (0.0, 0.0, drop)
    return pose


def _bones(m):
    return np.stack([np.linalg.norm(m[..., j, :] - m[..., p, :], axis=-1) for j, p in enumerate(sk.PARENTS) if p >= 0], -1)


def test_reach_guidance_lands_the_hand_on_the_target_with_bones_kept():
    from hsi_sim.rollout.guidance import ReachGuidance
    mean, std = np.zeros((28, 3)), np.ones((28, 3))
    pose = _arms_down(BodyShape.default().rest - BodyShape.default().rest[0] * (1, 1, 0))
    motion = np.repeat(pose[None], 16, axis=0)
    j, sh = sk.INDEX["right_index1"], pose[sk.INDEX["right_shoulder"]]
    for target, lean in ((sh + (0.3, 0.0, -0.35), False), (sh + (0.55, 0.0, -0.4), True)):  # in reach; beyond the arm
        g = ReachGuidance(mean, std, radius=0.65).frame(np.zeros(3), 0.0, target, "right")
        out = g(torch.tensor(motion.reshape(1, 16, -1), dtype=torch.float32),
                torch.tensor([1])).numpy().reshape(16, 28, 3).astype(np.float64)
        assert np.linalg.norm(out[2:, j] - target, axis=1).min() < 1e-3  # the closest frame is on the target
        np.testing.assert_array_equal(out[:2], motion[:2].astype(np.float32))  # history untouched
        assert np.abs(_bones(out) - _bones(motion)).max() < 1e-4  # every bone keeps its length
        leaned = np.abs(out[:, sk.INDEX["neck"]] - motion[:, sk.INDEX["neck"]]).max() > 0.02
        assert leaned == lean
        np.testing.assert_allclose(out[:, sk.PELVIS], motion[:, sk.PELVIS], atol=1e-5)  # the legs stay put
    far = ReachGuidance(mean, std).frame(np.zeros(3), 0.0, np.array([3.0, 3.0, 1.0]), "right")
    same = far(torch.tensor(motion.reshape(1, 16, -1), dtype=torch.float32), torch.tensor([1]))
    np.testing.assert_allclose(same.numpy().reshape(16, 28, 3), motion, atol=1e-6)


def test_seat_guidance_moves_only_the_lowered_body():
    from hsi_sim.rollout.guidance import SeatGuidance
    mean, std = np.zeros((28, 3)), np.ones((28, 3))
    pose = BodyShape.default().rest - BodyShape.default().rest[0] * (1, 1, 0)
    motion = np.repeat(pose[None], 16, axis=0)
    drop = np.r_[np.zeros(6), np.linspace(0, 0.35, 5), np.full(5, 0.35)]  # stand, then sit 0.35 m lower
    motion[:, :, 2] -= drop[:, None]
    motion[:, :, :2] += np.linspace(0, 0.3, 16)[:, None, None] * np.array([1.0, 0.0])  # drifting forward
    target = np.array([0.5, 0.1])
    g = SeatGuidance(mean, std).frame(np.zeros(3), 0.0, target, 0.6)
    out = g(torch.tensor(motion.reshape(1, 16, -1), dtype=torch.float32), torch.tensor([1])).numpy().reshape(16, 28, 3)
    np.testing.assert_allclose(out[:6], motion[:6], atol=1e-6)  # standing frames (and the history) unchanged
    np.testing.assert_allclose(out[-1, sk.PELVIS, :2], target, atol=1e-5)  # seated: the pelvis on the goal
    np.testing.assert_allclose(out[-1] - out[-1, sk.PELVIS], motion[-1] - motion[-1, sk.PELVIS], atol=1e-5)  # rigid
    np.testing.assert_allclose(out[..., 2], motion[..., 2], atol=1e-6)  # heights untouched


def test_lying_seat_guidance_pulls_the_body_only_as_it_goes_flat():
    """Lying (axis "body"): a body sitting upright on the edge is left where it is; the same body
    lying back along the goal's axis is pulled onto the goal."""
    from hsi_sim.rollout.guidance import SeatGuidance
    mean, std = np.zeros((28, 3)), np.ones((28, 3))
    rest = BodyShape.default().rest - BodyShape.default().rest[0]
    upright = rest + (0.0, 0.0, 0.5)  # the pelvis 0.5 m up: fully "down" by its height
    flat = Rotation.from_euler("y", -np.pi / 2).apply(rest) + (0.0, 0.0, 0.5)  # on its back, head along +x
    target = np.array([0.3, -0.2])
    g = SeatGuidance(mean, std).frame(np.zeros(3), 0.0, target, 0.65, facing=0.0, axis="body")
    for pose, moved in ((upright, False), (flat, True)):
        motion = np.repeat(pose[None], 16, axis=0)
        out = g(torch.tensor(motion.reshape(1, 16, -1), dtype=torch.float32), torch.tensor([1])).numpy().reshape(16, 28, 3)
        if moved:
            np.testing.assert_allclose(out[2:, sk.PELVIS, :2], np.repeat(target[None], 14, 0), atol=1e-4)
        else:
            np.testing.assert_allclose(out, motion, atol=1e-3)  # the upright rest pose leans a little


def test_body_guidance_steps_the_body_out_of_furniture(scene):
    from hsi_sim.rollout.guidance import BodyGuidance
    mean, std = np.zeros((28, 3)), np.ones((28, 3))
    g = BodyGuidance(scene.grid(), scene.index.bounds, mean, std, history=2)
    pose = BodyShape.default().rest - BodyShape.default().rest[0] * (1, 1, 0)
    for side in ("left", "right"):  # arms hanging down, not the rest pose's T
        top = pose[sk.INDEX[f"{side}_shoulder"]].copy()
        for name, drop in (("elbow", 0.28), ("wrist", 0.52), ("index1", 0.6), ("ring1", 0.6)):
            pose[sk.INDEX[f"{side}_{name}"]] = top - (0.0, 0.0, drop)
    # a standing spot whose body overlaps furniture by 3-9 cm (searched on a 5 cm lattice)
    lo, hi = scene.index.bounds[:2], scene.index.bounds[2:]
    spot = None
    for x in np.arange(lo[0] + 0.3, hi[0] - 0.3, 0.05):
        for y in np.arange(lo[1] + 0.3, hi[1] - 0.3, 0.05):
            e = np.linalg.norm(g.shifts((pose + (x, y, 0.0))[None])[0])
            if 0.03 < e < 0.09:
                spot = np.array([x, y, 0.0])
                break
        if spot is not None:
            break
    assert spot is not None
    motion = np.repeat((pose + spot)[None], 16, axis=0)
    out = g(torch.tensor(motion.reshape(1, 16, -1), dtype=torch.float32), torch.tensor([1])).numpy().reshape(16, 28, 3)
    np.testing.assert_allclose(out[:2], motion[:2], atol=1e-5)  # history untouched
    np.testing.assert_allclose(out[..., 2], motion[..., 2], atol=1e-5)  # horizontal only
    np.testing.assert_allclose(out - out[:, :1], motion - motion[:, :1], atol=1e-5)  # each frame moves rigidly
    before = np.linalg.norm(g.shifts(motion[5:]), axis=1)
    after = np.linalg.norm(g.shifts(out[5:].astype(np.float64)), axis=1)
    assert (after < 0.25 * before).all()  # past the ramp-in the body is (nearly) clear
    free = np.repeat((pose + (*scene.walkable(0.6).to_xy(np.argwhere(scene.walkable(0.6).walkable))[0], 0.0))[None], 16, 0)
    same = g(torch.tensor(free.reshape(1, 16, -1), dtype=torch.float32), torch.tensor([1])).numpy().reshape(16, 28, 3)
    np.testing.assert_allclose(same, free, atol=1e-5)


def test_lift_guidance_raises_a_body_sunk_into_the_bed():
    """A body lying on its back along the bed, sunk 8 cm below the lie anchor, is lifted clear of the
    mattress (every lying frame, by a vertical shift only); standing frames and the history stay."""
    from hsi_sim.rollout.guidance import LiftGuidance

    bedroom = load_scene("bedroom_01")
    lie = next(a for a in bedroom.index.anchors if a.kind == "lie")
    mean, std = np.zeros((28, 3)), np.ones((28, 3))
    g = LiftGuidance(bedroom.grid(), bedroom.index.bounds, mean, std, history=2)
    rest = BodyShape.default().rest - BodyShape.default().rest[0]
    on_back = Rotation.from_euler("z", lie.facing + np.pi) * Rotation.from_euler("y", -np.pi / 2)
    lying = on_back.apply(rest) + lie.pos - (0.0, 0.0, 0.08)
    head = lying[sk.INDEX["head"]] - lying[sk.PELVIS]
    assert abs(np.arctan2(head[1], head[0]) - lie.facing) % (2 * np.pi) < 1e-6 and abs(head[2]) < 0.05  # along the bed
    assert g.rise(lying[None])[0] > 0.05  # sunk
    standing = rest + (*bedroom.walkable(0.4).to_xy(np.argwhere(bedroom.walkable(0.4).walkable))[0],
                       BodyShape.default().rest[0, 2])  # the pelvis at its standing height
    motion = np.stack([standing] * 6 + [lying] * 10)
    out = g(torch.tensor(motion.reshape(1, 16, -1), dtype=torch.float32), torch.tensor([1])).numpy().reshape(16, 28, 3)
    np.testing.assert_allclose(out[:6], motion[:6], atol=1e-5)  # history and standing frames untouched
    np.testing.assert_allclose(out[..., :2], motion[..., :2], atol=1e-5)  # vertical only
    np.testing.assert_allclose(out - out[:, :1], motion - motion[:, :1], atol=1e-5)  # each frame moves rigidly
    assert (out[6:, sk.PELVIS, 2] > motion[6:, sk.PELVIS, 2] + 0.05).all()
    assert (g.rise(out[6:].astype(np.float64)) <= 0.006).all()  # its skin clear of the mattress (up to the margin)
    assert g.lifted == 10


def test_lift_guidance_takes_a_lying_hand_out_of_the_backrest_and_the_feet_out_of_the_arm():
    """A body lying straight on the sofa (its feet in the sofa's arm: the 1.70 m body does not fit)
    with its right hand pressed ~9 cm deep into the backrest (its skin, where the hand joints are
    nearly clear): the hand comes out and the knees bend the feet out, the bones of arm and legs kept;
    the trunk, head and the other arm, the standing frames and the history stay."""
    from hsi_sim.checks.metrics import scene_sdf
    from hsi_sim.rollout.guidance import LiftGuidance, arm_reach

    room = load_scene("living_room_01")
    lie = next(a for a in room.index.anchors if a.kind == "lie")
    mean, std = np.zeros((28, 3)), np.ones((28, 3))
    g = LiftGuidance(room.grid(), room.index.bounds, mean, std, history=2)
    pose = BodyShape.default().rest - BodyShape.default().rest[0]
    for side in ("left", "right"):  # arms along the body, not the rest pose's T
        top = pose[sk.INDEX[f"{side}_shoulder"]].copy()
        for name, drop in (("elbow", 0.28), ("wrist", 0.52), ("index1", 0.6), ("ring1", 0.6)):
            pose[sk.INDEX[f"{side}_{name}"]] = top - (0.0, 0.0, drop)
    on_back = Rotation.from_euler("z", lie.facing + np.pi) * Rotation.from_euler("y", -np.pi / 2)
    lying = on_back.apply(pose) + lie.pos + (0.0, 0.0, 0.06)
    pushes = g.limb_pushes(lying[None])
    assert not pushes[("hand", "right")].any() and not pushes[("hand", "left")].any()  # the hands clear as it lies
    assert max(np.linalg.norm(pushes[("foot", s)]) for s in ("left", "right")) > 0.02  # the feet in the arm
    knuckle = lying[sk.INDEX["right_index1"]]
    spot = next(p for r in np.linspace(0.02, 0.3, 15) for a in np.linspace(0, 2 * np.pi, 24, endpoint=False)
                for p in [knuckle + r * np.array([np.cos(a), np.sin(a), 0.0])]
                if -0.05 < scene_sdf(room.grid(), room.index.bounds, p[None])[0] < -0.03)
    pressed = arm_reach(lying, "right", spot)
    assert np.linalg.norm(g.limb_pushes(pressed[None])[("hand", "right")]) > 0.05  # its skin deep in the backrest
    standing = pose + (*room.walkable(0.4).to_xy(np.argwhere(room.walkable(0.4).walkable))[0],
                       BodyShape.default().rest[0, 2])
    motion = np.stack([standing] * 6 + [pressed] * 10)
    out = g(torch.tensor(motion.reshape(1, 16, -1), dtype=torch.float32), torch.tensor([1])).numpy().reshape(16, 28, 3)
    out = out.astype(np.float64)
    np.testing.assert_allclose(out[:6], motion[:6], atol=1e-5)  # history and standing frames untouched
    limbs = [sk.INDEX[n] for n in ("right_elbow", "right_wrist", "right_index1", "right_ring1")]
    limbs += [sk.INDEX[f"{s}_{n}"] for s in ("left", "right") for n in ("knee", "ankle", "foot")]
    rest_of_body = [j for j in range(sk.NUM_JOINTS) if j not in limbs]
    np.testing.assert_allclose(out[6:, rest_of_body], motion[6:, rest_of_body], atol=1e-5)
    bones = [("right_shoulder", "right_elbow"), ("right_elbow", "right_wrist"), ("right_wrist", "right_index1")]
    bones += [(f"{s}_{a}", f"{s}_{b}") for s in ("left", "right") for a, b in (("hip", "knee"), ("knee", "ankle"),
                                                                                ("ankle", "foot"))]
    for f in range(6, 16):
        assert all(np.linalg.norm(p) < 0.01 for p in g.limb_pushes(out[f:f + 1]).values())  # out of the sofa
        for a, b in bones:
            i, j = sk.INDEX[a], sk.INDEX[b]
            assert abs(np.linalg.norm(out[f, i] - out[f, j]) - np.linalg.norm(motion[f, i] - motion[f, j])) < 1e-4
    assert g.limbs_moved >= 10


def test_turn_guidance_pivots_on_the_spot_to_the_goal_heading():
    from hsi_sim.rollout.guidance import TurnGuidance
    mean, std = np.zeros((28, 3)), np.ones((28, 3))
    pose = BodyShape.default().rest - BodyShape.default().rest[0] * (1, 1, 0)
    motion = np.repeat(pose[None], 16, axis=0) + np.linspace(0, 0.2, 16)[:, None, None] * (1.0, 0.0, 0.0)  # drifting
    g = TurnGuidance(mean, std, history=2, fps=10.0).frame(np.zeros(3), 0.3, 0.3 + 2.4)  # 2.4 rad to the left
    out = g(torch.tensor(motion.reshape(1, 16, -1), dtype=torch.float32), torch.tensor([1])).numpy().reshape(16, 28, 3)
    np.testing.assert_allclose(out[:2], motion[:2], atol=1e-6)  # history untouched
    head = sk.heading(out.astype(np.float64))
    assert abs(float(head[-1] - sk.heading(pose) - 2.4)) < 1e-4  # facing the goal at the end
    assert np.all(np.diff(np.unwrap(head[1:])) >= -1e-6)  # turning one way, to the left
    np.testing.assert_allclose(out[2:, sk.PELVIS, :2], np.repeat(motion[1:2, sk.PELVIS, :2], 14, 0), atol=1e-5)  # on the spot
    np.testing.assert_allclose(out[..., 2], motion[..., 2], atol=1e-5)
    bones = lambda m: np.linalg.norm(m - m[:, :1], axis=-1)  # noqa: E731
    np.testing.assert_allclose(bones(out), bones(motion), atol=1e-5)  # each frame turns rigidly
    none = TurnGuidance(mean, std).frame(np.zeros(3), 0.0, None)
    x = torch.tensor(motion.reshape(1, 16, -1), dtype=torch.float32)
    assert none(x, torch.tensor([1])) is x


def test_ctrl_c_inside_a_stage_keeps_it_in_the_record(scene, tiny_policy):
    engine = RolloutEngine(scene, tiny_policy, RolloutSettings(seed=0, max_stage_s=10.0))
    nav = scene.walkable(0.25)
    state = engine.begin(_pose_at(nav.nearest_walkable(np.array([0.0, 0.0]), 3.0)))
    calls = []
    original = engine._window

    def interrupt_third(*a, **k):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return original(*a, **k)

    engine._window = interrupt_third
    with pytest.raises(KeyboardInterrupt):
        engine.run(state, [Stage("hand_held", "bow", "bow", need_scene=False)])
    assert len(state.stages) == 1 and state.stages[0].reason == "interrupted"
    assert state.stages[0].end == len(state.joints) == len(state.object_poses) == 1 + 2 * 42


def test_progress_cap_feeds_the_generator_a_capped_count(scene, tiny_policy, monkeypatch):
    """Issue 12: with ``progress_cap`` a sit / lie down gives the generator min(count, cap); the scheduler,
    StageResult.progress and other stages keep the count; None (the default) feeds the count."""
    import hsi_sim.rollout.engine as eng

    fed, seen = [], []
    real = eng.single_conditions
    monkeypatch.setattr(eng, "single_conditions",
                        lambda text, progress, *a: fed.append(progress) or real(text, progress, *a))
    monkeypatch.setattr(tiny_policy, "stage_end_probability", lambda w, t, progress: seen.append(progress) or 0.0)
    monkeypatch.setitem(eng.PROGRESS_CAPS, "test", {"wave_right_hand": 100})
    wave = Stage("hand_held", "wave_right_hand", "wave your right hand", need_scene=False)
    nav = scene.walkable(0.25)
    count = [0, 42, 84, 126, 168]
    for cap in ("test", None):
        fed.clear()
        seen.clear()
        engine = RolloutEngine(scene, tiny_policy, RolloutSettings(seed=0, max_windows=5, progress_cap=cap))
        state = engine.run(engine.begin(_pose_at(nav.nearest_walkable(np.array([0.0, 0.0]), 3.0))), [wave])
        assert seen == count and state.stages[0].progress == 210
        assert fed == ([0, 42, 84, 100, 100] if cap else count)
    sit = Stage("scene_interaction", "sit_down", "sit")
    walk = Stage("locomotion", "walk", "walk", pelvis_goal=np.zeros(2))
    assert engine.model_progress(sit, 420) == 420  # the default: no cap
    for name in ("max", "in_stage"):
        table = eng.PROGRESS_CAPS[name]
        engine.settings = RolloutSettings(progress_cap=name)
        assert engine.model_progress(sit, 420) == table["sit_down"] and engine.model_progress(sit, 42) == 42
        assert engine.model_progress(walk, 420) == 420
    with pytest.raises(UserError, match="progress_cap"):
        RolloutEngine(scene, tiny_policy, RolloutSettings(progress_cap="longest"))


def _tiny_folder(folder, seed, **changes):
    """A policy folder holding a tiny generator (weights drawn from ``seed``) and the start pose."""
    from dataclasses import replace

    from hsi_sim.model.checkpoint import save_network

    torch.manual_seed(seed)
    cfg = replace(PRESETS["tiny"]["generator"], **changes)
    stats = {"mean": np.zeros((28, 3)), "std": np.full((28, 3), 0.3 + 0.1 * seed)}
    save_network(folder, "generator", MotionDenoiser(cfg), cfg, stats)
    pose = BodyShape.default().rest - BodyShape.default().rest[0] * (1, 1, 0)
    (folder / "start_pose.json").write_text(json.dumps({"joints": pose.tolist()}))
    return folder


def test_stage_routes_sample_each_kind_from_its_generator(scene, tmp_path, monkeypatch):
    """A policy folder routes locomotion windows to a generator of its own (``policy.json``, its copy
    in stages/locomotion): the rollout samples walk and turn windows there, with that generator's
    guides (its statistics), and every other window from the folder's own; routing back removes it."""
    from hsi_sim.model.checkpoint import read_routes
    from hsi_sim.rollout.policy import load_policy, route_stage

    own, walker = _tiny_folder(tmp_path / "own", 0), _tiny_folder(tmp_path / "walker", 1)
    assert route_stage(own, "locomotion", walker) == own / "stages" / "locomotion"
    assert read_routes(own) == {"locomotion": own / "stages" / "locomotion"}
    policy = load_policy(own, guide_steps=1)
    loco, other = policy.generator_for("locomotion"), policy.generator_for("hand_held")
    assert other is policy.generator and loco is not other and len(policy.generators) == 2
    assert float(loco.std[0, 0]) == pytest.approx(0.4) and float(other.std[0, 0]) == pytest.approx(0.3)
    walker_weights = MotionGenerator.load(walker).network.state_dict()
    assert all(torch.equal(v, walker_weights[k]) for k, v in loco.network.state_dict().items())

    calls = []
    for name, g in (("own", other), ("walker", loco)):
        real = g.sample
        monkeypatch.setattr(g, "sample", lambda *a, _n=name, _r=real, **k: calls.append((_n, a[4])) or _r(*a, **k))
    engine = RolloutEngine(scene, policy, RolloutSettings(seed=0, max_windows=2))
    assert engine._guides[id(loco)].turn.std[0, 0] == pytest.approx(0.4)  # each generator's guides, its own statistics
    nav = scene.walkable(0.25)
    here = nav.nearest_walkable(np.array([0.0, 0.0]), 3.0)
    goal = nav.nearest_walkable(here + np.array([1.5, 0.0]), 3.0)
    state = engine.begin(_pose_at(here))
    engine.run_stage(state, Stage("locomotion", "walk", "walk to the door", pelvis_goal=goal))
    engine.run_stage(state, Stage("hand_held", "wave_right_hand", "wave", need_scene=False))
    assert {n for n, kind in calls if kind == "locomotion"} == {"walker"}
    assert [n for n, kind in calls if kind == "hand_held"] == ["own", "own"]
    from hsi_sim.rollout.session import episode_meta
    record = episode_meta(engine, ["walk to the door"], 0, (0.0, 0.0, 0.0))
    assert record["stage_generators"] == {"locomotion": str(own / "stages" / "locomotion")}  # the record names it

    assert route_stage(own, "locomotion", None) is None
    assert not (own / "policy.json").exists() and not (own / "stages" / "locomotion").exists()
    assert load_policy(own).stage_generators == {}


def test_turns_route_apart_from_walks_and_carry_the_way_as_their_facing_goal(scene, tmp_path, monkeypatch):
    """A motion type's route overrides its stage kind's: with walks routed to another generator and
    turns (``--stage turn --generator own``, written "." in ``policy.json``) to the folder's own, a
    walk whose way lies behind turns on the spot with windows of the folder's own generator, each
    given the way ahead's direction as its facing goal (cos, sin in the window's frame, as the
    corpus's turns carry the heading they end in), and walks on with the walker's; ``inherit``
    hands turns back to the walks' generator."""
    from hsi_sim.model.checkpoint import read_routes
    from hsi_sim.rollout.policy import load_policy, route_stage

    own, walker = _tiny_folder(tmp_path / "own", 0), _tiny_folder(tmp_path / "walker", 1)
    route_stage(own, "locomotion", walker)
    route_stage(own, "turn", None)
    assert json.loads((own / "policy.json").read_text())["stage_generators"]["turn"] == "."
    assert read_routes(own)["turn"] == own
    policy = load_policy(own, guide_steps=1)
    assert policy.generator_for("locomotion", "turn") is policy.generator
    assert policy.generator_for("locomotion", "walk") is policy.generator_for("locomotion") is not policy.generator
    assert len(policy.generators) == 2

    calls = []
    for name, g in (("own", policy.generator), ("walker", policy.generator_for("locomotion"))):
        real = g.sample
        monkeypatch.setattr(g, "sample", lambda *a, _n=name, _r=real, **k: calls.append(
            (_n, a[4], bool(a[1]["has_facing_goal"][0]), a[1]["facing_goal"][0].numpy().copy())) or _r(*a, **k))
    engine = RolloutEngine(scene, policy, RolloutSettings(seed=0, max_windows=2))
    nav = scene.walkable(0.25)
    here = nav.nearest_walkable(np.array([0.0, 0.0]), 3.0)
    goal = nav.nearest_walkable(here + np.array([1.5, 0.0]), 3.0)
    state = engine.begin(_pose_at(here, np.pi))  # facing away from the goal
    res = engine.run_stage(state, Stage("locomotion", "walk", "walk to the door", pelvis_goal=goal))
    assert res.turn_windows >= 1
    turns, walks = calls[:res.turn_windows], calls[res.turn_windows:]
    assert all(n == "own" and has for n, _k, has, _f in turns)
    assert walks and all(n == "walker" and not has for n, _k, has, _f in walks)
    first = turns[0][3]
    hist = np.stack(state.joints10[:engine.cfg.history])  # the first turn window's history: the start pose
    yaw = float(sk.canonical_transform(hist[None])[1][0])
    pelvis = hist[-1, sk.PELVIS, :2]
    path = nav.shortest_path(pelvis, goal, snap=0.6)
    ahead = steering_point(nav, pelvis, path, engine.settings.lookahead_m, engine.settings.speed_m) - pelvis
    psi = np.arctan2(ahead[1], ahead[0]) - yaw
    assert first == pytest.approx([np.cos(psi), np.sin(psi)], abs=1e-5)
    assert abs(np.arctan2(first[1], first[0])) > np.deg2rad(45)  # the way lies behind the first window's frame

    route_stage(own, "turn", None, inherit=True)
    assert "turn" not in read_routes(own)


def test_a_route_may_share_a_generator_the_folder_already_holds(tmp_path):
    """``route_stage(P, "get_up", P/stages/lie_down)`` shares that copy (one folder on disk, one
    generator loaded); the shared folder is neither replaced nor removed while another key uses it."""
    from hsi_sim.model.checkpoint import read_routes
    from hsi_sim.rollout.policy import load_policy, route_stage

    own, lier = _tiny_folder(tmp_path / "own", 0), _tiny_folder(tmp_path / "lier", 1)
    route_stage(own, "get_up", lier)  # first a copy of its own ...
    route_stage(own, "lie_down", lier)
    assert route_stage(own, "get_up", own / "stages" / "lie_down") == own / "stages" / "lie_down"
    assert not (own / "stages" / "get_up").exists()  # ... removed once unused
    assert read_routes(own) == {"get_up": own / "stages" / "lie_down", "lie_down": own / "stages" / "lie_down"}
    policy = load_policy(own)
    assert policy.generator_for("scene_interaction", "get_up") is policy.generator_for("scene_interaction", "lie_down")
    assert len(policy.generators) == 2
    for change in (lambda: route_stage(own, "lie_down", None), lambda: route_stage(own, "lie_down", lier)):
        with pytest.raises(UserError, match="also takes the get_up windows"):
            change()
    assert (own / "stages" / "lie_down" / "generator.json").is_file()
    route_stage(own, "get_up", None, inherit=True)
    route_stage(own, "lie_down", None, inherit=True)
    assert read_routes(own) == {} and not (own / "stages" / "lie_down").exists()


def test_stage_routes_refuse_mismatched_layouts_and_outside_folders(tmp_path):
    from hsi_sim.rollout.policy import load_policy, route_stage

    own = _tiny_folder(tmp_path / "own", 0)
    longer = _tiny_folder(tmp_path / "longer", 1, frames=PRESETS["tiny"]["generator"].frames + 4)
    with pytest.raises(UserError, match="frames differ"):
        route_stage(own, "locomotion", longer)
    with pytest.raises(UserError, match="not a stage kind"):
        route_stage(own, "walking", own)
    assert not (own / "policy.json").exists()  # nothing written by a refused route
    (own / "policy.json").write_text(json.dumps({"stage_generators": {"locomotion": "../longer"}}))
    with pytest.raises(UserError, match="outside the policy folder"):
        load_policy(own)
    (own / "policy.json").write_text(json.dumps({"stage_generators": {"locomotion": "stages/none"}}))
    with pytest.raises(UserError, match="holds no generator.json"):
        load_policy(own)
    (own / "policy.json").write_text("{not json")
    with pytest.raises(UserError, match="damaged"):
        load_policy(own)


def test_policy_progress_caps_are_kept_beside_the_routes_and_cap_the_generator(scene, tmp_path, capsys):
    """``hsi-sim policy cap`` writes a motion type's progress cap into ``policy.json`` beside its routes
    (a route keeps the caps, a cap keeps the routes); the rollout gives that motion type's generator
    min(count, cap) by default, the count with ``progress_cap="off"``; bad caps are refused in a line."""
    import hsi_sim.rollout.engine as eng
    from hsi_sim.cli.main import main
    from hsi_sim.model.checkpoint import read_progress_caps, read_routes
    from hsi_sim.rollout.policy import load_policy, route_stage

    own, walker = _tiny_folder(tmp_path / "own", 0), _tiny_folder(tmp_path / "walker", 1)
    assert main(["policy", "cap", str(own), "--stage", "wave_right_hand", "--frames", "50"]) == 0
    route_stage(own, "locomotion", walker)
    assert read_progress_caps(own) == {"wave_right_hand": 50} and "locomotion" in read_routes(own)
    assert main(["policy", "cap", str(own), "--stage", "sit_down", "--frames", "126"]) == 0
    assert read_progress_caps(own) == {"wave_right_hand": 50, "sit_down": 126} and "locomotion" in read_routes(own)
    assert "sit_down           progress capped at 126 frames" in capsys.readouterr().out
    assert "## Progress caps" in (own / "README.md").read_text()
    policy = load_policy(own)
    assert policy.progress_caps == {"wave_right_hand": 50, "sit_down": 126}
    wave = Stage("hand_held", "wave_right_hand", "wave", need_scene=False)
    sit = Stage("scene_interaction", "sit_down", "sit")
    engine = RolloutEngine(scene, policy, RolloutSettings(seed=0))
    assert engine.model_progress(wave, 84) == 50 and engine.model_progress(sit, 420) == 126
    assert engine.model_progress(sit, 42) == 42
    engine.settings = RolloutSettings(progress_cap="off")
    assert engine.model_progress(sit, 420) == 420
    engine.settings = RolloutSettings(progress_cap="max")
    assert engine.model_progress(sit, 420) == eng.PROGRESS_CAPS["max"]["sit_down"]
    assert main(["policy", "cap", str(own), "--stage", "wave_right_hand", "--frames", "0"]) == 0
    assert read_progress_caps(own) == {"sit_down": 126}
    for bad, msg in ((["--stage", "scene_interaction", "--frames", "9"], "not a motion type"),
                     (["--stage", "sit_down", "--frames", "-3"], "negative"), (["--stage", "sit_down"], "--frames")):
        assert main(["policy", "cap", str(own), *bad]) == 2
        assert msg in capsys.readouterr().err
    (own / "policy.json").write_text(json.dumps({"progress_caps": {"sit_down": 1.5}}))
    with pytest.raises(UserError, match="whole frame counts"):
        load_policy(own)
    route_stage(own, "locomotion", None)
    assert json.loads((own / "policy.json").read_text()) == {"progress_caps": {"sit_down": 1.5}}  # kept as it was


def test_put_down_lets_go_where_the_object_lands_never_inside_the_furniture(scene, tiny_policy):
    """Release: a cup carried into its table from the side (over the surface, 4-6 cm below its
    resting height, touching) is not let go there — MuJoCo would get it from inside the table; set
    down on the table 0.13 m from the place point (farther than ``place_m``) it is let go where it
    lands, not slid on to the point."""
    from hsi_sim.rollout.engine import SUNK_M, RolloutState, StageResult

    engine = RolloutEngine(scene, tiny_policy, RolloutSettings(seed=0))
    tr = engine.objects
    cup = next(o.name for o in scene.index.dynamic_objects if o.category in ("cup", "mug"))
    rest = tr.poses[cup].copy()

    def put_on(o, a):
        return Stage("release", "put_down", "put the cup on the table", target=cup, hand_goal=rest[:3].copy(),
                     hand="right", support=o.name, anchor="place", anchor_site=a.name)
    stage = next(put_on(o, a) for o in scene.index.objects.values() if not o.dynamic for a in o.anchors
                 if a.kind == "place" and abs(rest[2] - a.pos[2]) < 0.05
                 and engine._over_surface(put_on(o, a), rest[None, :2])[0])
    side = np.array([0.13, 0.0])  # towards the table's middle: still over its surface
    assert engine._over_surface(stage, (rest[:2] + side)[None])[0] and np.linalg.norm(side) > engine.settings.place_m
    body = _pose_at(rest[:2] - (0.4, 0.0))
    tr.grasp(cup, "right", body, frame=0)
    sunk = [np.array([0.0, 0.0, z]) for z in np.linspace(-0.04, -0.06, 14)]  # inside the table top, nearest first
    down = [np.r_[side, z] for z in np.linspace(0.06, -0.01, 8)]  # lifted out, then lowered onto it
    slide = [np.r_[side * (1 - t), -0.01] for t in np.linspace(0.0, 1.0, 7)[1:]]  # then pushed along it
    offsets = np.stack(sunk + down + slide)
    fine = body[None] + offsets[:, None, :]
    res = StageResult(stage, start=0)
    state = RolloutState([body, body], [body], [dict(tr.poses)])  # (the body floats by the table: no walk here)
    engine._objects(state, stage, fine[:14], 1, res)
    assert res.release_frame is None and tr.held is not None  # touching, but inside the table: held on
    engine._objects(state, stage, fine[14:], 15, res)
    assert res.release_frame is not None and res.released_by == "stage"
    k = res.release_frame - 1  # index into ``offsets``
    assert 14 <= k < 14 + len(down)  # where it landed, not on the slide
    assert -SUNK_M <= offsets[k, 2] <= 0.01 and np.linalg.norm(offsets[k, :2] - side) < 1e-9
    assert res.drop["came_to_rest"] and res.drop["support"].startswith(stage.support)
    assert res.drop["travelled_m"] < 0.03


def test_put_down_is_not_let_go_into_another_object_on_the_surface(scene, tiny_policy):
    """Release: a cup lowered onto the remote beside its place (touching the remote, not the table)
    is held on; it is let go where it then lands on the table, and rests there."""
    from hsi_sim.rollout.engine import INTO_OTHER_M, RolloutState, StageResult

    engine = RolloutEngine(scene, tiny_policy, RolloutSettings(seed=0))
    tr = engine.objects
    cup, remote, table = "cup_0", "remote_0", "coffee_table_0"
    rest = tr.poses[cup].copy()
    stage = Stage("release", "put_down", "put the cup on the coffee table", target=cup, hand_goal=rest[:3].copy(),
                  hand="right", support=table, anchor="place", anchor_site="coffee_table_0:place_0")
    body = _pose_at(rest[:2] - (0.4, 0.0))
    tr.grasp(cup, "right", body, frame=0)
    over = np.r_[tr.poses[remote][:2] - rest[:2], 0.0]  # the cup above the remote
    onto = [over + (0.0, 0.0, z) for z in np.linspace(0.06, 0.005, 8)]  # lowered into the remote
    back = [over * (1 - t) + (0.0, 0.0, 0.05) for t in np.linspace(0.0, 1.0, 7)[1:]]  # lifted, back to its place
    down = [np.array([0.0, 0.0, z]) for z in np.linspace(0.04, -0.004, 7)]  # and set down on the table
    offsets = np.stack(onto + back + down)
    assert engine.settings.place_m < np.linalg.norm(over)  # the remote is not at the place point
    into = tr.depths(cup, np.r_[rest[:3] + onto[-1], rest[3:]])
    assert into.get(remote, 0.0) > INTO_OTHER_M and table not in into  # on the remote, not the table
    fine = body[None] + offsets[:, None, :]
    res = StageResult(stage, start=0)
    state = RolloutState([body, body], [body], [dict(tr.poses)])
    engine._objects(state, stage, fine, 1, res)
    assert res.release_frame is not None and res.released_by == "stage"
    k = res.release_frame - 1
    assert k >= len(onto) + len(back)  # let go where it was set down on the table, not on the remote
    assert res.drop["came_to_rest"] and res.drop["support"] == table and res.drop["travelled_m"] < 0.03


def test_stand_up_goes_on_past_the_scheduler_until_standing(scene, tiny_policy, monkeypatch):
    """A stand up the scheduler ends while its strict rule does not hold yet (half risen) goes on, as
    sits and lies do, until the rule holds; a hand-held action ends when the scheduler says."""
    monkeypatch.setattr(tiny_policy, "stage_end_probability", lambda w, t, progress: 1.0)  # "ended" every window
    engine = RolloutEngine(scene, tiny_policy, RolloutSettings(seed=0, max_stage_s=10.0))
    verdicts = iter([(False, "half risen"), (False, "half risen"), (True, "standing")])
    real = engine._interaction_success
    monkeypatch.setattr(engine, "_interaction_success", lambda stage, state, res: next(verdicts)
                        if stage.motion_type == "stand_up" else real(stage, state, res))
    nav = scene.walkable(0.25)
    state = engine.begin(_pose_at(nav.nearest_walkable(np.array([0.0, 0.0]), 3.0)))
    up = engine.run_stage(state, Stage("scene_interaction", "stand_up", "stand up"))
    assert up.windows == 3 and up.success and up.reason == "standing"
    wave = engine.run_stage(state, Stage("hand_held", "wave_right_hand", "wave", need_scene=False))
    assert wave.windows == 1


def test_a_planner_reused_across_episodes_plans_from_where_the_objects_are(scene, tiny_policy, monkeypatch):
    """The eval's workers keep one planner per scene: an episode's first instruction is planned from
    the objects where the simulation has them, not where the last episode's plan put them down."""
    from hsi_sim.planner.planner import Planner
    from hsi_sim.planner.stages import CharacterState
    from hsi_sim.rollout.session import Instruction, run_instruction

    planner = Planner(scene)
    nav = scene.walkable(0.25)
    here = nav.nearest_walkable(np.array([1.5, 0.5]), 3.0)
    char = CharacterState(here, 0.0)
    planner.plan("pick up the cup and put it on the bookshelf", char)  # the last episode: the cup "moved"
    engine = RolloutEngine(scene, tiny_policy, RolloutSettings(seed=0))
    monkeypatch.setattr(engine, "run", lambda state, stages, progress=None: None)  # the plan is what is tested
    plans = []
    run_instruction(engine, planner, engine.begin(_pose_at(here)), char, Instruction("pick up the cup"), plans)
    reach = next(s for s in plans[0]["stages"] if s["kind"] == "reach")
    cup = engine.objects.grasp_point("cup_0")
    assert np.linalg.norm(np.asarray(reach["hand_goal"]) - cup) < 0.05  # the cup on its table, not the shelf


def test_generated_bones_keep_the_policy_skeleton_unless_asked_not_to(scene, tiny_policy):
    """An untrained generator's joints stretch every bone; the rollout's output is each window fitted to
    the policy's skeleton (skeleton.fit_skeleton: bones and the hands', chest's, pelvis's, head's shapes) and upsampled without shortening turning bones,
    while the generator's history stays its frames as sampled (the same with the fit off)."""
    nav = scene.walkable(0.25)
    start = _pose_at(nav.nearest_walkable(np.array([0.0, 0.0]), 3.0))
    wave = [Stage("hand_held", "wave_right_hand", "wave your right hand", need_scene=False)]
    lengths, history = {}, {}
    for rigid in (True, False):
        engine = RolloutEngine(scene, tiny_policy, RolloutSettings(seed=0, max_stage_s=2.0, rigid_skeleton=rigid))
        state = engine.run(engine.begin(start), wave)
        lengths[rigid] = sk.edge_lengths(np.stack(state.joints))  # the bones, and the rigid groups' shapes
        history[rigid] = np.stack(state.joints10)
    want = sk.edge_lengths(tiny_policy.start_pose)
    np.testing.assert_allclose(lengths[True], np.broadcast_to(want, lengths[True].shape), atol=1e-9)
    assert np.abs(lengths[False] - want).max() > 0.05  # the raw network output is far from it
    np.testing.assert_array_equal(history[True], history[False])  # the generator sees its own frames either way
    np.testing.assert_allclose(np.stack(state.joints)[3::3], history[False][2:], atol=1e-12)  # raw: the knots


def test_a_reach_is_judged_by_the_hand_that_reaches_the_planned_one_first(scene, tiny_policy):
    """The generator is not told which hand to use: a pick-up planned for the right hand that the left
    hand grasps welds the cup to the left hand (and the release stage that follows holds it there); a
    pick-up that never closes, and a touch (of the cup too: it grasps nothing), are the hand that came
    closest; the planned hand wins a tie."""
    from hsi_sim.rollout.engine import FINGER, RolloutState, StageResult

    engine = RolloutEngine(scene, tiny_policy, RolloutSettings(seed=0))
    tr = engine.objects
    cup = next(o.name for o in scene.index.dynamic_objects if o.category in ("cup", "mug"))
    point = tr.grasp_point(cup)
    body = _pose_at(point[:2] - (0.4, 0.0))
    # the left knuckle moves onto the grasp point and away again; the right one stays 0.3 m off
    path = np.concatenate([np.linspace(0.2, 0.0, 8), np.linspace(0.0, 0.1, 6)])
    fine = np.repeat(body[None], len(path), axis=0)
    fine[:, FINGER["left"]] = point + path[:, None] * np.array([0.0, 0.0, 1.0])
    fine[:, FINGER["right"]] = point + np.array([0.0, -0.3, 0.0])
    pick = Stage("reach", "pick_up", "pick up the cup", target=cup, hand_goal=point.copy(), hand="right")
    res = StageResult(pick, start=0, hand="right")
    state = RolloutState([body, body], [body], [dict(tr.poses)])
    assert engine._objects(state, pick, fine, 1, res)
    assert res.hand == "left" and tr.held is not None and tr.held.hand == "left" and res.grasp_frame == 1 + 7
    assert res.as_json()["hand"] == "left" and res.as_json()["planned_hand"] == "right"
    place = Stage("release", "put_down", "put the cup down", target=cup, hand_goal=point.copy(), hand="right")
    assert engine._guided_hand(place) == "left"
    tr.release(frame=20)
    near = fine.copy()  # a pick-up that never closes (the left knuckle 5 cm off): the left is the reaching hand
    now = tr.grasp_point(cup)  # where the let-go cup came to rest
    near[:, FINGER["left"]] = now + (path[:, None] + 0.05) * np.array([0.0, 0.0, 1.0])
    near[:, FINGER["right"]] = now + np.array([0.0, -0.3, 0.0])
    res = StageResult(pick, start=0, hand="right")
    assert not engine._objects(state, pick, near, 21, res) and tr.held is None
    assert res.hand == "left" and res.closest_m == pytest.approx(0.05, abs=1e-6)
    goal = point + np.array([0.0, 0.0, 0.3])  # a touch: the left hand comes to 1 cm, the right to 0.2 m
    touch = Stage("reach", "reach", "touch it", hand_goal=goal, hand="right")
    fine[:, FINGER["left"]] = goal + np.r_[0.0, 0.0, 0.01] + path[:, None] * np.array([1.0, 0.0, 0.0])
    fine[:, FINGER["right"]] = goal + np.array([0.0, -0.2, 0.0])
    res = StageResult(touch, start=0, hand="right")
    assert engine._objects(state, touch, fine, 30, res)
    assert res.hand == "left" and res.closest_m == pytest.approx(0.01) and res.contact_frame == 30 + 7
    on_cup = near.copy()  # touching the cup (a reach, not a pick-up) grasps nothing
    on_cup[:, FINGER["left"]] = now + path[:, None] * np.array([0.0, 0.0, 1.0])
    res = StageResult(Stage("reach", "reach", "touch the cup", target=cup, hand_goal=now.copy(), hand="right"), start=0)
    assert engine._objects(state, res.stage, on_cup, 60, res) and tr.held is None and res.grasp_frame is None
    assert res.hand == "left" and res.contact_frame == 60 + 7
    fine[:, FINGER["right"]] = fine[:, FINGER["left"]]  # both hands as close: the planned one
    res = StageResult(touch, start=0, hand="right")
    engine._objects(state, touch, fine, 50, res)
    assert res.hand == "right"


def test_a_sit_whose_seat_faces_away_starts_by_turning_its_back_to_the_seat(scene, tiny_policy, monkeypatch):
    """Standing face to the seat (its facing 180 deg from the heading) a sit first turns on the spot:
    windows with the turn text, each given the seat's facing as its facing goal (cos, sin in the
    window's frame); already facing the seat's way, or with ``turn_first`` off, it does not."""
    from hsi_sim.rollout import engine as eng

    sofa = scene.index.objects["sofa_0"]
    seat = next(a for a in sofa.anchors if a.kind == "sit")
    stand = seat.pos[:2] + 0.7 * np.array([np.cos(seat.facing), np.sin(seat.facing)])  # in front of the seat
    sit = Stage("scene_interaction", "sit_down", "sit on the sofa", target="sofa_0", pelvis_goal=seat.pos[:2],
                anchor="sit", anchor_site=seat.name)
    calls = []
    real = tiny_policy.generator.sample
    monkeypatch.setattr(tiny_policy.generator, "sample", lambda *a, **k: calls.append(
        (bool(a[1]["has_facing_goal"][0]), a[1]["facing_goal"][0].numpy().copy())) or real(*a, **k))
    for heading, turn_first, turns in ((seat.facing + np.pi, True, True), (seat.facing, True, False),
                                       (seat.facing + np.pi, False, False)):
        calls.clear()
        engine = RolloutEngine(scene, tiny_policy, RolloutSettings(seed=0, max_windows=1, turn_first=turn_first))
        state = engine.begin(_pose_at(stand, heading))
        res = engine.run_stage(state, sit)
        assert (1 <= res.turn_windows <= eng.TURN_WINDOWS) if turns else res.turn_windows == 0
        assert res.windows == res.turn_windows + 1 and len(calls) == res.windows
        hist = np.stack(state.joints10[:engine.cfg.history])
        yaw = float(sk.canonical_transform(hist[None])[1][0])
        psi = seat.facing - yaw  # the first window's frame: the start pose's heading
        has, facing = calls[0]
        assert has and facing == pytest.approx([np.cos(psi), np.sin(psi)], abs=1e-5)


def test_a_walk_to_a_reach_spot_ends_once_the_hand_goal_is_within_reach(scene, tiny_policy, monkeypatch):
    """A walk to a grasp / place / touch spot has arrived, inside the rule's radius of its spot, as soon
    as the next stage's hand goal is WITHIN_REACH of the pelvis (the walk side-stepping 6 cm a window,
    0.16-0.23 m from its spot); without a hand goal in reach it goes on until it stalls (2 windows no closer)."""
    from hsi_sim.vocabulary.actions import WITHIN_REACH

    engine = RolloutEngine(scene, tiny_policy, RolloutSettings(seed=0, max_windows=6, turn_first=False))
    nav = scene.walkable(0.25)
    here = nav.nearest_walkable(np.array([0.0, 0.0]), 3.0)
    spot = here + np.array([0.15, 0.0])
    k = engine.cfg.frames - engine.cfg.history

    def side_step(state, stage, text, progress, subgoal, heading_goal=None):
        last = np.asarray(state.joints10[-1])
        return last + np.linspace(0.06 / k, 0.06, k)[:, None, None] * np.array([0.0, 1.0, 0.0]), 0.0

    monkeypatch.setattr(engine, "_window", side_step)
    for reach_for, windows in ((np.r_[here + (0.15, 0.6), 0.8], 1), (None, 3), (np.r_[here + (0.15, 1.5), 0.8], 3)):
        state = engine.begin(_pose_at(here))
        walk = Stage("locomotion", "walk", "walk to the table", pelvis_goal=spot, arrive_m=0.12, reach_for=reach_for)
        res = engine.run_stage(state, walk)
        assert res.success and res.windows == windows, (reach_for, res.windows, res.reason)
        if reach_for is not None and windows == 1:
            assert WITHIN_REACH[0] <= np.linalg.norm(state.joints[-1][sk.PELVIS, :2] - reach_for[:2]) <= WITHIN_REACH[1]


def test_a_turn_on_the_spot_that_brings_the_walk_within_reach_ends_it(scene, tiny_policy, monkeypatch):
    """A walk whose spot lies behind turns first; when a turn window leaves the pelvis inside the rule's
    radius of the spot with the next hand goal WITHIN_REACH, the walk has arrived there: no more turn
    windows, no walking window."""
    from hsi_sim.rollout import engine as eng

    engine = RolloutEngine(scene, tiny_policy, RolloutSettings(seed=0, max_windows=4))
    nav = scene.walkable(0.25)
    here = nav.nearest_walkable(np.array([0.0, 0.0]), 3.0)
    spot = here + np.array([-0.2, 0.0])  # behind the start pose (heading 0)
    walked = []

    def turn_in_place(state, stage, text, progress, subgoal, heading_goal=None):
        walked.append(stage.motion_type)
        return np.repeat(np.asarray(state.joints10[-1])[None], engine.cfg.frames - engine.cfg.history, axis=0), 0.0

    monkeypatch.setattr(engine, "_window", turn_in_place)
    for reach_for, windows_of_walk, turns in ((np.r_[here + (-0.2, 0.55), 0.8], 0, 1), (None, 1, eng.TURN_WINDOWS)):
        walked.clear()
        state = engine.begin(_pose_at(here))
        res = engine.run_stage(state, Stage("locomotion", "walk", "walk to the table", pelvis_goal=spot, arrive_m=0.12,
                                            reach_for=reach_for))
        assert res.success and res.turn_windows == turns
        assert walked.count("walk") == windows_of_walk, (walked, res.reason)


def test_a_walk_ends_at_the_frame_it_arrives_and_a_turn_at_the_frame_it_faces_the_way(scene, tiny_policy,
                                                                                        monkeypatch):
    """The generator walks on through a spot it reaches mid-window, and its turn windows walk off
    after the turn: a walk ends at its first 10 fps frame inside the radius (8 cm a frame, 0.35 m
    to go: the third), and a turn on the spot at its first frame facing the way within TURNED
    (15 deg a frame, the way about behind); the rest of each window is dropped. A carry's
    windows are kept whole (``WHOLE_WINDOWS``)."""
    from hsi_sim.rollout import engine as eng

    nav = scene.walkable(0.25)
    here = nav.nearest_walkable(np.array([0.0, 0.0]), 3.0)
    k = tiny_policy.generator.cfg.frames - tiny_policy.generator.cfg.history

    def walk_x(state, stage, text, progress, subgoal, heading_goal=None):
        last = np.asarray(state.joints10[-1])
        return last + (0.08 * np.arange(1, k + 1))[:, None, None] * np.array([1.0, 0.0, 0.0]), 0.0

    engine = RolloutEngine(scene, tiny_policy, RolloutSettings(seed=0, max_windows=2, turn_first=False))
    monkeypatch.setattr(engine, "_window", walk_x)
    state = engine.begin(_pose_at(here))
    res = engine.run_stage(state, Stage("locomotion", "walk", "walk to the table", pelvis_goal=here + (0.35, 0.0),
                                        arrive_m=0.12))
    assert res.success and res.windows == 1
    assert len(state.joints10) == 2 + 3 and len(state.joints) == 1 + 3 * engine.step
    assert np.linalg.norm(state.joints[-1][sk.PELVIS, :2] - (here + (0.35, 0.0))) == pytest.approx(0.11, abs=0.01)
    state = engine.begin(_pose_at(here))  # a carry keeps its windows whole (the put-down starts standing)
    res = engine.run_stage(state, Stage("locomotion", "carry", "carry the cup to the table",
                                        pelvis_goal=here + (0.35, 0.0), arrive_m=0.12))
    assert len(state.joints10) == 2 + k * res.windows

    walk_asked, wanted = [], []

    def turn_then_stand(state, stage, text, progress, subgoal, heading_goal=None):
        last = np.asarray(state.joints10[-1])
        if stage.motion_type != "turn":
            walk_asked.append(len(state.joints10))
            return np.repeat(last[None], k, axis=0), 0.0
        wanted.append(heading_goal)
        out = []
        for j in range(1, k + 1):
            a = np.deg2rad(15.0 * j)
            rot = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
            out.append((last - last[sk.PELVIS]) @ rot.T + last[sk.PELVIS])
        return np.stack(out), 0.0

    engine = RolloutEngine(scene, tiny_policy, RolloutSettings(seed=0, max_windows=1))
    monkeypatch.setattr(engine, "_window", turn_then_stand)
    state = engine.begin(_pose_at(here))
    res = engine.run_stage(state, Stage("locomotion", "walk", "walk to the table",
                                        pelvis_goal=nav.nearest_walkable(here + (-1.0, 0.0), 0.3)))
    assert res.turn_windows == 1 and len(wanted) == 1 and len(walk_asked) == 1
    turn = state.joints10[2: walk_asked[0]]  # the turn's frames, before the walk's window
    off = [abs(float((wanted[0] - sk.heading(p) + np.pi) % (2 * np.pi) - np.pi)) for p in turn]
    assert off[-1] < eng.TURNED and min(off[:-1]) >= eng.TURNED and len(turn) < k  # cut at the first frame facing the way
