"""Scene library, builder, furniture, objects, generator and the `scenes` CLI."""

import json
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from hsi_sim.cli.main import main
from hsi_sim.paths import scenes_dir
from hsi_sim.scene import format as fmt
from hsi_sim.scene import furniture as F
from hsi_sim.scene import geometry as G
from hsi_sim.scene import objects as O
from hsi_sim.scene.builder import SceneBuilder, polygons_overlap
from hsi_sim.scene.generate import generate_scenes
from hsi_sim.scene.library import EVAL_SCENES, SCENES

MANIFEST = scenes_dir() / "manifest.json"
SIM_SECONDS = 1.0


@pytest.fixture(scope="module")
def manifest() -> list[dict]:
    return json.loads(MANIFEST.read_text())


@pytest.fixture(scope="module")
def builders() -> dict[str, SceneBuilder]:
    return {name: recipe() for name, recipe in SCENES.items()}


# ---------------------------------------------------------------- pieces
def _all_meshes():
    yield "rounded_slab", G.rounded_slab(1.0, 0.5, 0.1, 0.05)
    yield "cushion", G.rounded_slab(0.6, 0.6, 0.15, 0.08, bevel=0.04)
    yield "frustum", G.frustum(0.1, 0.05, 0.2)
    yield "cone", G.frustum(0.1, 0.0, 0.2)
    yield "revolve", G.revolve([(0, 0), (0.05, 0), (0.08, 0.1), (0.03, 0.2), (0, 0.2)])
    yield "chamfered_box", G.chamfered_box(0.3, 0.2, 0.1, 0.02)
    yield "half_ellipsoid", G.half_ellipsoid(0.03, 0.05, 0.02)
    yield "prism", G.prism(np.array([[0, 0], [1, 0], [0, 1]]), 0.1)
    for kind in F.KINDS:
        for p in F.design(kind).parts:
            if p.shape == "mesh":
                yield f"{kind}/{p.name}", p.mesh
    for cat in O.CATEGORIES:
        for p in O.design(cat).parts:
            if p.shape == "mesh":
                yield f"{cat}/{p.name}", p.mesh


def test_mesh_pieces_are_watertight_and_convex():
    count = 0
    for name, mesh in _all_meshes():
        assert mesh.is_watertight and mesh.is_convex and mesh.volume > 0, name
        count += 1
    assert count > 40


def test_catalogues():
    assert len(F.KINDS) >= 22 and len(O.CATEGORIES) >= 24
    for cat in O.CATEGORIES:
        d = O.design(cat)
        assert 0.005 < d.mass < 3.0 and d.height > 0 and all(h > 0 for h in d.half), cat
    for kind in ("sofa", "armchair", "bed", "chair", "office_chair", "stool", "bar_stool"):
        assert any(a.kind == "sit" for a in F.design(kind).anchors), kind
    assert F.design("bed").anchors[-1].kind == "lie" and F.design("sofa").anchors[-1].kind == "lie"
    seat = {k: F.design(k).anchors[0].pos[2] - F.SIT_ABOVE_SEAT for k in ("chair", "sofa", "bar_stool")}
    assert seat == pytest.approx({"chair": 0.45, "sofa": 0.42, "bar_stool": 0.75})
    with pytest.raises(ValueError, match="unknown furniture kind"):
        F.design("throne")


def test_builder_rejects_overlaps_and_leaving_the_room():
    b = SceneBuilder("t", "office", (4.0, 4.0))
    b.add_furniture("desk", "desk_0", 0.0, 0.0)
    with pytest.raises(ValueError, match="overlaps desk_0"):
        b.add_furniture("chair", "chair_0", 0.2, 0.2)
    with pytest.raises(ValueError, match="leaves the room"):
        b.add_furniture("bookshelf", "bookshelf_0", 1.95, 0.0)
    with pytest.raises(ValueError, match="does not fit"):
        b.add_object("laptop", "laptop_0", on="desk_0", slot=(0.3, 0.0))
    b.add_object("mug", "mug_0", on="desk_0", slot=(0.0, 0.2))
    with pytest.raises(ValueError, match="overlaps mug_0"):
        b.add_object("cup", "cup_0", on="desk_0", slot=(0.0, 0.25))
    with pytest.raises(ValueError, match="used twice"):
        b.add_object("cup", "mug_0", on="desk_0", slot=(0.0, -0.3))


