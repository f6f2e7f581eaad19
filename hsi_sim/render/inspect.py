"""Inspection pictures of a scene or an episode, drawn off screen with pyvista (numpy in, pictures out).

What is drawn, on a white background, world z up, metres:

- the floor coloured by the walkable map (``scene.walkable(0.25)``: green where the pelvis can stand
  with 0.25 m clearance, grey where it cannot) and the room's bounds as a dark outline;
- the static occupancy grid (``scene.grid()``, 2 cm voxels, max-pooled to 4 cm so the picture stays
  light) as translucent blue-grey cubes: what the checks, the navigation and the voxel conditions see;
- the MuJoCo geoms of the furniture and objects as light meshes in their own colours (floor and walls
  left out so the room can be seen into), with the furniture's names;
- a path as a tube on the floor: for a scene, optionally the walkable map's shortest path between
  two points; for an episode, the pelvis's path (start green, end black);
- for an episode: each moved object's trajectory (episode ``object_qpos``) as an orange tube, and
  at the worst frame (the most skin depth, DIMOS's P_t = sum of the skin points' depths) the
  10,475 skin points (:mod:`hsi_sim.checks.surface`) coloured by their signed depth in the scene
  SDF (:func:`hsi_sim.checks.metrics.skin_distances`): red inside furniture, white touching, blue
  clear; the objects are drawn where they are at that frame.

A scene gets two panels (a 3-D view and the floor plan from above); an episode a 3-D view of the
room and a close-up of the body at the worst frame. ``.png``: ``Plotter.screenshot``; ``.html``:
the same scene for a browser (vtk.js), through trame-vtk's serializer and its standalone viewer
page, with everything inlined, so it opens offline. Both files are written atomically.

Off screen: VTK's wheel (>= 9.4) renders through EGL or OSMesa without a display. Without
``DISPLAY`` the render window class follows ``MUJOCO_GL`` (:mod:`hsi_sim.gl`): EGL ->
``vtkEGLRenderWindow``, OSMesa -> ``vtkOSOpenGLRenderWindow`` (``VTK_DEFAULT_OPENGL_WINDOW``, a
user's own value wins), so VTK does not first try an X server and warn.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from hsi_sim import skeleton as sk
from hsi_sim.errors import UserError
from hsi_sim.scene.navigation import WalkableMap
from hsi_sim.scene.occupancy import OccupancyGrid

#: picture file kinds
FORMATS = (".png", ".html")
#: walkable-map clearance (m): the body radius of the rollout's navigation
CLEARANCE = 0.25
#: occupancy voxels are max-pooled by this factor (2 cm -> 4 cm)
VOXEL_POOL = 2
#: an object whose position moved more than this (m) over the episode gets a trajectory line
MOVED_M = 0.01
#: colour scale of the skin: signed depth in cm, at least +-this many
DEPTH_SCALE_CM = 2.0
#: default picture size (pixels)
SIZE = (1600, 800)

WALKABLE_RGB, BLOCKED_RGB = "#b9e3a8", "#dcdcdc"
VOXEL_RGB, PATH_RGB, TRACK_RGB = "#7d8fa8", "#1f5fd1", "#ff8c00"
START_RGB, END_RGB = "#2ca02c", "#111111"


@dataclass
class Inspection:
    """What one picture shows, as numpy arrays (world metres), independent of pyvista."""

    title: str
    caption: list[str]
    bounds: np.ndarray  # (xmin, ymin, xmax, ymax)
    grid: OccupancyGrid
    walkable: WalkableMap
    mesh_vertices: np.ndarray  # (V, 3) furniture and objects, at the shown frame
    mesh_faces: np.ndarray  # (F, 3)
    mesh_rgb: np.ndarray  # (F, 3) in [0, 1]
    labels: dict[str, np.ndarray] = field(default_factory=dict)  # name -> label point (3,)
    path: np.ndarray | None = None  # (K, 2) on the floor
    path_name: str = "path"
    tracks: dict[str, np.ndarray] = field(default_factory=dict)  # moved object -> (T, 3)
    skin: np.ndarray | None = None  # (N, 3) skin points at ``frame``
    depth: np.ndarray | None = None  # (N,) signed depth (m): > 0 inside furniture
    frame: int | None = None
    heading: float | None = None  # the body's heading at ``frame`` (rad, skeleton.heading)
    closeup_azimuth: float | None = None  # degrees: where the close-up camera looks from


# -- what to draw (numpy) ----------------------------------------------------------------------------
def furniture_meshes(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                       dict[str, np.ndarray]]:
    """The scene's furniture and objects at ``data``'s pose as one triangle mesh: vertices (V, 3),
    faces (F, 3), face colours (F, 3), and per top-level body the top centre of its geoms (a label
    point). Geoms of the world body (floor, walls) and of the humanoid are left out."""
    from hsi_sim.checks.metrics import _root_bodies
    from hsi_sim.export.gltf import geom_rgba, geom_triangles
    from hsi_sim.scene import format as fmt

    owner = _root_bodies(model)[model.geom_bodyid]
    verts, faces, colours, points = [], [], [], {}
    count = 0
    for g in range(model.ngeom):
        name = model.body(int(owner[g])).name
        if owner[g] == 0 or name.startswith(fmt.HUMANOID_PREFIX) or model.geom_group[g] > fmt.DYNAMIC_GROUP:
            continue
        tri = geom_triangles(model, g)
        if tri is None:
            continue
        v, f = tri
        world = v @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g]
        verts.append(world)
        faces.append(f + count)
        colours.append(np.repeat(geom_rgba(model, g)[None, :3], len(f), axis=0))
        count += len(v)
        points.setdefault(name, []).append(world)
    if not verts:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), np.zeros((0, 3)), {}
    labels = {}
    for name, parts in points.items():
        p = np.concatenate(parts)
        lo, hi = p.min(axis=0), p.max(axis=0)
        labels[name] = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, hi[2] + 0.08])
    return np.concatenate(verts), np.concatenate(faces), np.concatenate(colours), labels


def pooled_occupancy(grid: OccupancyGrid, pool: int = VOXEL_POOL) -> tuple[np.ndarray, np.ndarray, float]:
    """The grid max-pooled by ``pool`` in each axis: occupied (nx, ny, nz), origin (3,), voxel (m)."""
    occ = grid.occupied
    n = -(-np.array(occ.shape) // pool)
    padded = np.zeros(n * pool, dtype=bool)
    padded[: occ.shape[0], : occ.shape[1], : occ.shape[2]] = occ
    pooled = padded.reshape(n[0], pool, n[1], pool, n[2], pool).any(axis=(1, 3, 5))
    return pooled, grid.origin.copy(), grid.voxel * pool


def _static_labels(scene, labels: dict[str, np.ndarray], keep: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """Label the furniture (static objects of the semantic index) and the named objects only, not
    every book on the shelf."""
    static = {o.name for o in scene.index.objects.values() if not o.dynamic}
    return {n: p for n, p in labels.items() if n in static or n in keep}


def scene_inspection(scene, path: tuple[float, float, float, float] | None = None) -> Inspection:
    """A loaded :class:`~hsi_sim.scene.loader.Scene` at its initial state, with the walkable map's
    shortest path from (x0, y0) to (x1, y1) when ``path`` is given (UserError when blocked)."""
    grid, nav = scene.grid(), scene.walkable(CLEARANCE)
    verts, faces, rgb, labels = furniture_meshes(scene.model, scene.make_data())
    caption = [f"occupancy: {int(grid.occupied.sum()):,} voxels of {grid.voxel * 100:.0f} cm "
               f"(drawn pooled to {grid.voxel * VOXEL_POOL * 100:.0f} cm); "
               f"walkable floor: {nav.walkable.mean() * 100:.0f} % of the room at {CLEARANCE:.2f} m clearance"]
    route = None
    if path is not None:
        x0, y0, x1, y1 = (float(v) for v in path)
        route = nav.shortest_path(np.array([x0, y0]), np.array([x1, y1]))
        length = float(np.linalg.norm(np.diff(route, axis=0), axis=1).sum())
        caption.append(f"shortest walkable path ({x0:g}, {y0:g}) -> ({x1:g}, {y1:g}): {length:.2f} m, "
                       f"{len(route)} corners")
    return Inspection(f"scene {scene.name} ({scene.index.room_type})", caption, scene.index.bounds.copy(), grid, nav,
                      verts, faces, rgb, _static_labels(scene, labels), route, "shortest path")


def worst_frame(sdf: np.ndarray) -> int:
    """The frame with the most skin depth (sum over points of max(-sdf, 0)); without penetration
    the frame where the skin comes closest to the furniture."""
    depth = np.maximum(-np.asarray(sdf, dtype=np.float64), 0.0).sum(axis=1)
    return int(np.argmax(depth)) if depth.max() > 0 else int(np.argmin(np.asarray(sdf).min(axis=1)))


def _inside_object(scene, point: np.ndarray) -> str | None:
    """The static object whose bounding box holds ``point`` (the smallest box), else None."""
    best, size = None, np.inf
    for o in scene.index.objects.values():
        lo, hi = o.aabb
        if not o.dynamic and np.all(point >= lo - 0.01) and np.all(point <= hi + 0.01):
            if np.prod(hi - lo) < size:
                best, size = o.name, float(np.prod(hi - lo))
    return best


def _sight_targets(skin: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """Points the close-up must see: the body's centre, top, bottom and its deepest skin point."""
    lo, hi = skin.min(axis=0), skin.max(axis=0)
    mid = (lo + hi) / 2
    return np.array([mid, [mid[0], mid[1], lo[2] + 0.1], [mid[0], mid[1], hi[2] - 0.1], skin[int(np.argmax(depth))]])


