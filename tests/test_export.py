"""Export: BVH read back by bvhio, .glb checked by the Khronos validator and trimesh, the SMPL-X-style
npz round trip through `hsi-sim retarget`, on a real short rollout of the shipped policy."""

from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pygltflib
import pytest
from scipy.spatial.transform import Rotation

from hsi_sim import paths
from hsi_sim import skeleton as sk
from hsi_sim.cli.main import main
from hsi_sim.export import export_motion, played_motion, scene_qpos
from hsi_sim.export.pose import Y_UP
from hsi_sim.export.smplx import B, to_smplx
from hsi_sim.humanoid.kinematics import forward_kinematics
from hsi_sim.humanoid.shape import BodyShape

pytestmark = pytest.mark.filterwarnings("ignore:Importing PyGLM:PendingDeprecationWarning")  # inside bvhio

VALIDATOR = "gltf-validator@2.0.0-dev.3.10"
MM = 1e-3


@pytest.fixture(scope="module")
def episode(tmp_path_factory):
    """The demo's first step (examples/demo.yaml: pick up the cup from across the room), rolled out."""
    from hsi_sim.rollout.session import Instruction, run_episode

    out = tmp_path_factory.mktemp("export") / "cup"
    run_episode("living_room_01", [Instruction("pick up the cup")], out, start=(2.2, 1.2, 180.0), seed=0,
                checks=False)
    return out


@pytest.fixture(scope="module")
def exported(episode, tmp_path_factory):
    out = tmp_path_factory.mktemp("files")
    assert main(["export", str(episode), "--out", str(out), "--format", "all"]) == 0
    return out


def _fk_of_qpos(episode) -> np.ndarray:
    """Played joints computed here from the episode's own qpos and rest (not the exporter's)."""
    with np.load(episode / "episode.npz") as z:
        qpos, rest = z["qpos"], z["rest"]
    from hsi_sim.humanoid.model import Humanoid
    return Humanoid(BodyShape(rest)).joints_from_qpos(qpos)


def bvhio_joints(path, scale: float) -> tuple[np.ndarray, float, list[str]]:
    """World joints (T, 28, 3) in metres by bvhio's own forward kinematics, frame time, joint names."""
    import bvhio

    head = bvhio.readAsBvh(str(path), loadKeyFrames=False)
    root = bvhio.readAsHierarchy(str(path))
    by_name = {j.Name: j for j, _, _ in root.layout()}
    out = np.empty((head.FrameCount, sk.NUM_JOINTS, 3))
    for f in range(head.FrameCount):
        root.loadPose(f)
        out[f] = [np.array(by_name[n].PositionWorld) for n in sk.NAMES]
    return out / scale, head.FrameTime, list(by_name)


def test_bvh_read_by_bvhio_matches_the_played_joints(episode, exported, tmp_path):
    played = _fk_of_qpos(episode)
    joints, frame_time, names = bvhio_joints(exported / "cup.bvh", 100.0)  # default: centimetres, z up
    assert sorted(names) == sorted(sk.NAMES) and abs(frame_time - 1 / 30) < 1e-6
    assert joints.shape == played.shape and len(played) > 100
    err = np.linalg.norm(joints - played, axis=-1)
    assert err.max() < 1 * MM, f"bvhio FK off by {err.max() * 1000:.4f} mm"
    assert np.ptp(played[:, 0, :2], axis=0).max() > 0.5  # the character walked: a test that can fail
    # metres and y up: same joints after undoing the basis change
    assert main(["export", str(episode), "--out", str(tmp_path), "--format", "bvh", "--units", "m", "--y-up"]) == 0
    joints_m = bvhio_joints(tmp_path / "cup.bvh", 1.0)[0] @ Y_UP
    assert np.linalg.norm(joints_m - played, axis=-1).max() < 1 * MM
    assert np.abs(bvhio_joints(tmp_path / "cup.bvh", 1.0)[0][:, 0, 1] - played[:, 0, 2]).max() < 1 * MM  # y is up
    rows = np.array([ln.split(",")[3:] for ln in (tmp_path / "cup.objects.csv").read_text().splitlines()[2:]], float)
    obj = played_motion(episode).object_qpos[:, 0]
    np.testing.assert_allclose(rows[:, :3] @ Y_UP, obj[:, :3], atol=1e-6)  # metres, y up
    rot = Rotation.from_quat(rows[:, 3:], scalar_first=True).as_matrix()
    np.testing.assert_allclose(Y_UP.T @ rot @ Y_UP, Rotation.from_quat(obj[:, 3:], scalar_first=True).as_matrix(),
                               atol=1e-5)


