"""Physical checks on constructed cases: skin sampling, penetration, foot sliding, ground and
floating, contacts, object drop tests, trajectory files and the ``check`` command."""

import json

import mujoco
import numpy as np
import pytest

from hsi_sim import skeleton as sk
from hsi_sim.checks import metrics
from hsi_sim.checks.surface import NUM_POINTS, ellipsoid_area, geom_area, sample_surface, world_points
from hsi_sim.checks.trajectory import Trajectory, load_trajectory, run_checks, save_trajectory
from hsi_sim.cli.main import main
from hsi_sim.errors import UserError
from hsi_sim.rotations import axis_angle
from hsi_sim.scene.loader import load_scene
from hsi_sim.scene.room import build_room

CABINET_XY = (-1.5, -1.2)  # a 0.8 x 0.8 x 0.5 m static box
CABINET_TOP = 0.5
TABLE_XY, TABLE_TOP = (1.6, 1.2), 0.75
CUP_HALF = (0.04, 0.05)  # cylinder radius, half height


def room_spec() -> mujoco.MjSpec:
    """build_room() plus a thick cabinet and a free cup on the floor."""
    spec = build_room()
    cab = spec.worldbody.add_body(name="cabinet", pos=[*CABINET_XY, 0.0])
    cab.add_geom(name="cabinet_box", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.4, 0.4, CABINET_TOP / 2],
                 pos=[0, 0, CABINET_TOP / 2])
    cup = spec.worldbody.add_body(name="cup", pos=[-1.5, 1.5, CUP_HALF[1]])
    cup.add_freejoint()
    cup.add_geom(name="cup_geom", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[*CUP_HALF, 0], mass=0.25)
    return spec


@pytest.fixture(scope="module", autouse=True)
def cache(tmp_path_factory):
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("HSI_SIM_CACHE", str(tmp_path_factory.mktemp("cache")))
        yield


@pytest.fixture(scope="module")
def room_xml(tmp_path_factory):
    path = tmp_path_factory.mktemp("scene") / "room.xml"
    path.write_text(room_spec().to_xml())
    return path


@pytest.fixture(scope="module")
def scene(room_xml):
    return load_scene(room_xml)


@pytest.fixture(scope="module")
def grid(scene):
    return scene.grid()


@pytest.fixture(scope="module")
def surface(scene):
    return sample_surface(scene.humanoid)


def standing(scene, xy=(0.0, 0.0), dz=0.0, frames=1):
    q = np.tile(scene.humanoid.rest_qpos(), (frames, 1))
    q[:, 0:2] = xy
    q[:, 2] += dz
    return q


def distances(scene, grid, surface, qpos):
    return metrics.skin_distances(surface, scene.humanoid, qpos, grid, scene.index.bounds)


# -- surface points ----------------------------------------------------------------------------------
def test_area_formulas():
    assert ellipsoid_area(1, 1, 1) == pytest.approx(4 * np.pi)
    e = np.sqrt(1 - 1 / 4)  # prolate spheroid a = 2, b = c = 1: 2 pi (1 + a / e asin e)
    assert ellipsoid_area(1, 2, 1) == pytest.approx(2 * np.pi * (1 + 2 / e * np.arcsin(e)))
    a, b, c, p = 0.105, 0.165, 0.115, 1.6075  # Knud Thomsen's approximation is within 1.1 %
    thomsen = 4 * np.pi * (((a * b) ** p + (a * c) ** p + (b * c) ** p) / 3) ** (1 / p)
    assert ellipsoid_area(a, b, c) == pytest.approx(thomsen, rel=0.011)
    capsule = geom_area(mujoco.mjtGeom.mjGEOM_CAPSULE, np.array([0.1, 0.2, 0]))
    assert capsule == pytest.approx(2 * np.pi * 0.1 * 0.4 + 4 * np.pi * 0.01)
    assert geom_area(mujoco.mjtGeom.mjGEOM_BOX, np.array([1.0, 2.0, 3.0])) == pytest.approx(8 * (2 + 6 + 3))