def episode_inspection(folder: str | os.PathLike) -> Inspection:
    """An episode folder (``episode.npz`` + ``episode.json``, :mod:`hsi_sim.episode.record`)."""
    from hsi_sim.checks import metrics
    from hsi_sim.checks.surface import sample_surface, world_points
    from hsi_sim.episode.record import load_episode
    from hsi_sim.export import played_motion, scene_qpos

    folder = Path(folder)
    episode = load_episode(folder)  # UserError when the folder is not an episode
    motion = played_motion(folder)
    scene, qpos = scene_qpos(motion)
    grid, nav = scene.grid(), scene.walkable(CLEARANCE)
    surface = sample_surface(scene.humanoid)
    sdf, _ = metrics.skin_distances(surface, scene.humanoid, motion.qpos, grid, scene.index.bounds)
    frame = worst_frame(sdf)
    skin = world_points(surface, scene.humanoid, motion.qpos[frame: frame + 1])[0]
    depth = -sdf[frame].astype(np.float64)

    data = mujoco.MjData(scene.model)
    data.qpos[:] = qpos[frame]
    mujoco.mj_kinematics(scene.model, data)
    verts, faces, rgb, labels = furniture_meshes(scene.model, data)
    tracks = {}
    if motion.object_qpos is not None:
        for k, name in enumerate(motion.object_names):
            pos = motion.object_qpos[:, k, :3]
            if np.linalg.norm(pos - pos[0], axis=1).max() > MOVED_M:
                tracks[name] = pos.copy()

    pene = metrics.penetration(sdf)
    deepest = int(np.argmax(depth))
    where = _inside_object(scene, skin[deepest]) if depth[deepest] > 0 else None
    seconds = frame / motion.fps
    meta = episode.meta
    verdict = "succeeded" if meta.get("success") else "failed"
    instructions = "; ".join(f"\u201c{t}\u201d" for t in meta.get("instructions", [])) or "(no instructions)"
    if depth[deepest] > 0:
        worst = (f"worst frame {frame} of {motion.frames} ({seconds:.1f} s): skin depth sum P_t "
                 f"{np.maximum(depth, 0).sum():.3f} m, deepest {depth[deepest] * 100:.1f} cm at the "
                 f"{sk.NAMES[int(surface.body[deepest])].replace('_', ' ')}" + (f" in {where}" if where else ""))
    else:
        worst = (f"no skin point inside furniture; closest frame {frame} of {motion.frames} ({seconds:.1f} s), "
                 f"{-depth[deepest] * 100:.1f} cm clear")
    caption = [f"{instructions}: {verdict}",
               worst,
               f"whole episode: Pene_mean {pene['pene_mean_m']:.3f} m, Pene_max {pene['pene_max_m']:.3f} m, "
               f"{pene['frames_penetrating'] * 100:.0f} % of frames penetrating"]
    pelvis = motion.joints[:, 0, :2].copy()
    heading = float(sk.heading(motion.joints[frame]))
    return Inspection(f"episode {folder.resolve().name} in {scene.name}", caption, scene.index.bounds.copy(), grid, nav,
                      verts, faces, rgb, _static_labels(scene, labels, tuple(tracks)), pelvis, "pelvis path",
                      tracks, skin, depth, frame, heading, clear_azimuth(grid, _sight_targets(skin, depth), heading))


