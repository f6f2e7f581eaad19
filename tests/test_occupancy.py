import mujoco
import numpy as np
import pytest
import trimesh

from hsi_sim.conditions.voxels import DynamicStamp, LocalGridSpec, LocalVoxelizer, _inside_local, as_channels
from hsi_sim.scene import load_scene
from hsi_sim.scene.occupancy import OccupancyGrid, build_grid, cache_key, scene_grid, static_geoms
from hsi_sim.scene.room import build_room

G = mujoco.mjtGeom


def _primitive_room() -> mujoco.MjSpec:
    """A 3 x 3 m room of primitives at odd sizes and angles (no surface on a voxel centre)."""
    spec = build_room(size=(3.0, 3.0), furnished=False)
    wb = spec.worldbody
    rot = lambda a, axis: np.r_[np.cos(a / 2), np.sin(a / 2) * np.asarray(axis, float) / np.linalg.norm(axis)]
    b = wb.add_body(name="box_1", pos=[-0.8137, -0.6021, 0.4113], quat=rot(0.61, [0.2, 0.3, 1.0]))
    b.add_geom(type=G.mjGEOM_BOX, size=[0.3071, 0.2113, 0.2517])
    b = wb.add_body(name="ball_1", pos=[0.7013, -0.5571, 0.5291])
    b.add_geom(type=G.mjGEOM_SPHERE, size=[0.2379, 0, 0])
    b = wb.add_body(name="drum_1", pos=[0.6113, 0.6527, 0.3519], quat=rot(0.37, [1.0, 0.2, 0.0]))
    b.add_geom(type=G.mjGEOM_CYLINDER, size=[0.2213, 0.2817, 0])
    b = wb.add_body(name="pill_1", pos=[-0.6419, 0.7231, 0.6177], quat=rot(1.1, [0.3, 1.0, 0.1]))
    b.add_geom(type=G.mjGEOM_CAPSULE, size=[0.1311, 0.2519, 0])
    b = wb.add_body(name="egg_1", pos=[0.0517, 0.0311, 1.3113], quat=rot(0.8, [1.0, 1.0, 0.3]))
    b.add_geom(type=G.mjGEOM_ELLIPSOID, size=[0.2911, 0.1817, 0.1219])
    return spec


def _analytic(model, data, points):
    out = np.zeros(len(points), dtype=bool)
    for g in static_geoms(model):
        if model.geom_type[g] == G.mjGEOM_PLANE:
            continue
        local = (points - data.geom_xpos[g]) @ data.geom_xmat[g].reshape(3, 3)
        out |= _inside_local(model, g, local, None)
    return out


def _centres(grid):
    xs, ys, zs = (grid.centres(a) for a in range(3))
    return np.stack(np.meshgrid(xs, ys, zs, indexing="ij"), axis=-1).reshape(-1, 3)


def test_primitives_exact():
    scene = load_scene(_primitive_room())
    data = scene.make_data()
    grid = build_grid(scene.model, data, scene.index.bounds, voxel=0.02, height=1.6)
    truth = _analytic(scene.model, data, _centres(grid)).reshape(grid.shape)
    assert truth.sum() > 10000
    assert np.count_nonzero(grid.occupied != truth) == 0
    # the humanoid (group 2) is not part of the static grid
    assert not grid.lookup(np.array([[0.0, 0.0, 0.9]]))[0]