def test_bvh_t_pose_is_zero_rotations_and_offsets_are_the_rest_bones():
    from hsi_sim.export.bvh import bvh_text, file_order

    rest = BodyShape.default().rest
    text = bvh_text(rest, rest[None, 0], np.tile(np.eye(3), (1, 22, 1, 1)), units="m")
    rows = text.split("Frame Time:")[1].splitlines()[1].split()
    np.testing.assert_allclose(np.array(rows[:3], float), rest[0], atol=1e-6)
    assert np.abs(np.array(rows[3:], float)).max() < 1e-9
    offsets = [line for line in text.splitlines() if line.strip().startswith("OFFSET")]
    leaves = [j for j in range(sk.NUM_JOINTS) if not sk.children(j)]  # feet, eyes, index1 / ring1: end sites
    assert len(leaves) == 8 and len(offsets) == sk.NUM_JOINTS + len(leaves)
    assert sorted(file_order()) == list(range(sk.NUM_JOINTS)) and text.count("JOINT ") == sk.NUM_JOINTS - 1
    left_knee = text.split("JOINT left_knee")[1].split("OFFSET")[1].split("\n")[0]
    np.testing.assert_allclose(np.array(left_knee.split(), float), rest[4] - rest[1], atol=1e-6)


def test_object_poses_side_file(episode, exported):
    m = played_motion(episode)
    assert m.object_names == ("cup_0",)
    lines = (exported / "cup.objects.csv").read_text().splitlines()
    assert lines[0].startswith("#") and "units cm" in lines[0] and lines[1].startswith("frame,time_s,object")
    rows = [ln.split(",") for ln in lines[2:]]
    assert len(rows) == m.frames
    pos = np.array([r[3:6] for r in rows], float) / 100.0
    np.testing.assert_allclose(pos, m.object_qpos[:, 0, :3], atol=1e-6)
    assert np.linalg.norm(pos[-1] - pos[0]) > 0.05  # the cup was picked up


def _accessor(doc: pygltflib.GLTF2, blob: bytes, i: int) -> np.ndarray:
    a = doc.accessors[i]
    view = doc.bufferViews[a.bufferView]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[a.type]
    dtype = {5126: np.float32, 5125: np.uint32}[a.componentType]
    return np.frombuffer(blob, dtype, a.count * width, view.byteOffset + (a.byteOffset or 0)).reshape(a.count, width)


def glb_world_positions(path, frame: int) -> dict[str, np.ndarray]:
    """Every node's world position (y up, m) at keyframe ``frame``, from the file's own TRS and animation."""
    doc = pygltflib.GLTF2().load(str(path))
    blob = doc.binary_blob()
    trs = {i: [np.array(n.translation or (0, 0, 0), float), np.array(n.rotation or (0, 0, 0, 1), float)]
           for i, n in enumerate(doc.nodes)}
    for ch in doc.animations[0].channels:
        value = _accessor(doc, blob, doc.animations[0].samplers[ch.sampler].output)[frame].astype(float)
        trs[ch.target.node][0 if ch.target.path == "translation" else 1] = value
    out: dict[str, np.ndarray] = {}

    def visit(i: int, rot: Rotation, pos: np.ndarray) -> None:
        r = rot * Rotation.from_quat(trs[i][1])
        p = pos + rot.apply(trs[i][0])
        out[doc.nodes[i].name] = p
        for c in doc.nodes[i].children:
            visit(c, r, p)

    for i in doc.scenes[doc.scene].nodes:
        visit(i, Rotation.identity(), np.zeros(3))
    return out