def load_target(target: str | os.PathLike, path: tuple[float, float, float, float] | None = None) -> Inspection:
    """A scene (library name or MJCF ``.xml``) or an episode folder -> :class:`Inspection`.

    One-line UserErrors: a path that is not there, an unknown scene, a folder that is not an
    episode, ``path`` given with an episode."""
    from hsi_sim.scene import load_scene

    text = os.fspath(target)
    p = Path(text)
    if p.is_dir():
        if path is not None:
            raise UserError("--path is for a scene; an episode shows the pelvis's own path (drop --path)")
        return episode_inspection(p)
    if p.exists() and p.suffix.lower() != ".xml":
        raise UserError(f"{text} is a file but not an MJCF scene (.xml); give a scene name or .xml, "
                        f"or an episode folder (with episode.npz and episode.json)")
    if not p.exists() and (p.suffix or os.sep in text or "/" in text):
        raise UserError(f"{text} not found; give a scene name (hsi-sim scenes list), an MJCF .xml or an episode folder")
    return scene_inspection(load_scene(text), path)


# -- drawing (pyvista) ---------------------------------------------------------------------------------
def offscreen_window() -> None:
    """Without a display, make VTK open the headless window class that matches ``MUJOCO_GL``
    (``VTK_DEFAULT_OPENGL_WINDOW``; a value the user set wins), or raise NoGLBackend."""
    from hsi_sim.gl import NoGLBackend, current_backend, no_backend_message, select_backend

    if os.environ.get("DISPLAY") or os.environ.get("VTK_DEFAULT_OPENGL_WINDOW"):
        return
    window = {"egl": "vtkEGLRenderWindow", "osmesa": "vtkOSOpenGLRenderWindow"}.get(current_backend()
                                                                                   or select_backend() or "")
    if window is None:
        raise NoGLBackend(no_backend_message("VTK needs EGL or OSMesa to draw without a display"))
    os.environ["VTK_DEFAULT_OPENGL_WINDOW"] = window