def test_mesh_furniture_matches_trimesh_containment():
    spec = build_room(size=(3.0, 3.0), furnished=False)
    meshes = {
        "ring": trimesh.creation.annulus(r_min=0.12, r_max=0.33, height=0.41),  # not convex: a hole
        "cone": trimesh.creation.cone(radius=0.31, height=0.67, sections=24),
        "slab": trimesh.convex.convex_hull(np.random.default_rng(3).random((40, 3)) * [0.7, 0.5, 0.23]),
    }
    places = {"ring": (-0.6, -0.5, 0.3), "cone": (0.55, -0.4, 0.05), "slab": (-0.3, 0.3, 0.61)}
    for name, mesh in meshes.items():
        assert mesh.is_watertight
        spec.add_mesh(name=name, uservert=mesh.vertices.ravel(), userface=mesh.faces.ravel())
        body = spec.worldbody.add_body(name=f"{name}_1", pos=places[name])
        body.add_geom(type=G.mjGEOM_MESH, meshname=name)
    scene = load_scene(spec)
    data = scene.make_data()
    grid = build_grid(scene.model, data, scene.index.bounds, voxel=0.02, height=1.2)
    centres = _centres(grid)
    truth = np.zeros(len(centres), dtype=bool)
    for name, mesh in meshes.items():
        lo, hi = mesh.bounds + np.array(places[name])
        near = np.all((centres >= lo - 0.02) & (centres <= hi + 0.02), axis=1)
        truth[near] |= mesh.contains(centres[near] - np.array(places[name]))
    occ = grid.occupied.ravel()
    relevant = occ | truth
    agreement = 1.0 - np.count_nonzero(occ[relevant] != truth[relevant]) / relevant.sum()
    assert relevant.sum() > 5000 and agreement >= 0.995, agreement
    ring_hole = np.array([[-0.6, -0.5, 0.35]])
    assert not grid.lookup(ring_hole)[0] and grid.lookup(np.array([[-0.6 + 0.22, -0.5, 0.35]]))[0]


def test_cache_hit_and_invalidation(tmp_path, monkeypatch):
    monkeypatch.setenv("HSI_SIM_CACHE", str(tmp_path))
    scene = load_scene(build_room(size=(3.0, 3.0)))
    data = scene.make_data()
    a = scene_grid(scene.model, data, scene.index.bounds, height=1.2)
    files = list((tmp_path / "occupancy").glob("*.npz"))
    assert len(files) == 1
    b = scene_grid(scene.model, data, scene.index.bounds, height=1.2)
    assert np.array_equal(a.occupied, b.occupied) and len(list((tmp_path / "occupancy").glob("*.npz"))) == 1
    key = cache_key(scene.model, data, scene.index.bounds, 0.02, 1.2)
    spec = build_room(size=(3.0, 3.0))
    spec.body("chair").pos = [1.0, 0.4, 0.0]  # move one piece of furniture
    moved = load_scene(spec)
    d2 = moved.make_data()
    assert cache_key(moved.model, d2, moved.index.bounds, 0.02, 1.2) != key
    c = scene_grid(moved.model, d2, moved.index.bounds, height=1.2)
    assert len(list((tmp_path / "occupancy").glob("*.npz"))) == 2 and not np.array_equal(a.occupied, c.occupied)
    files[0].write_bytes(b"garbage")  # a corrupt cache entry is rebuilt, not trusted
    again = scene_grid(scene.model, data, scene.index.bounds, height=1.2)
    assert np.array_equal(again.occupied, a.occupied)


def test_save_load_round_trip(tmp_path):
    occ = np.random.default_rng(0).random((7, 5, 3)) > 0.5
    g = OccupancyGrid(occ, np.array([1.0, -2.0, 0.0]), 0.05)
    back = OccupancyGrid.load(g.save(tmp_path / "g.npz"))
    assert np.array_equal(back.occupied, occ) and np.allclose(back.origin, g.origin) and back.voxel == 0.05


def test_signed_distance_depth():
    spec = build_room(size=(3.0, 3.0), furnished=False)
    b = spec.worldbody.add_body(name="cabinet_1", pos=[0.3, 0.2, 0.0])
    b.add_geom(type=G.mjGEOM_BOX, size=[0.3, 0.25, 0.45], pos=[0, 0, 0.45])
    scene = load_scene(spec)
    grid = build_grid(scene.model, scene.make_data(), scene.index.bounds, height=1.2)
    top = np.array([0.3, 0.2, 0.9])
    sd = grid.signed_distance(np.array([top - [0, 0, 0.05], top + [0, 0, 0.05], top - [0, 0, 0.2]]))
    np.testing.assert_allclose(sd, [-0.05, 0.05, -0.2], atol=0.011)