def _validator() -> list[str]:
    """The command that runs the Khronos glTF validator on a file, installed under the cache; skip if npm is missing."""
    npm, node = shutil.which("npm"), shutil.which("node")
    if not node:
        pytest.skip("node not found: install Node.js (with npm) to run the Khronos glTF validator (gltf-validator)")
    folder = (paths.cache_dir() / "gltf-validator").resolve()
    module = folder / "node_modules" / "gltf-validator"
    if not (module / "package.json").is_file():
        if not npm:
            pytest.skip(f"npm not found: install npm to fetch {VALIDATOR} into {folder}")
        folder.mkdir(parents=True, exist_ok=True)
        res = subprocess.run([npm, "install", "--prefix", str(folder), "--no-audit", "--no-fund", "--silent", VALIDATOR],
                             capture_output=True, text=True, timeout=300)
        if res.returncode != 0:
            pytest.skip(f"could not install {VALIDATOR} from the npm registry: {res.stderr.strip()[:200]}")
    script = folder / "validate.js"
    script.write_text("const fs = require('fs'); const v = require(process.argv[2]);\n"
                      "v.validateBytes(new Uint8Array(fs.readFileSync(process.argv[3])), {maxIssues: 1000})\n"
                      "  .then((r) => console.log(JSON.stringify(r)))\n"
                      "  .catch((e) => { console.error(String(e)); process.exit(1); });\n")
    return [node, str(script), str(module)]


