"""Strict stage success, judged on the *played* body (DESIGN.md, "Strict success").

What a person watching the video would call success, measured on the humanoid as MuJoCo plays it
(forward kinematics of the retargeted qpos, not the generated joints), and written into each
stage's ``reason``. Units: metres, degrees in the reasons; frames at the episode's fps (30).

- locomotion: the pelvis (x, y) within ``arrive_m`` (the user's tolerance, ``RolloutSettings.arrive_m``;
  walks to a grasp or place spot aim tighter, but any spot from which the next stage succeeds
  will do) of the goal at the stage's last frame;
- sit down: over the stage's last ``SEATED_S`` s without a break, the pelvis (x, y) within
  ``SIT_XY_M`` of the seat point the stage used (its pelvis goal: the sit anchor, moved forward
  along its facing on deep seats by the planner, at most 0.3 m; the anchor's own distance is in the
  reason too), the pelvis height within ``SIT_Z_M`` of the anchor's and the heading within
  ``FACING_DEG`` of the anchor's x axis;
- lie down: at the last frame the pelvis within ``LIE_M`` of the lie anchor (3-D), the
  pelvis→head axis within ``FACING_DEG`` of the anchor's x axis (horizontal angle) and within
  ``LIE_TILT_DEG`` of horizontal, and no skin point deeper than ``LIE_DEPTH_M`` in the furniture;
- stand up / get up: at the last frame the pelvis above ``STAND_Z_M``, the pelvis→neck axis
  within ``UPRIGHT_DEG`` of vertical and both feet within ``FEET_Z_M`` of the floor (not standing
  on the bed);
- reach with a grasp: at the weld frame the played index knuckle within ``GRASP_M`` of the
  object's grasp point (the object's pose at that frame);
- reach without a grasp (a touch): at the reach's end (:func:`reach_end`: where the hand at rest is
  farthest, in the body's own frame, from where it was when the reach began — found without looking
  at the target; the corpus's reach stages go on to stand back up, so the stage's last frame comes
  after the hand withdrew) the played knuckle within ``TOUCH_M`` of the target;
- release: the object let go inside the stage (never by the length guard), the played knuckle
  within ``HAND_AT_OBJECT_M`` of the object's grasp site when it is let go (the object follows the
  generated hand), the object at rest, carried by the named support, its centre (its body box's)
  over the place surface (the place anchor's box, ``OVER_EDGE_M`` slack) and no lower than
  ``SINK_M`` under it, upright within ``UPRIGHT_DEG`` (the nearest of
  the body axes it may rest with up, ``scene.rests.up_axes``: its starting up axis, or for a tippy
  start such as a shelf book on its edge, its broadest face's normal; against world z) unless its
  category has no up axis (:data:`NO_UP_AXIS`);
- other interactions (drink, wave …): ended by the stage scheduler, not by the length guard.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from hsi_sim import skeleton as sk
from hsi_sim.scene.rests import box_centre, up_axes

SEATED_S = 1.0
SIT_XY_M, SIT_Z_M = 0.15, 0.10
FACING_DEG = 30.0
LIE_M, LIE_TILT_DEG, LIE_DEPTH_M = 0.25, 20.0, 0.05
STAND_Z_M = 0.8
UPRIGHT_DEG = 30.0
GRASP_M, TOUCH_M = 0.03, 0.06
OVER_EDGE_M, SINK_M = 0.02, 0.03
HAND_AT_OBJECT_M = 0.05
FEET_Z_M = 0.15
HOLD_SPEED = 0.25  # m/s: a hand slower than this has come to rest (reach_end)
#: categories whose resting orientation does not matter (round or lying any way up)
NO_UP_AXIS = frozenset({"apple", "orange", "pen", "banana", "toy", "pillow", "towel"})
FINGER = {"left": sk.INDEX["left_index1"], "right": sk.INDEX["right_index1"]}


def _angle_deg(a: float, b: float) -> float:
    """|a - b| wrapped to [0, 180] degrees (a, b in radians)."""
    return abs(float(np.rad2deg((a - b + np.pi) % (2 * np.pi) - np.pi)))


def reach_end(finger: np.ndarray, body: np.ndarray, fps: float) -> int:
    """Index (into ``finger`` (T, 3)) where a reach ends: the frame where the knuckle, among those where
    it moves slower than ``HOLD_SPEED`` m/s (among all frames if it never slows), is farthest from where
    it was at the first frame, both taken in the body's own frame (relative to the pelvis's floor point,
    turned by its heading; ``body`` (T, 28, 3) the poses). The body frame keeps a squat's reach down to a
    low shelf (the chest goes down with the hand) and leaves out a hand that is only carried along by a
    walk or a turn. The target plays no part in it."""
    finger, body = np.asarray(finger, np.float64), np.asarray(body, np.float64)
    rel = finger.copy()
    rel[:, :2] -= body[:, sk.PELVIS, :2]
    rel = np.einsum("tij,tj->ti", sk.yaw_matrix(-sk.heading(body)), rel)
    out = np.linalg.norm(rel - rel[0], axis=1)
    speed = np.r_[np.inf, np.linalg.norm(np.diff(finger, axis=0), axis=1) * fps]
    still = np.flatnonzero(speed < HOLD_SPEED)
    pool = still if len(still) else np.arange(len(finger))
    return int(pool[np.argmax(out[pool])])


def grasp_point(local_site: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """World position (3,) of a grasp site at ``local_site`` (3,) in the body of an object whose
    free joint is at ``pose`` (7,: position m, quaternion wxyz)."""
    return Rotation.from_quat(pose[3:], scalar_first=True).apply(local_site) + pose[:3]


class StageJudge:
    """Judges stage records (``StageResult.as_json()`` dicts) of one episode in ``scene``.

    ``played`` (T, 28, 3): FK of the played qpos; ``qpos`` (T, nq_humanoid), or None (then lying is
    judged without its skin-depth part: the rollout's run-time use on generated joints); ``object_names``,
    ``object_qpos`` (T, K, 7): the moved objects' tracks; ``fps`` of all of them."""

    def __init__(self, scene, played: np.ndarray, qpos: np.ndarray | None, object_names: list[str],
                 object_qpos: np.ndarray | None, fps: float = 30.0) -> None:
        self.scene, self.played, self.qpos = scene, np.asarray(played), qpos
        self.names, self.objects, self.fps = list(object_names), object_qpos, fps
        self._surface = None
        self.details: dict = {}  # the figures behind the last verdict (m, degrees), for tables

    # -- helpers --------------------------------------------------------------------------------
    def _anchor(self, stage: dict, kind: str):
        anchors = {a.name: a for a in self.scene.index.anchors}
        a = anchors.get(stage.get("anchor_site") or "")
        if a is None and stage.get("target") in self.scene.index.objects:
            a = next((x for x in self.scene.index.objects[stage["target"]].anchors if x.kind == kind), None)
        return a

    def _frames(self, stage: dict) -> tuple[int, int]:
        n = len(self.played)
        end = min(int(stage["end_frame"]), n)
        return max(0, min(int(stage["start_frame"]), end - 1)), end

    def _min_skin_sdf(self, frame: int) -> float:
        from hsi_sim.checks.metrics import skin_distances
        from hsi_sim.checks.surface import sample_surface

        if self._surface is None:
            self._surface = sample_surface(self.scene.humanoid)
        sdf, _ = skin_distances(self._surface, self.scene.humanoid, self.qpos[frame: frame + 1], self.scene.grid(),
                                self.scene.index.bounds)
        return float(sdf.min())

    # -- rules ----------------------------------------------------------------------------------
    def judge(self, stage: dict, default_arrive_m: float) -> tuple[bool, str]:
        """(success, reason) of one stage record; its figures in :attr:`details`."""
        self.details = {}
        said = str(stage.get("engine_reason", stage.get("reason")) or "")  # the rollout's own words
        if said == "interrupted":
            return False, "interrupted"
        a, end = self._frames(stage)
        if end <= a:
            return False, f"no frames ({said or 'not run'})"
        kind, motion = stage["kind"], stage["motion_type"]
        if kind == "locomotion":
            return self._locomotion(stage, end, default_arrive_m)
        if kind == "reach":
            return self._reach(stage, a, end, said)
        if kind == "release":
            return self._release(stage)
        if motion == "sit_down":
            return self._sit(stage, end)
        if motion == "lie_down":
            return self._lie(stage, end)
        if motion in ("stand_up", "get_up"):
            return self._stand(end)
        guard = said.startswith("length guard")
        return (not guard), ("stopped by the length guard" if guard else "ended by the stage scheduler")

    def _locomotion(self, stage: dict, end: int, default_arrive_m: float) -> tuple[bool, str]:
        goal = np.asarray(stage["pelvis_goal"], np.float64)
        arrive = stage.get("arrive_rule_m") or default_arrive_m
        d = float(np.linalg.norm(self.played[end - 1, sk.PELVIS, :2] - goal))
        self.details = {"distance_m": d}
        return d <= arrive, f"played pelvis {d:.2f} m from the goal at the end (rule: <= {arrive:.2f} m)"

    def _sit(self, stage: dict, end: int) -> tuple[bool, str]:
        anchor = self._anchor(stage, "sit")
        if anchor is None:
            return False, "no sit anchor to judge against"
        seat = np.asarray(stage["pelvis_goal"] if stage.get("pelvis_goal") is not None else anchor.pos[:2])
        n = int(round(SEATED_S * self.fps)) + 1  # frames spanning SEATED_S
        if end - int(stage["start_frame"]) < n:
            return False, f"seated for less than {SEATED_S:g} s"
        win = self.played[end - n: end]
        xy = np.linalg.norm(win[:, sk.PELVIS, :2] - seat, axis=1)
        dz = np.abs(win[:, sk.PELVIS, 2] - anchor.pos[2])
        facing = np.array([_angle_deg(h, anchor.facing) for h in sk.heading(win)])
        ok = (xy <= SIT_XY_M) & (dz <= SIT_Z_M) & (facing <= FACING_DEG)
        to_anchor = float(np.linalg.norm(win[-1, sk.PELVIS, :2] - anchor.pos[:2]))
        self.details = {"seat_distance_m": float(xy[-1]), "anchor_distance_m": to_anchor, "height_off_m": float(dz[-1]),
                        "facing_deg": float(facing[-1]), "seated_fraction": float(ok.mean())}
        broke = f", seated in {int(ok.sum())}/{n} of the last frames" if not ok.all() else ""
        return bool(ok.all()), (f"played pelvis {xy[-1]:.2f} m from the seat point ({to_anchor:.2f} m from the anchor), "
                                f"{dz[-1]:+.2f} m off its height, facing {facing[-1]:.0f} deg off{broke} "
                                f"(rule: last {SEATED_S:g} s within {SIT_XY_M} m, +-{SIT_Z_M} m, {FACING_DEG:.0f} deg)")

    def _lie(self, stage: dict, end: int) -> tuple[bool, str]:
        anchor = self._anchor(stage, "lie")
        if anchor is None:
            return False, "no lie anchor to judge against"
        pose = self.played[end - 1]
        d = float(np.linalg.norm(pose[sk.PELVIS] - anchor.pos))
        axis = pose[sk.INDEX["head"]] - pose[sk.PELVIS]
        along = _angle_deg(float(np.arctan2(axis[1], axis[0])), anchor.facing)
        tilt = float(np.rad2deg(np.arctan2(abs(axis[2]), np.linalg.norm(axis[:2]))))
        depth = 0.0 if self.qpos is None else -min(0.0, self._min_skin_sdf(end - 1))
        self.details = {"anchor_distance_m": d, "axis_deg": along, "tilt_deg": tilt, "skin_depth_m": depth}
        ok = d <= LIE_M and along <= FACING_DEG and tilt <= LIE_TILT_DEG and depth <= LIE_DEPTH_M
        return ok, (f"played pelvis {d:.2f} m from the lie anchor, body {along:.0f} deg off the bed's axis and "
                    f"{tilt:.0f} deg from horizontal, skin {depth:.3f} m deep (rule: <= {LIE_M} m, {FACING_DEG:.0f} deg, "
                    f"{LIE_TILT_DEG:.0f} deg, {LIE_DEPTH_M} m)")

    def _stand(self, end: int) -> tuple[bool, str]:
        pose = self.played[end - 1]
        h = float(pose[sk.PELVIS, 2])
        up = pose[sk.INDEX["neck"]] - pose[sk.PELVIS]
        lean = float(np.rad2deg(np.arctan2(np.linalg.norm(up[:2]), up[2])))
        feet = float(pose[list(sk.ANKLES), 2].max())
        self.details = {"pelvis_height_m": h, "lean_deg": lean, "feet_height_m": feet}
        ok = h > STAND_Z_M and lean <= UPRIGHT_DEG and feet <= FEET_Z_M
        return ok, (f"played pelvis {h:.2f} m high, torso {lean:.0f} deg from vertical, ankles up to {feet:.2f} m "
                    f"(rule: > {STAND_Z_M} m, <= {UPRIGHT_DEG:.0f} deg, <= {FEET_Z_M} m)")

    def _reach(self, stage: dict, a: int, end: int, said: str) -> tuple[bool, str]:
        finger = FINGER[stage.get("hand") or "right"]
        target = stage.get("target")
        obj = self.scene.index.objects.get(target) if target else None
        if obj is not None and obj.dynamic and stage.get("motion_type") == "pick_up":  # a touch of it grasps nothing
            g = stage.get("grasp_frame")
            if g is None:
                return False, f"no grasp ({said or 'the hand never closed on it'})"
            point = grasp_point(self.scene.grasp_site(target), self.objects[g, self.names.index(target)])
            d = float(np.linalg.norm(self.played[g, finger] - point))
            self.details = {"grasp_error_m": d}
            return d <= GRASP_M, f"played index knuckle {d:.3f} m from the grasp point at the weld (rule: <= {GRASP_M} m)"
        goal = stage.get("hand_goal")
        if goal is None:
            return False, "a reach without a target"
        goal = np.asarray(goal, np.float64)
        k = a + reach_end(self.played[a:end, finger], self.played[a:end], self.fps)
        d = float(np.linalg.norm(self.played[k, finger] - goal))
        self.details = {"reach_error_m": d, "reach_end_frame": int(k)}
        return d <= TOUCH_M, f"played index knuckle {d:.3f} m from the target where the reach ended (rule: <= {TOUCH_M} m)"

    def _release(self, stage: dict) -> tuple[bool, str]:
        drop = stage.get("drop")
        if stage.get("release_frame") is None or drop is None:
            return False, "never let go"
        if stage.get("released_by") != "stage":
            return False, "let go by the length guard, not at the place"
        if not drop["came_to_rest"] or drop["fell_through"] or drop["flew_away"]:
            how = "fell through" if drop["fell_through"] else "flew away" if drop["flew_away"] else "never came to rest"
            return False, f"the object {how}"
        target = stage.get("target")
        if target in self.names:
            f = min(int(stage["release_frame"]), len(self.played) - 1)
            point = grasp_point(self.scene.grasp_site(target), self.objects[f, self.names.index(target)])
            gap = float(np.linalg.norm(self.played[f, FINGER[stage.get("hand") or "right"]] - point))
            self.details["hand_to_object_m"] = gap
            if gap > HAND_AT_OBJECT_M:
                return False, (f"the played hand is {gap:.2f} m from the object when it is let go "
                               f"(rule: <= {HAND_AT_OBJECT_M} m)")
        support = stage.get("support")
        if support is None or drop["support"] != support:
            return False, f"the object rests on {drop['support']}, not on {support}"
        anchor = self._anchor(stage, "place")
        pose = np.asarray(drop["qpos"], np.float64)
        if anchor is not None:
            c, s = np.cos(anchor.facing), np.sin(anchor.facing)
            rot = Rotation.from_quat(pose[3:], scalar_first=True)
            dx = (pose[:3] + rot.apply(box_centre(self.scene, stage["target"])))[:2] - anchor.pos[:2]
            local = np.array([c * dx[0] + s * dx[1], -s * dx[0] + c * dx[1]])
            outside = float(np.max(np.abs(local) - anchor.size[:2]))
            if outside > OVER_EDGE_M:
                return False, f"the object rests {outside:.2f} m beyond the edge of the {support}'s place surface"
            if pose[2] < anchor.pos[2] - SINK_M:
                return False, f"the object rests {anchor.pos[2] - pose[2]:.2f} m below the place surface"
        obj = self.scene.object(stage["target"]) if stage.get("target") else None
        tilt = None
        if obj is not None and obj.category not in NO_UP_AXIS:
            start = self.objects[0, self.names.index(obj.name)] if obj.name in self.names else None
            if start is not None:
                now = Rotation.from_quat(pose[3:], scalar_first=True).apply(up_axes(self.scene, obj.name, start[3:]))
                tilt = float(np.rad2deg(np.arccos(np.clip(now[:, 2].max(), -1.0, 1.0))))
                if tilt > UPRIGHT_DEG:
                    return False, f"the object rests tilted {tilt:.0f} deg from upright (rule: <= {UPRIGHT_DEG:.0f} deg)"
        tilt_txt = "" if tilt is None else f", {tilt:.0f} deg from upright"
        return True, f"at rest on the {support}'s place surface{tilt_txt}"


def judge_stages(judge: StageJudge, stages: list[dict], default_arrive_m: float) -> list[dict]:
    """``stages`` with the strict verdict: ``success`` and ``reason`` replaced, the rollout's own
    run-time verdict kept as ``engine_success`` / ``engine_reason``."""
    out = []
    for s in stages:
        ok, why = judge.judge(s, default_arrive_m)
        out.append({**s, "engine_success": s.get("engine_success", s.get("success")),
                    "engine_reason": s.get("engine_reason", s.get("reason")),
                    "success": bool(ok), "reason": why, "strict": dict(judge.details)})
    return out