def _voxel_mesh(grid: OccupancyGrid):
    import pyvista as pv

    occ, origin, voxel = pooled_occupancy(grid)
    if not occ.any():
        return None
    image = pv.ImageData(dimensions=np.array(occ.shape) + 1, spacing=(voxel,) * 3, origin=origin)
    image.cell_data["occupied"] = occ.ravel(order="F").astype(np.uint8)
    return image.threshold(0.5, scalars="occupied").extract_surface(algorithm="dataset_surface")


def _floor_mesh(nav: WalkableMap):
    import pyvista as pv

    nx, ny = nav.walkable.shape
    image = pv.ImageData(dimensions=(nx + 1, ny + 1, 1), spacing=(nav.cell, nav.cell, 1.0),
                         origin=(nav.origin[0], nav.origin[1], 0.002))
    image.cell_data["walkable"] = nav.walkable.ravel(order="F").astype(np.float32)
    return image


def _tube(points: np.ndarray, radius: float):
    import pyvista as pv

    keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-4])
    pts = points[keep]
    if len(pts) < 2:
        return None
    return pv.lines_from_points(pts).tube(radius=radius, n_sides=10)


def top_of(grid: OccupancyGrid, xy: np.ndarray) -> float:
    """Height (m) of the top of the occupied voxels in the column over ``xy`` (0 when free)."""
    idx, inside = grid.indices(np.array([xy[0], xy[1], 0.0]))
    if not inside:
        return 0.0
    column = np.flatnonzero(grid.occupied[idx[0], idx[1]])
    return float(grid.origin[2] + (column[-1] + 1) * grid.voxel) if len(column) else 0.0