def test_surface_count_area_weighting_and_determinism(scene, surface):
    assert len(surface) == NUM_POINTS and surface.local.shape == (NUM_POINTS, 3)
    plain = sample_surface(scene.humanoid, drop_inner=False)
    expected = NUM_POINTS * plain.geom_area / plain.geom_area.sum()
    counts = np.bincount(plain.geom, minlength=len(expected))
    assert np.all(np.abs(counts - expected) < 4 * np.sqrt(expected) + 1), (counts, expected)
    # overlap removal thins the geoms buried in the torso (collars) but not the head or feet
    kept = np.bincount(surface.geom, minlength=len(expected)) / expected
    m = scene.humanoid.model
    assert kept[m.geom("left_collar_geom").id] < 0.7 < kept[m.geom("head_geom").id]
    again = sample_surface(scene.humanoid)
    other = sample_surface(scene.humanoid, seed=1)
    assert np.array_equal(again.local, surface.local) and not np.array_equal(other.local, surface.local)


def test_world_points_match_mujoco(scene, surface):
    from hsi_sim.humanoid.sampling import random_motion

    h = scene.humanoid
    qpos = random_motion(h, 5, seed=2)
    pts = world_points(surface, h, qpos)
    data = mujoco.MjData(h.model)
    for t in range(len(qpos)):
        data.qpos[:] = qpos[t]
        mujoco.mj_kinematics(h.model, data)
        b = h.body_ids[surface.body]
        ref = data.xpos[b] + np.einsum("nij,nj->ni", data.xmat[b].reshape(-1, 3, 3), surface.local)
        assert np.abs(pts[t] - ref).max() < 1e-9


# -- penetration, ground, floating -------------------------------------------------------------------
def test_feet_sunk_5cm_into_cabinet(scene, grid, surface):
    q = standing(scene, CABINET_XY, dz=CABINET_TOP - 0.05)
    sdf, lowest = distances(scene, grid, surface, q)
    pen = metrics.penetration(sdf)
    assert pen["max_depth_m"] == pytest.approx(0.05, abs=0.01)
    z = world_points(surface, scene.humanoid, q)[0, :, 2]
    assert np.mean(z < CABINET_TOP - 0.01) <= pen["pene_scene"] <= np.mean(z < CABINET_TOP + 0.01)
    assert pen["pene_mean_m"] == pytest.approx(np.maximum(CABINET_TOP - z, 0).sum(), rel=0.1)
    assert pen["floor_counts"] is False
    ground = metrics.ground_and_floating(lowest, sdf)
    assert ground["ground_pene_max_m"] == 0 and ground["floating_fraction"] == 0  # 0.45 m up, but standing in it


def test_standing_clear_of_furniture(scene, grid, surface):
    sdf, lowest = distances(scene, grid, surface, standing(scene, frames=3))
    pen = metrics.penetration(sdf)
    assert pen["pene_scene"] == 0 and pen["pene_max_m"] == 0 and pen["max_depth_m"] == 0
    ground = metrics.ground_and_floating(lowest, sdf)
    assert ground["ground_pene_max_m"] < 1e-9 and ground["floating_fraction"] == 0
    assert ground["floating_height_mean_m"] is None


def test_scene_sdf_is_the_grid_field_with_walls(scene, grid, rng):
    x0, y0, x1, y1 = scene.index.bounds
    pts = rng.uniform([x0 - 0.3, y0 - 0.3, -0.2], [x1 + 0.3, y1 + 0.3, 2.6], size=(4000, 3))
    walls = np.min([pts[:, 0] - x0, x1 - pts[:, 0], pts[:, 1] - y0, y1 - pts[:, 1]], axis=0)
    ref = np.minimum(grid.signed_distance(pts), walls)
    assert np.abs(metrics.scene_sdf(grid, scene.index.bounds, pts) - ref).max() < 1e-6


def test_walls_count_as_scene(scene, grid, surface):
    x1 = scene.index.bounds[2]
    # pelvis 5 cm from the wall's inner face, facing it: the toes (up to 0.18 m ahead) are 13 cm in
    sdf, _ = distances(scene, grid, surface, standing(scene, (x1 - 0.05, 0.0)))
    assert metrics.penetration(sdf)["max_depth_m"] == pytest.approx(0.13, abs=0.01)


def test_lowered_3cm_ground_penetration(scene, grid, surface):
    sdf, lowest = distances(scene, grid, surface, standing(scene, dz=-0.03))
    ground = metrics.ground_and_floating(lowest, sdf)
    assert ground["ground_pene_max_m"] == pytest.approx(0.03, abs=1e-6)
    assert ground["ground_pene_mean_m"] == pytest.approx(0.03, abs=1e-6)
    assert metrics.penetration(sdf)["pene_scene"] == 0  # the floor does not count as scene penetration