def _voxelizer_scene():
    spec = build_room(size=(4.0, 4.0), furnished=False)
    wall = spec.worldbody.add_body(name="shelf_1", pos=[0.9, 0.0, 0.0])  # a block 0.9 m ahead of +x
    wall.add_geom(type=G.mjGEOM_BOX, size=[0.05, 0.3, 0.6], pos=[0, 0, 0.6])
    cup = spec.worldbody.add_body(name="cup_1", pos=[0.0, 0.4, 0.8])
    cup.add_freejoint()
    cup.add_geom(type=G.mjGEOM_CYLINDER, size=[0.05, 0.06, 0], mass=0.3)
    scene = load_scene(spec)
    data = scene.make_data()
    grid = build_grid(scene.model, data, scene.index.bounds, height=1.6)
    return scene, data, LocalVoxelizer(grid, dynamic=DynamicStamp(scene.model))


def test_local_grid_turns_with_the_heading():
    scene, data, vox = _voxelizer_scene()
    centre = np.array([0.5, 0.0])
    ahead = vox.local(centre, 0.0)  # the block is 0.4 m ahead (+x of the grid)
    n = ahead.shape[0]
    assert ahead[n - 8:, 12:20, 5:25].any() and not ahead[: n // 2, :, 5:25].any()
    # turning the character by +90 degrees about the same point turns the grid: a point with
    # grid coordinates (a_x, a_y) at heading h has (a_y, -a_x) at h + 90, so B[j, n-1-i] = A[i, j]
    for h in (0.0, 0.7, -2.0):
        a = vox.local(centre, h)
        b = vox.local(centre, h + np.pi / 2)
        i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
        expected = np.empty_like(a)
        expected[j, n - 1 - i] = a[i, j]
        assert np.count_nonzero(b != expected) == 0
    left = vox.local(centre, -np.pi / 2)  # facing -y: the block is on the character's left (+y)
    assert left[12:20, n - 8:, 5:25].any() and not left[:, : n // 2, 5:25].any()


def test_out_of_bounds_is_occupied_and_dynamic_objects_stamped():
    scene, data, vox = _voxelizer_scene()
    corner = vox.local(np.array([-1.95, -1.95]), 0.0)  # room corner: most of the grid is outside
    assert corner[:10, :10].all() and not corner[20:, 20:, 10:].any()
    bare = vox.local(np.array([0.0, 0.0]), 0.0)
    with_cup = vox.local(np.array([0.0, 0.0]), 0.0, data)
    added = with_cup & ~bare
    assert 10 < added.sum() < 200
    i, j, k = np.argwhere(added).mean(axis=0)
    cell = 1.2 / 32
    assert abs((j + 0.5) * cell - 0.6 - 0.4) < 0.03  # cup at y = +0.4 in the grid frame


def test_dual_grid_rules_and_channels():
    scene, data, vox = _voxelizer_scene()
    p = np.array([0.0, 0.0])
    far_goal = np.array([0.0, 3.0])
    dual = vox.dual(p, 0.0, "locomotion", far_goal)
    np.testing.assert_array_equal(dual[1], vox.local(np.array([0.0, 0.8]), 0.0))
    np.testing.assert_array_equal(vox.dual(p, 0.0, "hand_held", far_goal)[1], dual[0])
    np.testing.assert_array_equal(vox.dual(p, 0.0, "reach", np.array([0.5, 0.1]))[1], vox.local(np.array([0.5, 0.1]), 0.0))
    ch = as_channels(dual)
    assert ch.shape == (64, 32, 32)
    np.testing.assert_array_equal(ch[32 + 7], dual[1, :, :, 7])
    assert LocalGridSpec().offsets()[1][0] == pytest.approx(0.1 + 1.1 / 64)
