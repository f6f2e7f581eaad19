"""Strict success (checks.success, applied by rollout.finish): cases built so that one rule must
fail, each beside the same case that passes, so the rule is shown to decide the verdict."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hsi_sim import skeleton as sk
from hsi_sim.paths import policies_dir
from hsi_sim.planner.stages import Stage
from hsi_sim.rollout.engine import RolloutEngine, RolloutSettings, RolloutState, StageResult, start_pose
from hsi_sim.rollout.finish import finish, played_skeleton
from hsi_sim.scene import load_scene

FRAMES = 45


@pytest.fixture(scope="module")
def standing() -> np.ndarray:
    pose = json.loads((policies_dir() / "default" / "start_pose.json").read_text())["joints"]
    return np.asarray(pose, np.float64).reshape(28, 3)


@pytest.fixture(scope="module")
def living():
    return load_scene("living_room_01")


@pytest.fixture(scope="module")
def bedroom():
    return load_scene("bedroom_01")


def _anchor(scene, name):
    return next(a for a in scene.index.anchors if a.name == name)


def _finish(scene, frames: np.ndarray, stage: Stage, object_track: dict | None = None, **result):
    """finish() of a rollout state holding ``frames`` (T, 28, 3) as one stage the engine called a success."""
    poses = [dict(object_track or {}) for _ in frames] if object_track is None or not callable(object_track) \
        else [object_track(t) for t in range(len(frames))]
    state = RolloutState([frames[0], frames[0]], list(frames), poses)
    state.stages.append(StageResult(stage, start=0, end=len(frames), success=True, reason="engine said so", **result))
    meta = {"stages": [r.as_json() for r in state.stages], "plans": [{"stages": [stage.as_json()]}],
            "instructions": [stage.text], "interrupted": False}
    ep = finish(scene, state, meta, checks=False)
    return ep, ep.meta["stages"][0]


def _seated(standing, anchor, facing_off_deg: float) -> np.ndarray:
    pose = start_pose(standing, anchor.pos[:2], anchor.facing + np.deg2rad(facing_off_deg))
    pose[:, 2] += anchor.pos[2] - pose[sk.PELVIS, 2]
    return np.repeat(pose[None], FRAMES, axis=0)


def test_sit_facing_60_degrees_away_fails(living, standing):
    a = _anchor(living, "sofa_0:sit_1")
    stage = Stage("scene_interaction", "sit_down", "sit on the sofa", target="sofa_0", pelvis_goal=a.pos[:2],
                  anchor="sit", anchor_site=a.name)
    ep, good = _finish(living, _seated(standing, a, 0.0), stage)
    assert good["success"] and ep.meta["success"], good["reason"]
    ep, bad = _finish(living, _seated(standing, a, 60.0), stage)
    assert not bad["success"] and not ep.meta["success"]
    assert "facing 60 deg off" in bad["reason"], bad["reason"]
    assert bad["engine_success"] is True  # the rollout's own verdict is kept beside the strict one


def test_sit_held_less_than_a_second_fails(living, standing):
    a = _anchor(living, "sofa_0:sit_1")
    stage = Stage("scene_interaction", "sit_down", "sit on the sofa", target="sofa_0", pelvis_goal=a.pos[:2],
                  anchor="sit", anchor_site=a.name)
    frames = _seated(standing, a, 0.0)
    frames[-10:, :, 2] += 0.3  # half standing again in the last third of a second
    _, r = _finish(living, frames, stage)
    assert not r["success"] and "seated in 21/31 of the last frames" in r["reason"], r["reason"]


def test_seated_hold_counts_the_seconds_the_sit_rule_keeps_holding(living, standing):
    """eval.runner.seated_hold: the stage goes on (here a stand-in engine's hold appends the frames)
    on a copy of the state, judged each second; a body rising 1.5 s in holds 1 s; the state is untouched."""
    from types import SimpleNamespace

    from hsi_sim.eval.runner import seated_hold

    a = _anchor(living, "sofa_0:sit_1")
    stage = Stage("scene_interaction", "sit_down", "sit on the sofa", target="sofa_0", pelvis_goal=a.pos[:2],
                  anchor="sit", anchor_site=a.name)
    seated = _seated(standing, a, 0.0)

    def engine(rise_after_s: float | None):
        def hold(state, res, windows, seated=False):
            assert seated is True  # the hold test asks for the sit to go on
            down = state.joints[0]
            for i in range(windows * 42):
                pose = state.joints[-1].copy()
                if rise_after_s is not None and i >= rise_after_s * 30:
                    pose[:, 2] = down[:, 2] + 0.3
                state.joints.append(pose)
        return SimpleNamespace(cfg=SimpleNamespace(frames=16, history=2, fps=10.0), scene=living,
                               settings=RolloutSettings(), hold=hold)

    def state(success: bool = True) -> RolloutState:
        st = RolloutState([seated[0], seated[0]], list(seated), [{} for _ in seated])
        st.stages.append(StageResult(stage, start=0, end=len(seated), success=success, reason="seated"))
        return st

    st = state()
    assert seated_hold(engine(None), st) == 3.0
    assert len(st.joints) == FRAMES  # judged on a copy
    assert seated_hold(engine(1.5), state()) == 1.0
    assert seated_hold(engine(None), state(success=False)) is None


def _lying(standing, anchor, axis_off_deg: float) -> np.ndarray:
    rel = standing - standing[sk.PELVIS]
    # lie on the back: the body's up (+z) along +x (then the anchor's axis), its front (+x) up
    flat = Rotation.from_matrix([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])
    turn = Rotation.from_euler("z", anchor.facing + np.deg2rad(axis_off_deg))
    pose = (turn * flat).apply(rel) + anchor.pos + np.array([0.0, 0.0, 0.06])
    return np.repeat(pose[None], FRAMES, axis=0)


def test_lie_across_the_bed_fails(bedroom, standing):
    a = _anchor(bedroom, "bed_0:lie")
    stage = Stage("scene_interaction", "lie_down", "lie down on the bed", target="bed_0", pelvis_goal=a.pos[:2],
                  anchor="lie", anchor_site=a.name)
    _, along = _finish(bedroom, _lying(standing, a, 0.0), stage)
    assert along["success"] and along["strict"]["axis_deg"] < 5, along["reason"]
    _, across = _finish(bedroom, _lying(standing, a, 90.0), stage)
    assert not across["success"]
    assert "90 deg off the bed's axis" in across["reason"], across["reason"]


def test_played_hand_5cm_from_the_grasp_point_fails(living, standing):
    cup = living.object("cup_0")
    grasp = next(x for x in cup.anchors if x.kind == "grasp")
    local = living.model.site_pos[grasp.site_id]
    rest = living.make_data().qpos[living.object_qpos_index(["cup_0"])[0]]
    pose = start_pose(standing, grasp.pos[:2] - np.array([0.0, -0.5]), -np.pi / 2)
    frames = np.repeat(pose[None], FRAMES, axis=0)
    stage = Stage("reach", "pick_up", "pick up the cup", target="cup_0", hand_goal=grasp.pos, hand="right",
                  anchor="grasp", anchor_site=grasp.name)
    result = StageResult(stage, start=0, end=FRAMES, grasp_frame=20)
    finger = played_skeleton(living, frames, [result])[1][20, sk.INDEX["right_index1"]]  # as finish() plays it

    def cup_at(offset):
        rot = Rotation.from_quat(rest[3:], scalar_first=True)
        q = np.r_[finger + offset - rot.apply(local), rest[3:]]
        return lambda t: {"cup_0": q}

    _, near = _finish(living, frames, stage, cup_at(np.array([0.0, 0.0, 0.01])), grasp_frame=20)
    assert near["success"], near["reason"]
    _, far = _finish(living, frames, stage, cup_at(np.array([0.05, 0.0, 0.0])), grasp_frame=20)
    assert not far["success"]
    assert "0.050 m from the grasp point" in far["reason"], far["reason"]


def test_object_let_go_by_the_length_guard_fails(living, standing):
    from hsi_sim.rollout.policy import load_policy

    policy = load_policy(None, guide_steps=2)
    engine = RolloutEngine(living, policy, RolloutSettings(max_windows=1))
    state = engine.begin(start_pose(policy.start_pose, np.array([-0.25, 0.05]), -np.pi / 2))
    engine.objects.grasp("cup_0", "right", state.joints[-1], 0)
    shelf = _anchor(living, "bookshelf_0:place_3")
    stage = Stage("release", "put_down", "put the cup on the shelf", target="cup_0", hand_goal=shelf.pos, hand="right",
                  support="bookshelf_0", anchor="place", anchor_site=shelf.name)
    engine.run(state, [stage])
    meta = {"stages": [r.as_json() for r in state.stages], "plans": [{"stages": [stage.as_json()]}],
            "instructions": [stage.text], "interrupted": False}
    ep = finish(living, state, meta, checks=False)
    r = ep.meta["stages"][0]
    assert r["released_by"] == "guard" and not r["success"] and not ep.meta["success"]
    assert r["reason"] == "let go by the length guard, not at the place"


def test_reach_end_is_the_hands_farthest_rest_in_the_body_frame(humanoid):
    """A squat to a low shelf: the body goes down 0.35 m while the hand goes 0.3 m forward and rests
    there (closer to the chest than when it hangs), then the body stands up, the arm hanging at rest
    again. The reach ends at the rest on the shelf; the arm's apex from the chest would be the hanging
    arm after it. A body turned and moved elsewhere gives the same frame (the body's own frame)."""
    from hsi_sim.checks.success import reach_end

    t = np.arange(90)
    ramp = lambda a, b: np.clip((t - a) / (b - a), 0.0, 1.0)  # noqa: E731
    down = 0.35 * (ramp(0, 30) - ramp(45, 75))  # squat 0-30, hold, stand 45-75, hold
    out = ramp(0, 30) - ramp(45, 75)
    body = np.repeat(humanoid.shape.rest[None], len(t), axis=0)
    body[:, :, 2] -= down[:, None]
    chest = body[:, sk.INDEX["spine3"]]
    finger = chest + [0.05, -0.2, -0.55] + out[:, None] * np.array([0.3, 0.0, 0.2])  # the arm hanging, then forward
    end = reach_end(finger, body, 30.0)
    assert 30 <= end <= 45
    apex = np.linalg.norm(finger - chest, axis=1)
    assert apex[80] > apex[end]  # what the chest-relative apex would have chosen
    turn = sk.yaw_matrix(2.0)
    assert reach_end(finger @ turn.T + [3.0, -1.0, 0.0], body @ turn.T + [3.0, -1.0, 0.0], 30.0) == end