def test_lifted_20cm_floats(scene, grid, surface):
    q = np.concatenate([standing(scene), standing(scene, dz=0.2, frames=3)])
    sdf, lowest = distances(scene, grid, surface, q)
    ground = metrics.ground_and_floating(lowest, sdf)
    assert ground["floating_fraction"] == pytest.approx(0.75)
    assert ground["floating_height_mean_m"] == pytest.approx(0.2, abs=1e-6)


# -- foot sliding ------------------------------------------------------------------------------------
def test_foot_sliding_dragged_2cm_per_frame(scene):
    q = standing(scene, frames=10)
    q[:, 0] = 0.02 * np.arange(10)
    joints = scene.humanoid.joints_from_qpos(q)
    h = joints[0, list(sk.ANKLES + sk.TOES), 2]
    H = np.array([0.08, 0.08, 0.04, 0.04])
    expected = np.mean(2.0 * (2.0 - 2.0 ** np.clip(h / H, 0, 1)))  # same s for every frame pair
    out = metrics.foot_sliding(joints)
    assert out["foot_sliding_cm"] == pytest.approx(expected, rel=1e-9)
    # toes at 2.2 cm slide 2 (2 - 2^0.55) cm; ankles at 8 cm = H do not; mean over the 4 feet
    assert out["foot_sliding_cm"] == pytest.approx(2.0 * (2 - 2 ** (0.022 / 0.04)) / 2, rel=1e-6)
    assert out["contact_ankles"] == 0 and out["contact_feet"] == 1 and out["contact_fraction"] == 0.5
    assert metrics.foot_sliding(joints, fps=60)["foot_sliding_cm"] == pytest.approx(2 * expected)


def test_foot_lifted_above_threshold_has_no_sliding(scene):
    q = standing(scene, dz=0.1, frames=10)
    q[:, 0] = 0.02 * np.arange(10)
    out = metrics.foot_sliding(scene.humanoid.joints_from_qpos(q))
    assert out["foot_sliding_cm"] == 0 and out["contact_fraction"] == 0
    assert metrics.foot_sliding(scene.humanoid.joints_from_qpos(q[:1]))["foot_sliding_cm"] is None


# -- contacts ----------------------------------------------------------------------------------------
def hand_on_table(scene, surface, into=0.005):
    """Facing -y beside the table (left arm over it along +x), the left arm lowered so the hand's
    lowest point is ``into`` below the table top."""
    h = scene.humanoid
    left_hand = surface.body == sk.INDEX["left_wrist"]

    def pose(angle):
        local = np.tile(np.eye(3), (1, sk.NUM_BODY_JOINTS, 1, 1))
        local[0, 0] = axis_angle(np.array([0.0, 0, 1]), -np.pi / 2)
        local[0, sk.INDEX["left_shoulder"]] = axis_angle(np.array([1.0, 0, 0]), -angle)
        return h.pose_to_qpos(np.array([[0.7, TABLE_XY[1], h.shape.rest[0, 2]]]), local)

    lo, hi = 0.0, np.pi / 2
    for _ in range(40):  # the hand goes down monotonically with the angle
        mid = 0.5 * (lo + hi)
        z = world_points(surface, h, pose(mid))[0, left_hand, 2].min()
        lo, hi = (mid, hi) if z > TABLE_TOP - into else (lo, mid)
    return pose(lo)


def test_contact_report_names_the_table(scene, surface):
    q = np.concatenate([hand_on_table(scene, surface), standing(scene)])
    report = metrics.contact_report(scene, q)
    touch = [c for c in report[0] if c["body"] == "left_wrist"]
    assert [(c["other"], c["geom"]) for c in touch] == [("table", "table_top")]
    assert 0.001 < touch[0]["depth_m"] < 0.01
    assert {c["other"] for c in report[0] if c["body"] in ("left_foot", "right_foot")} == {"floor"}
    assert all(c["other"] != "table" for c in report[1])
    summary = metrics.contact_summary(report)
    pair = next(p for p in summary if (p["body"], p["other"]) == ("left_wrist", "table"))
    assert pair["frames"] == 1 and pair["first_frame"] == 0