def _room(plotter, insp: Inspection, voxel_opacity: float, furniture_opacity: float, paths: bool,
          label_size: int, plan: bool = False) -> list[tuple[str, str]]:
    """Floor (walkable map), outline, voxels, furniture and (``paths``) the path and object tracks,
    the furniture's names when ``label_size`` > 0 (``plan``: seen from above, x to the right).
    Returns the legend entries (text, colour)."""
    import pyvista as pv

    legend = [(f"walkable floor ({CLEARANCE:.2f} m clearance)", WALKABLE_RGB), ("not walkable", BLOCKED_RGB)]
    plotter.add_mesh(_floor_mesh(insp.walkable), scalars="walkable", cmap=[BLOCKED_RGB, WALKABLE_RGB], clim=(0, 1),
                     show_scalar_bar=False, lighting=False)
    x0, y0, x1, y1 = insp.bounds
    outline = np.array([[x0, y0, 0.004], [x1, y0, 0.004], [x1, y1, 0.004], [x0, y1, 0.004], [x0, y0, 0.004]])
    plotter.add_mesh(pv.lines_from_points(outline), color="#333333", line_width=2)
    voxels = _voxel_mesh(insp.grid) if voxel_opacity > 0 else None
    if voxels is not None:
        plotter.add_mesh(voxels, color=VOXEL_RGB, opacity=voxel_opacity, smooth_shading=False)
        legend.append((f"occupied voxels ({insp.grid.voxel * VOXEL_POOL * 100:.0f} cm)", VOXEL_RGB))
    if len(insp.mesh_faces):
        furniture = pv.PolyData.from_regular_faces(insp.mesh_vertices, insp.mesh_faces)
        furniture.cell_data["rgb"] = (np.clip(insp.mesh_rgb, 0, 1) * 255).astype(np.uint8)
        plotter.add_mesh(furniture, scalars="rgb", rgb=True, opacity=furniture_opacity, smooth_shading=False)
    if paths and insp.path is not None and len(insp.path) >= 2:
        floor = np.column_stack([insp.path, np.full(len(insp.path), 0.03)])
        tube = _tube(floor, 0.025)
        if tube is not None:
            plotter.add_mesh(tube, color=PATH_RGB)
        for point, colour in ((floor[0], START_RGB), (floor[-1], END_RGB)):  # on top of furniture, not hidden in it
            centre = np.array([point[0], point[1], max(0.03, top_of(insp.grid, point) + 0.08)])
            plotter.add_mesh(pv.Sphere(radius=0.08, center=centre), color=colour)
        legend += [(insp.path_name, PATH_RGB), ("start", START_RGB), ("end", END_RGB)]
    if paths and insp.tracks:
        for track in insp.tracks.values():
            tube = _tube(track, 0.018)
            if tube is not None:
                plotter.add_mesh(tube, color=TRACK_RGB)
        legend.append(("moved: " + ", ".join(insp.tracks), TRACK_RGB))
    if label_size > 0 and insp.labels:
        names = list(insp.labels)
        points = np.array([insp.labels[n] for n in names])
        if plan:  # a label starts at its point: by the east wall, further west, so it stays in the picture
            points[:, 0] = np.minimum(points[:, 0], x1 - 0.075 * np.array([len(n) for n in names]))
        plotter.add_point_labels(points, names, font_size=label_size,
                                 text_color="#222222", shape_color="white", shape_opacity=0.75, show_points=False,
                                 always_visible=True, margin=2)
    return legend