# ---------------------------------------------------------------- the library
def test_library_manifest_and_files(manifest):
    assert [e["name"] for e in manifest] == list(SCENES)
    for e in manifest:
        assert set(e) == {"name", "room_type", "split", "path", "objects"}
        assert e["split"] == ("eval" if e["name"] in EVAL_SCENES else "train")
        path = MANIFEST.parent / e["path"]
        assert 'file="' not in path.read_text()  # self-contained: inline meshes, builtin textures
        model = mujoco.MjModel.from_xml_path(str(path))
        dyn = [model.body(i).name for i in range(model.nbody) if model.body_jntnum[i] == 1]
        assert dyn == e["objects"] and len(dyn) >= 3
    types = [e["room_type"] for e in manifest]
    assert all(types.count(t) >= 2 for t in fmt.ROOM_TYPES)
    evals = [e for e in manifest if e["split"] == "eval"]
    assert len(evals) * 5 == len(manifest) and len({e["room_type"] for e in evals}) == 3


def test_library_files_are_up_to_date(builders):
    """scenes_mjcf/ is what library.py builds (rebuild: python -m hsi_sim.scene.library)."""
    for name, b in builders.items():
        assert (MANIFEST.parent / f"{name}.xml").read_text() == b.xml(), name


def test_library_object_categories(builders):
    cats = {o.design.category for b in builders.values() for o in b.objects.values()}
    assert len(cats) >= 20, sorted(cats)


def test_library_layouts(builders):
    for name, b in builders.items():
        sx, sy = b.size
        assert 4.0 <= min(sx, sy) and max(sx, sy) <= 7.0, name
        fs = list(b.furniture.values())
        for i, f in enumerate(fs):
            assert b.contains(f.footprint), f.name
            for g in fs[i + 1:]:
                assert not polygons_overlap(f.footprint, g.footprint), (name, f.name, g.name)
        assert b.unreachable() == [], name
        assert b.blocked_pairs(limit=1), f"{name}: no straight path between anchors crosses furniture"


def _geom_points(m: mujoco.MjModel, d: mujoco.MjData, g: int) -> np.ndarray:
    """World points covering geom g (mesh vertices, box corners, sampled round surfaces)."""
    t, s = m.geom_type[g], m.geom_size[g]
    if t == mujoco.mjtGeom.mjGEOM_MESH:
        mid = m.geom_dataid[g]
        local = m.mesh_vert[m.mesh_vertadr[mid]: m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
    elif t == mujoco.mjtGeom.mjGEOM_BOX:
        local = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * s
    else:
        U, V = np.meshgrid(np.linspace(0, 2 * np.pi, 33)[:-1], np.linspace(-np.pi / 2, np.pi / 2, 9))
        dirs = np.stack([np.cos(V) * np.cos(U), np.cos(V) * np.sin(U), np.sin(V)], -1).reshape(-1, 3)
        if t == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
            local = dirs * s
        elif t == mujoco.mjtGeom.mjGEOM_SPHERE:
            local = dirs * s[0]
        else:  # capsule, cylinder: a cover of spheres / rings at both ends
            ring = dirs * [s[0], s[0], s[0] if t == mujoco.mjtGeom.mjGEOM_CAPSULE else 0.0]
            local = np.concatenate([ring + [0, 0, s[1]], ring - [0, 0, s[1]]])
    return local @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g]


def test_footprints_cover_the_furniture(builders):
    for name, b in builders.items():
        m = mujoco.MjModel.from_xml_path(str(MANIFEST.parent / f"{name}.xml"))
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        for f in b.furniture.values():
            poly = f.footprint
            edges = np.roll(poly, -1, axis=0) - poly
            normals = np.stack([edges[:, 1], -edges[:, 0]], 1) / np.linalg.norm(edges, axis=1, keepdims=True)
            for g in np.flatnonzero(m.geom_bodyid == m.body(f.name).id):
                p = _geom_points(m, d, g)
                assert p[:, 2].min() >= -1e-6, (name, m.geom(g).name)
                out = np.einsum("pk,ek->pe", p[:, :2], normals) - np.einsum("ek,ek->e", poly, normals)
                assert out.max() < 1e-3, (name, m.geom(g).name, out.max())