def test_contact_report_is_mj_forwards(scene, surface, monkeypatch):
    """The report runs mj_fwdPosition per frame: the same contacts as the whole mj_forward."""
    q = np.concatenate([hand_on_table(scene, surface), standing(scene), standing(scene, (-1.5, -0.9), dz=-0.02)])
    fast = metrics.contact_report(scene, q)
    monkeypatch.setattr(metrics.mujoco, "mj_fwdPosition", mujoco.mj_forward)
    assert metrics.contact_report(scene, q) == fast and any(fast)


# -- drop test ---------------------------------------------------------------------------------------
def cup_at(x, y, bottom):
    return np.array([x, y, bottom + CUP_HALF[1], 1.0, 0, 0, 0])


def test_cup_dropped_on_table_rests_there(scene, grid):
    r = metrics.drop_test(scene, "cup", cup_at(*TABLE_XY, TABLE_TOP + 0.10), grid=grid)
    assert r.came_to_rest and r.time_s < 2.0 and r.support == "table"
    assert not r.fell_through and not r.flew_away
    assert r.qpos[2] == pytest.approx(TABLE_TOP + CUP_HALF[1], abs=0.005)
    assert r.supports["table"] == pytest.approx(0.25 * 9.81, rel=0.05)
    json.dumps(r.to_dict())


def test_cup_below_floor_or_thrown_is_flagged(scene, grid):
    below = metrics.drop_test(scene, "cup", cup_at(0.0, -1.5, -1.0), grid=grid, max_time=1.0)
    assert below.fell_through
    thrown = metrics.drop_test(scene, "cup", cup_at(0.0, -1.5, 0.0), qvel0=np.array([0, 0, 40.0, 0, 0, 0]), grid=grid)
    assert thrown.flew_away and not thrown.came_to_rest and thrown.travelled_m > 3.0
    with pytest.raises(UserError, match="static furniture"):
        metrics.drop_test(scene, "table", cup_at(0, 0, 1))


# -- trajectory files and the CLI --------------------------------------------------------------------
def walk(scene, frames=30):
    q = standing(scene, (-1.0, 0.0), frames=frames)
    q[:, 0] += 0.01 * np.arange(frames)
    cup = np.tile(cup_at(-1.5, 1.5, 0.0), (frames, 1, 1))
    return q, cup


def test_trajectory_round_trip_and_run_checks(tmp_path, scene, room_xml):
    q, cup = walk(scene)
    path = save_trajectory(tmp_path / "walk.npz", Trajectory(str(room_xml), q, scene.humanoid.shape.rest, ("cup",), cup))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["walk.npz"]  # no partial file left
    traj = load_trajectory(path)
    assert traj.frames == 30 and traj.object_names == ("cup",) and traj.fps == 30.0
    out = run_checks(traj)
    json.dumps(out)
    assert out["points"] == NUM_POINTS and out["penetration"]["pene_scene"] == 0
    assert out["foot_sliding"]["foot_sliding_cm"] == pytest.approx((2 - 2 ** (0.022 / 0.04)) / 2, rel=1e-3)
    assert out["objects"][0]["came_to_rest"] and out["objects"][0]["support"] == "floor"
    assert any((c["body"], c["other"], c["frames"]) == ("left_foot", "floor", 30) for c in out["contacts"])
    report = metrics.contact_report(scene, q, ("cup",), cup)
    given = run_checks(traj, scene=scene, contacts=report)  # a caller's scene and report (a rollout's), not redone
    assert {k: v for k, v in given.items() if k != "seconds"} == {k: v for k, v in out.items() if k != "seconds"}


def _bad(tmp_path, **arrays):
    path = tmp_path / "bad.npz"
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize("case, words", [
    ("missing", ["missing qpos"]),
    ("shape", ["qpos", "(T, 91)", "(5, 90)"]),
    ("nan", ["NaN"]),
    ("objects", ["object_qpos", "(T, K, 7)"]),
    ("rest", ["rest", "(28, 3)"]),
    ("notnpz", ["not an .npz file"]),
])
def test_trajectory_errors_are_one_line(tmp_path, scene, room_xml, case, words):
    good = np.tile(scene.humanoid.rest_qpos(), (5, 1))
    if case == "missing":
        path = _bad(tmp_path, scene=np.array(str(room_xml)))
    elif case == "shape":
        path = _bad(tmp_path, scene=np.array(str(room_xml)), qpos=good[:, :90])
    elif case == "nan":
        good[2, 4] = np.nan
        path = _bad(tmp_path, scene=np.array(str(room_xml)), qpos=good)
    elif case == "objects":
        path = _bad(tmp_path, scene=np.array(str(room_xml)), qpos=good, object_names=np.array(["cup"]),
                    object_qpos=np.zeros((5, 7)))
    elif case == "rest":
        path = _bad(tmp_path, scene=np.array(str(room_xml)), qpos=good, rest=np.zeros((22, 3)))
    else:
        path = tmp_path / "bad.npz"
        path.write_text("not a zip")
    with pytest.raises(UserError) as exc:
        load_trajectory(path)
    msg = str(exc.value)
    assert "\n" not in msg and all(w in msg for w in words), msg