def _legend(plotter, entries: list[tuple[str, str]], font: int, size: tuple[int, int]) -> None:
    """A legend with black text and a colour square per entry (VTK colours the text of plain
    legend entries in the entry's colour, which is unreadable for light colours on white)."""
    import pyvista as pv
    from pyvista import Color

    w, h = size
    height = min(0.45, len(entries) * font * 1.5 / h)
    width = min(0.5, max(len(t) for t, _ in entries) * font * 0.62 / w + 0.05)
    box = plotter.add_legend(labels=[[t, c] for t, c in entries], bcolor="white", border=True, face="rectangle",
                             loc=None, background_opacity=0.85)
    box.SetPosition(1.0 - width - 0.01, 1.0 - height - 0.07)  # normalized viewport of the panel
    box.SetPosition2(width, height)
    for i, (_, colour) in enumerate(entries):
        icon = pv.ImageData(dimensions=(16, 16, 1))
        icon.point_data["rgb"] = np.tile(np.array(Color(colour).int_rgb, dtype=np.uint8), (256, 1))
        box.SetEntryIcon(i, icon)
        box.SetEntryColor(i, -1.0, -1.0, -1.0)
    box.GetEntryTextProperty().SetColor(0.0, 0.0, 0.0)


def _skin(plotter, insp: Inspection, point_size: float, bar: bool, font: int) -> None:
    import pyvista as pv

    cm = insp.depth * 100.0
    scale = max(DEPTH_SCALE_CM, float(np.ceil(max(cm.max(), 0.0))))
    cloud = pv.PolyData(insp.skin)
    cloud.point_data["depth_cm"] = cm
    args = dict(title="skin depth, cm\n", n_labels=5, fmt="%+.0f", position_x=0.86, position_y=0.12, width=0.1,
                height=0.7, color="black", title_font_size=font, label_font_size=font, vertical=True)
    plotter.add_mesh(cloud, scalars="depth_cm", cmap="coolwarm", clim=(-scale, scale), style="points",
                     point_size=point_size, render_points_as_spheres=True, show_scalar_bar=bar,
                     scalar_bar_args=args)


def _view(plotter, focus: np.ndarray, azimuth_deg: float, elevation_deg: float, bounds=None,
          zoom: float = 1.0) -> None:
    """Camera looking at ``focus`` from ``azimuth`` (degrees from +x, counter-clockwise) and
    ``elevation`` above the horizon, z up, moved to fit ``bounds`` (xmin, xmax, ymin, ymax, zmin,
    zmax; None: everything drawn), then zoomed."""
    a, e = np.deg2rad(azimuth_deg), np.deg2rad(elevation_deg)
    direction = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    plotter.camera_position = [tuple(focus + 10.0 * direction), tuple(focus), (0.0, 0.0, 1.0)]
    plotter.camera.view_angle = 30.0
    plotter.reset_camera(bounds=bounds)
    plotter.camera.zoom(zoom)