def _rest(path: Path, seconds: float = SIM_SECONDS) -> tuple[float, float, str]:
    """Simulate a scene file (no humanoid); (largest displacement m, largest rotation deg, its body)."""
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    bodies = [i for i in range(m.nbody) if m.body_jntnum[i] == 1]
    p0, q0 = d.xpos[bodies].copy(), d.xquat[bodies].copy()
    for _ in range(int(round(seconds / m.opt.timestep))):
        mujoco.mj_step(m, d)
    moved = np.linalg.norm(d.xpos[bodies] - p0, axis=1)
    turned = np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(d.xquat[bodies] * q0, axis=1)), 0, 1)))
    k = int(np.argmax(moved / 0.01 + turned / 5.0))
    return float(moved.max()), float(turned.max()), m.body(bodies[k]).name


def test_library_objects_rest(manifest):
    for e in manifest:
        moved, turned, body = _rest(MANIFEST.parent / e["path"])
        assert moved < 0.01 and turned < 5.0, (e["name"], body, moved, turned)


def test_library_loads_with_the_humanoid():
    from hsi_sim.scene.loader import load_scene

    scene = load_scene("living_room_01")
    idx = scene.index
    assert idx.room_type == "living_room" and idx.categories["sofa"] == ["sofa_0"]
    kinds = {a.kind for a in idx.anchors}
    assert kinds == set(fmt.ANCHOR_KINDS)
    sofa = scene.object("sofa_0")
    assert sofa.anchor("sit").facing == pytest.approx(math.pi / 2, abs=1e-6)  # the sofa at wall y- faces +y


# ---------------------------------------------------------------- the generator
def test_generator_is_deterministic_and_valid(tmp_path):
    a = generate_scenes(3, 11, tmp_path / "a")
    generate_scenes(3, 11, tmp_path / "b")
    c = generate_scenes(3, 12, tmp_path / "c")
    files = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert files == sorted(p.name for p in (tmp_path / "b").iterdir()) and len(files) == 4
    for f in files:
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f
    xa = [(tmp_path / "a" / e["path"]).read_text() for e in a]
    xc = [(tmp_path / "c" / e["path"]).read_text() for e in c]
    assert all(p != q for p, q in zip(xa, xc))
    for e in a:
        assert len(e["objects"]) >= 3 and e["split"] == "train" and e["room_type"] in fmt.ROOM_TYPES
        moved, turned, body = _rest(tmp_path / "a" / e["path"])
        assert moved < 0.01 and turned < 5.0, (e["name"], body, moved, turned)


def test_generated_layouts_are_walkable_and_cluttered():
    from hsi_sim.scene.generate import generate_scene

    for index in range(3):
        b = generate_scene(11, index)
        assert b.unreachable() == [] and b.blocked_pairs(limit=1)
        x0, y0, x1, y1 = b.bounds
        assert 4.0 <= x1 - x0 <= 7.0 and 4.0 <= y1 - y0 <= 7.0


# ---------------------------------------------------------------- the CLI
def test_cli_scenes_list_json(capsys, manifest):
    assert main(["scenes", "list", "--json"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [json.loads(line) for line in lines] == manifest
    assert main(["scenes", "list"]) == 0
    out = capsys.readouterr().out
    assert "living_room_01" in out and len(out.strip().splitlines()) == len(manifest)


def test_cli_scenes_generate(capsys, tmp_path):
    assert main(["scenes", "generate", "--count", "2", "--seed", "3", "--out", str(tmp_path)]) == 0
    entries = json.loads((tmp_path / "manifest.json").read_text())
    assert len(entries) == 2 and all((tmp_path / e["path"]).is_file() for e in entries)
    assert "wrote 2 scenes" in capsys.readouterr().out


@pytest.mark.parametrize("argv, words", [
    (["--count", "0"], ("--count", "positive")),
    (["--count", "-3"], ("--count", "positive")),
])
def test_cli_scenes_generate_bad_count(capsys, tmp_path, argv, words):
    code = main(["scenes", "generate", *argv, "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err
    lines = [line for line in err.strip().splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1 and lines[0].startswith("hsi-sim: error: ")
    assert all(w in lines[0] for w in words) and not (tmp_path / "x").exists()


def test_cli_scenes_generate_unwritable_out(capsys, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    code = main(["scenes", "generate", "--count", "1", "--out", str(blocker / "sub")])
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "writable" in lines[0]