@pytest.mark.parametrize("member", ["qpos.npy", "fps.npy", "notes.txt"])
def test_a_member_that_is_not_an_array_is_a_user_error(tmp_path, capsys, scene, room_xml, member):
    """numpy hands back raw bytes for a zip member that is not .npy; every reader (check, export,
    the library) gets one line naming the file and the member, not an AttributeError."""
    import io
    import zipfile

    from hsi_sim.export import played_motion

    path = tmp_path / "z.npz"
    arrays = {"scene": np.array(str(room_xml)), "qpos": np.tile(scene.humanoid.rest_qpos(), (3, 1))}
    with zipfile.ZipFile(path, "w") as z:
        for name, a in arrays.items():
            if f"{name}.npy" != member:
                npy = io.BytesIO()
                np.save(npy, a)
                z.writestr(f"{name}.npy", npy.getvalue())
        z.writestr(member, "not an array")  # fps.npy: was an AttributeError (bytes have no .size)
    for read in (load_trajectory, played_motion, run_checks):
        with pytest.raises(UserError) as exc:
            read(path)
        msg = str(exc.value)
        assert "\n" not in msg and str(path) in msg and f"{member!r}" in msg and "not a .npy array" in msg, msg
    assert main(["check", str(path)]) == 2  # `hsi-sim check` has no guard of its own: load_trajectory's line
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("hsi-sim: error: ") and f"{member!r}" in err[0]


def test_trajectory_file_that_is_not_an_npz(tmp_path):
    junk = tmp_path / "junk.npz"
    junk.write_bytes(np.random.default_rng(0).bytes(3000))
    with pytest.raises(UserError, match="is not an .npz file") as exc:
        load_trajectory(junk)
    assert "pickle" not in str(exc.value)
    head = tmp_path / "single.npz"
    with open(head, "wb") as f:
        np.save(f, np.zeros(3))
    with pytest.raises(UserError, match="holds a single array"):
        load_trajectory(head)
    cut = tmp_path / "cut.npz"
    np.savez(cut, scene=np.array("room"), qpos=np.zeros((2, 91)))
    cut.write_bytes(cut.read_bytes()[:200])
    with pytest.raises(UserError, match="is a damaged .npz"):
        load_trajectory(cut)
    with pytest.raises(UserError, match="is a folder"):
        load_trajectory(tmp_path)


def test_unknown_scene_and_object(tmp_path, scene, room_xml):
    q = np.tile(scene.humanoid.rest_qpos(), (2, 1))
    with pytest.raises(UserError, match="unknown scene 'no_such_room'"):
        run_checks(Trajectory("no_such_room", q))
    with pytest.raises(UserError, match="no object 'mug'"):
        poses = np.tile([0.0, 0, 0, 1, 0, 0, 0], (2, 1, 1))
        run_checks(Trajectory(str(room_xml), q, object_names=("mug",), object_qpos=poses))


def test_cli_check_json_and_errors(tmp_path, capsys, scene, room_xml):
    q, cup = walk(scene)
    path = save_trajectory(tmp_path / "walk.npz", Trajectory(str(room_xml), q, object_names=("cup",), object_qpos=cup))
    assert main(["check", str(path), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["frames"] == 30 and "penetration" in report and report["objects"][0]["object"] == "cup"
    assert main(["check", str(path)]) == 0
    assert "foot sliding" in capsys.readouterr().out
    bad = _bad(tmp_path, scene=np.array(str(room_xml)))
    assert main(["check", str(bad), "--json"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("hsi-sim: error: ") and "missing qpos" in err[0]