def _room_azimuth(insp: Inspection) -> float:
    """The overview's camera direction: in front of the body at the worst frame for an episode
    (so its face and the furniture it is in are seen), else from the south-east."""
    return float(np.rad2deg(insp.heading)) if insp.heading is not None else -60.0


def clear_azimuth(grid: OccupancyGrid, targets: np.ndarray, heading: float, distance: float = 3.5,
                  elevation_deg: float = 20.0) -> float:
    """The close-up camera's azimuth (degrees): of the directions around the body, first its sides
    (heading +-60..90 degrees: seats, beds and backrests are then seen edge on, and what sinks into
    them shows as red below or behind the surface line), the one whose lines of sight to
    ``targets`` (K, 3) cross the fewest occupied voxels (the last 0.6 m before each left out)."""
    offsets = (60.0, -60.0, 90.0, -90.0, 30.0, -30.0, 120.0, -120.0, 0.0, 150.0, -150.0, 180.0)
    e = np.deg2rad(elevation_deg)
    steps = np.linspace(0.6 / distance, 1.0, 48)[:, None, None] * distance
    best, fewest = float(np.rad2deg(heading) + offsets[0]), np.inf
    for off in offsets:
        az = float(np.rad2deg(heading) + off)
        a = np.deg2rad(az)
        direction = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
        samples = (np.atleast_2d(targets)[None] + steps * direction).reshape(-1, 3)
        blocked = int(grid.lookup(samples, outside=False).sum())
        if blocked < fewest:
            best, fewest = az, blocked
    return best


def build_plotter(insp: Inspection, size: tuple[int, int] = SIZE):
    """The off-screen ``pyvista.Plotter`` of ``insp``: two panels over a caption strip, cameras set."""
    import pyvista as pv

    offscreen_window()
    pv.OFF_SCREEN = True
    w, h = int(size[0]), int(size[1])
    plotter = pv.Plotter(off_screen=True, window_size=(w, h), shape=(2, 2), row_weights=[7, 1],
                         groups=[(1, np.s_[:])], border=False)
    plotter.set_background("white")
    font = max(8, int(round(h / 58)))
    panel = (w // 2, h * 7 // 8)
    x0, y0, x1, y1 = insp.bounds
    centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2, 0.3])
    # left: the room in 3-D
    plotter.subplot(0, 0)
    legend = _room(plotter, insp, voxel_opacity=0.35, furniture_opacity=0.55, paths=True, label_size=font)
    if insp.skin is not None:
        _skin(plotter, insp, point_size=max(2.0, h / 450), bar=False, font=font)
    plotter.add_text(insp.title, position="upper_left", font_size=int(font * 1.25), color="black")
    _legend(plotter, legend, font, panel)
    _view(plotter, centre, _room_azimuth(insp), 50.0, zoom=1.15)
    # right: the floor plan (scene) or the close-up of the worst frame (episode)
    plotter.subplot(0, 1)
    if insp.skin is None:
        _room(plotter, insp, voxel_opacity=0.6, furniture_opacity=0.55, paths=True, label_size=font, plan=True)
        plotter.add_text("floor plan from above (x right, y up)", position="upper_left", font_size=font,
                         color="black")
        plotter.camera_position = [tuple(centre + [0, 0, 10.0]), tuple(centre), (0.0, 1.0, 0.0)]
        plotter.enable_parallel_projection()
        plotter.camera.parallel_scale = 0.53 * max(y1 - y0, (x1 - x0) * panel[1] / panel[0])
    else:
        _room(plotter, insp, voxel_opacity=0.0, furniture_opacity=0.3, paths=False, label_size=0)
        _skin(plotter, insp, point_size=max(3.0, h / 170), bar=True, font=font)
        deepest = int(np.argmax(insp.depth))
        if insp.depth[deepest] > 0:
            plotter.add_point_labels(insp.skin[deepest][None], [f"deepest {insp.depth[deepest] * 100:.1f} cm"],
                                     font_size=font, text_color="black", point_color="black", point_size=12,
                                     shape_color="white", shape_opacity=0.8, always_visible=True,
                                     render_points_as_spheres=True)
        plotter.add_text(f"frame {insp.frame} close up: the {len(insp.skin):,} skin points by depth in the scene SDF\n"
                         "red = inside furniture, white = touching, blue = clear (furniture see-through)",
                         position="upper_left", font_size=font, color="black")
        lo, hi = insp.skin.min(axis=0) - 0.15, insp.skin.max(axis=0) + 0.15
        _view(plotter, (lo + hi) / 2, insp.closeup_azimuth, 20.0, bounds=np.column_stack([lo, hi]).ravel(),
              zoom=1.3)
    # bottom: the caption
    plotter.subplot(1, 0)
    plotter.add_text("\n".join(insp.caption), position="upper_left", font_size=font, color="#222222")
    return plotter