def test_glb_passes_the_khronos_validator(exported):
    res = subprocess.run(_validator() + [str(exported / "cup.glb")], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    report = json.loads(res.stdout)
    errors = [m for m in report["issues"]["messages"] if m["severity"] == 0]
    assert report["issues"]["numErrors"] == 0, errors[:5]
    assert report["issues"]["numWarnings"] == 0, report["issues"]["messages"][:5]
    assert report["info"]["animationCount"] == 1 and report["info"]["totalTriangleCount"] > 1000


def test_glb_loads_in_trimesh_with_the_episode_nodes_and_animation(episode, exported):
    import trimesh

    m = played_motion(episode)
    scene, qpos = scene_qpos(m)
    model = scene.model
    doc = pygltflib.GLTF2().load(str(exported / "cup.glb"))
    assert len(doc.nodes) == model.nbody + 6  # every body, plus eyes / index1 / ring1
    visible = int(np.count_nonzero(np.isin(model.geom_group, (0, 1, 2)) & (model.geom_rgba[:, 3] > 0)))
    loaded = trimesh.load(exported / "cup.glb", force="scene")
    assert len(loaded.graph.nodes_geometry) == visible  # one trimesh node per exported geom
    assert {n.name for n in doc.nodes} <= set(loaded.graph.nodes)
    bounds = loaded.bounds
    assert bounds[1][1] - bounds[0][1] > 2.0 and bounds[1][1] - bounds[0][1] < bounds[1][0] - bounds[0][0]  # y up room

    assert doc.asset.extras == {"fps": 30.0, "frames": m.frames, "units": "m", "up": "y (node 0 turns MuJoCo's z up)"}
    anim = doc.animations[0]
    times = _accessor(doc, doc.binary_blob(), anim.samplers[0].input)[:, 0]
    assert len(times) == m.frames and abs(times[-1] - (m.frames - 1) / m.fps) < 1e-5
    animated = {doc.nodes[c.target.node].name for c in anim.channels}
    assert {f"humanoid/{n}" for n in sk.NAMES[:sk.NUM_BODY_JOINTS]} <= animated and "cup_0" in animated
    assert "sofa_0" not in animated and "book_0" not in animated  # static and untouched bodies stay put

    played = _fk_of_qpos(episode)
    for frame in (0, m.frames // 2, m.frames - 1):
        world = glb_world_positions(exported / "cup.glb", frame)
        joints = np.array([world[f"humanoid/{n}"] for n in sk.NAMES]) @ Y_UP  # back to z up
        assert np.linalg.norm(joints - played[frame], axis=-1).max() < 1 * MM
        np.testing.assert_allclose(world["cup_0"] @ Y_UP, m.object_qpos[frame, 0, :3], atol=1e-5)


def test_smplx_round_trip_through_retarget(episode, exported, tmp_path, capsys):
    played = _fk_of_qpos(episode)
    with np.load(exported / "cup.smplx.npz", allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    assert data["pose_body"].shape == (len(played), 63) and data["root_orient"].shape == (len(played), 3)
    assert data["poses"].shape == (len(played), 165) and float(data["mocap_frame_rate"]) == 30.0
    assert str(data["up_axis"]) == "z" and "not fitted SMPL-X betas" in str(data["note"]) and "betas" not in data
    np.testing.assert_allclose(data["trans"], played[:, 0], atol=1e-9)
    for flags, name in (([], "cup.smplx.npz"), (["--y-up"], "yup.smplx.npz")):
        src = exported / name if not flags else tmp_path / name
        if flags:
            assert main(["export", str(episode), "--out", str(tmp_path), "--name", "yup", "--format", "smplx",
                         *flags]) == 0
        capsys.readouterr()
        assert main(["retarget", str(src), "--out", str(tmp_path / "back.npz")]) == 0
        summary = json.loads(capsys.readouterr().out)
        with np.load(tmp_path / "back.npz") as z:
            back, qpos, rest = z["joints"], z["qpos"], z["rest"]
        err = np.linalg.norm(back - played, axis=-1)
        assert err.max() < 1 * MM and summary["max_error_mm"] < 1.0, f"{flags}: {err.max() * 1000:.4f} mm"
        from hsi_sim.humanoid.model import Humanoid
        np.testing.assert_allclose(Humanoid(BodyShape(rest)).joints_from_qpos(qpos), played, atol=1 * MM)


def test_smplx_axes_follow_smplx_body_frame():
    """At heading 0 in the T-pose, SMPL-X's forward (+z) is the world's +x; its up (+y) is z, or y with --y-up."""
    rest = BodyShape.default().rest
    local = np.tile(np.eye(3), (1, 22, 1, 1))
    local[0, 4] = Rotation.from_euler("y", 60, degrees=True).as_matrix()  # left knee bent about the humanoid's y
    for y_up, up in ((False, [0, 0, 1]), (True, [0, 1, 0])):
        d = to_smplx(rest, rest[None, 0], local, rest[None], y_up=y_up)
        r = Rotation.from_rotvec(d["root_orient"][0])
        np.testing.assert_allclose(r.apply([0, 0, 1]), [1, 0, 0], atol=1e-12)
        np.testing.assert_allclose(r.apply([0, 1, 0]), up, atol=1e-12)
    knee = d["pose_body"][0].reshape(21, 3)[3]  # SMPL-X joint 4 = left_knee, pose_body starts at joint 1
    np.testing.assert_allclose(knee, np.deg2rad(60) * (B.T @ [0, 1, 0]), atol=1e-12)  # about SMPL-X's x (left)
    np.testing.assert_allclose(B.T @ [0, 1, 0], [1, 0, 0])
    j = forward_kinematics(BodyShape(rest).offsets, rest[None, 0], local)[1]
    assert j[0, 4, 2] > j[0, 7, 2]  # knee above ankle: a sane pose to export


def test_bad_input_is_one_line_and_exit_2(episode, tmp_path, capsys):
    cases = [
        (["export", str(tmp_path / "nothing"), "--out", str(tmp_path)], "not found"),
        (["export", str(episode), "--out", str(tmp_path), "--format", "fbx"], "unknown export format fbx"),
        (["export", str(tmp_path), "--out", str(tmp_path)], "holds no episode.npz"),
    ]
    bad = tmp_path / "bad.npz"
    np.savez(bad, trans=np.zeros((3, 3)))
    cases.append((["retarget", str(bad), "--out", str(tmp_path / "x.npz")], "lacks root_orient, pose_body"))
    nan_rest = tmp_path / "nan_rest.npz"
    np.savez(nan_rest, trans=np.zeros((2, 3)), root_orient=np.zeros((2, 3)), pose_body=np.zeros((2, 63)),
             rest=np.full((28, 3), np.nan))
    cases.append((["retarget", str(nan_rest), "--out", str(tmp_path / "x.npz")], "rest in"))
    cases.append((["export", str(episode), "--out", str(tmp_path), "--name", "a/b"], "plain file name"))
    for argv, msg in cases:
        capsys.readouterr()
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip()
        assert err.startswith("hsi-sim: error:") and msg in err and "\n" not in err, err
    assert not list(tmp_path.glob("*.partial*"))
    written = export_motion(played_motion(episode), tmp_path, "lib", ("bvh",))
    assert set(written) == {"bvh", "objects"} and not list(tmp_path.glob(".*partial*"))