def html_text(plotter) -> str:
    """The plotter's scene as one self-contained HTML page (vtk.js and the data inlined): trame-vtk's
    render-window serializer, zipped, in its standalone viewer page; no server, no network."""
    from trame_vtk.modules.vtk.serializers import (SynchronizationContext, extract_array_hash, initialize_serializers,
                                                   reference_id, serialize)
    from trame_vtk.tools.vtksz2html import write_html

    initialize_serializers()
    context = SynchronizationContext()
    window = plotter.render_window
    plotter.render()
    state = serialize(None, window, reference_id(window), context, 1)
    camera = window.GetRenderers().GetFirstRenderer().GetActiveCamera()
    state["extra"] = {"vtkRefId": reference_id(window), "centerOfRotation": camera.GetFocalPoint(),
                      "camera": reference_id(camera)}
    hashes = {e["hash"]: dict(**e, content=context.get_cached_data_array(e["hash"], False))
              for e in extract_array_hash(state)}
    archive = io.BytesIO()
    with zipfile.ZipFile(archive, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr("index.json", json.dumps({"hashes": hashes, "scene": state}))
    page = io.StringIO()
    write_html(archive.getvalue(), page)
    return page.getvalue()


def check_output(out: str | os.PathLike) -> Path:
    """``out`` as a path ending in .png or .html whose folder exists or can be made, or a UserError."""
    out = Path(out)
    if out.suffix.lower() not in FORMATS:
        raise UserError(f"--out {out} must end in .png or .html (got {out.suffix or 'no extension'!r})")
    if out.is_dir():
        raise UserError(f"--out {out} is a folder; give a file name ending in .png or .html")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UserError(f"cannot create the folder of --out {out} ({e.strerror}); choose another --out") from None
    if not os.access(out.parent, os.W_OK):
        raise UserError(f"cannot write to {out.parent}; choose another --out")
    return out


def write_picture(insp: Inspection, out: str | os.PathLike, size: tuple[int, int] = SIZE) -> Path:
    """Draw ``insp`` into ``out`` (.png: a screenshot of ``size`` pixels; .html: the interactive
    scene), atomically. Returns the path."""
    from hsi_sim.episode.record import atomic_write
    from hsi_sim.render.video import write_png

    out = check_output(out)
    plotter = build_plotter(insp, size)
    try:
        if out.suffix.lower() == ".png":
            image = plotter.screenshot(None, return_img=True)
            write_png(np.ascontiguousarray(image[..., :3]), out)
        else:
            text = html_text(plotter)
            atomic_write(out, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))
    finally:
        plotter.close()
    return out


def inspect(target: str | os.PathLike, out: str | os.PathLike, path: tuple[float, float, float, float] | None = None,
            size: tuple[int, int] = SIZE) -> tuple[Path, Inspection]:
    """``hsi-sim inspect``: a scene or episode folder -> a picture at ``out`` (.png or .html)."""
    check_output(out)  # a bad --out before any work
    insp = load_target(target, path)
    return write_picture(insp, out, size), insp
