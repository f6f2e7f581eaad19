"""Overlays drawn over a scene in the viewer: lists of ``mujoco.MjvGeom`` (Studio's ``extra_geoms``).

Layers (each a toggle in the panel):
- ``goal``: the clicked goal (a green post on a disc);
- ``voxels``: the character's dual local grids (current: blue, predictive: orange), as the rollout
  builds them for the stage of the frame (:mod:`hsi_sim.conditions.voxels`), drawn 2x coarser
  (a cell of 2x2x2 grid cells is drawn when any is occupied) to stay within Studio's geom budget;
- ``path``: the walk's planned path on the walkable map (white segments) and the stage goals
  (pelvis goals: cyan, hand goals: magenta);
- ``anchors``: the scene's anchors (sit: blue, lie: purple, place: yellow, others grey) with a
  short stick along their facing;
- ``penetration``: skin points of the played body inside furniture at this frame, red, the deepest
  first (at most ``MAX_POINTS``);
- ``contacts``: MuJoCo's contacts of the humanoid at this frame, yellow.

All positions are world metres (z up). ``OverlayBuilder.build`` fills a private ``MjvScene`` with
the renderer helpers of :mod:`hsi_sim.render.voxels` and returns deep copies of its geoms."""

from __future__ import annotations

import copy

import mujoco
import numpy as np

from hsi_sim import skeleton as sk
from hsi_sim.checks.metrics import skin_distances
from hsi_sim.checks.surface import sample_surface, world_points
from hsi_sim.conditions.voxels import LocalGridSpec, LocalVoxelizer, predictive_centre
from hsi_sim.render.voxels import CURRENT_RGBA, PREDICTIVE_RGBA, add_grid, add_outline
from hsi_sim.scene import Scene
from hsi_sim.scene.format import HUMANOID_PREFIX

LAYERS = ("goal", "voxels", "path", "anchors", "penetration", "contacts")
MAX_GEOMS = 1000  # Studio's web viewer streams at most 1024 extra geoms
MAX_POINTS = 250
ANCHOR_RGBA = {"sit": (0.2, 0.4, 1.0, 0.9), "lie": (0.6, 0.2, 0.9, 0.9), "place": (1.0, 0.85, 0.1, 0.9)}
EYE = np.eye(3).ravel()


class OverlayBuilder:
    """Overlay geoms for one scene (the scene's grid and walkable map are reused)."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        self.buf = mujoco.MjvScene(scene.model, maxgeom=MAX_GEOMS)
        self.grid = scene.grid()
        self.voxelizer = LocalVoxelizer(self.grid)
        self.coarse = LocalGridSpec(cells=LocalGridSpec().cells // 2)
        self._surface = None
        self._paths: dict[tuple, np.ndarray] = {}
        self._humanoid_bodies = {b for b in range(scene.model.nbody)
                                 if scene.model.body(b).name.startswith(HUMANOID_PREFIX)}

    # -- primitives -----------------------------------------------------------------------------
    def _geom(self, gtype, size, pos, rgba, mat=EYE) -> mujoco.MjvGeom | None:
        if self.buf.ngeom >= self.buf.maxgeom:
            return None
        g = self.buf.geoms[self.buf.ngeom]
        mujoco.mjv_initGeom(g, gtype, np.asarray(size, float), np.asarray(pos, float), np.asarray(mat, float),
                            np.asarray(rgba, np.float32))
        self.buf.ngeom += 1
        return g

    def _line(self, a, b, rgba, width=0.012) -> None:
        g = self._geom(mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), rgba)
        if g is not None:
            mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_CAPSULE, width, np.asarray(a, float), np.asarray(b, float))

    def _sphere(self, pos, r, rgba) -> None:
        self._geom(mujoco.mjtGeom.mjGEOM_SPHERE, (r, r, r), pos, rgba)

    # -- layers ---------------------------------------------------------------------------------
    def goal(self, goal: np.ndarray) -> None:
        x, y = float(goal[0]), float(goal[1])
        self._geom(mujoco.mjtGeom.mjGEOM_CYLINDER, (0.18, 0.18, 0.005), (x, y, 0.006), (0.1, 0.8, 0.2, 0.6))
        self._line((x, y, 0.0), (x, y, 1.0), (0.1, 0.8, 0.2, 0.9), 0.015)
        self._sphere((x, y, 1.0), 0.05, (0.1, 0.8, 0.2, 1.0))

    def voxels(self, joints: np.ndarray, stage: dict | None) -> None:
        """The dual grid at this frame's pelvis and heading, for the frame's stage kind and goal."""
        pelvis, heading = joints[sk.PELVIS, :2], float(sk.heading(joints))
        kind = stage["kind"] if stage else "locomotion"
        g = (stage.get("pelvis_goal") or stage.get("hand_goal")) if stage else None
        goal = None if g is None else np.asarray(g[:2], float)
        dual = self.voxelizer.dual(pelvis, heading, kind, goal, None, outside_occupied=False)
        centres = [pelvis, predictive_centre(pelvis, kind, goal)]
        for k, (occ, rgba) in enumerate(zip(dual, (CURRENT_RGBA, PREDICTIVE_RGBA))):
            if k == 1 and centres[1] is None:
                continue
            n = occ.shape[0] // 2
            coarse = occ.reshape(n, 2, n, 2, n, 2).any(axis=(1, 3, 5))
            add_outline(self.buf, centres[k], heading, rgba=(*rgba[:3], 1.0))
            add_grid(self.buf, coarse, centres[k], heading, self.coarse, rgba=rgba)

    def path(self, stages: list[dict]) -> None:
        """The walks' paths (each from ``start_xy``, where its stage started) and every stage's goals."""
        nav = self.scene.walkable(0.25)
        for st in stages:
            pg, hg = st.get("pelvis_goal"), st.get("hand_goal")
            if pg is not None:
                self._sphere((pg[0], pg[1], 0.05), 0.06, (0.1, 0.9, 0.9, 0.9))
            if hg is not None:
                self._sphere(hg, 0.04, (0.9, 0.1, 0.9, 0.9))
            if st.get("kind") == "locomotion" and pg is not None and st.get("start_xy") is not None:
                key = (tuple(np.round(st["start_xy"], 3)), tuple(np.round(pg, 3)))
                if key not in self._paths:
                    try:
                        self._paths[key] = nav.shortest_path(np.asarray(st["start_xy"]), np.asarray(pg), snap=0.6)
                    except Exception:  # noqa: BLE001 - no path: nothing to draw (the stage says why)
                        self._paths[key] = np.zeros((0, 2))
                p = self._paths[key]
                for a, b in zip(p[:-1], p[1:]):
                    self._line((a[0], a[1], 0.03), (b[0], b[1], 0.03), (1.0, 1.0, 1.0, 0.9), 0.02)

    def anchors(self) -> None:
        for a in self.scene.index.anchors:
            rgba = ANCHOR_RGBA.get(a.kind, (0.6, 0.6, 0.6, 0.9))
            self._sphere(a.pos, 0.04, rgba)
            tip = a.pos + 0.2 * np.array([np.cos(a.facing), np.sin(a.facing), 0.0])
            self._line(a.pos, tip, rgba, 0.01)

    def penetration(self, humanoid_qpos: np.ndarray) -> int:
        """Red spheres on the skin points inside furniture; returns how many points penetrate."""
        if self._surface is None:
            self._surface = sample_surface(self.scene.humanoid, count=2000)
        sdf, _ = skin_distances(self._surface, self.scene.humanoid, humanoid_qpos[None], self.grid,
                                self.scene.index.bounds)
        inside = np.flatnonzero(sdf[0] < 0)
        if not len(inside):
            return 0
        pts = world_points(self._surface, self.scene.humanoid, humanoid_qpos[None])[0]
        for i in inside[np.argsort(sdf[0, inside])][:MAX_POINTS]:
            self._sphere(pts[i], 0.012, (1.0, 0.05, 0.05, 1.0))
        return len(inside)

    def contacts(self, data: mujoco.MjData) -> int:
        """Yellow spheres at the humanoid's MuJoCo contacts in ``data`` (posed and forwarded by the
        caller); returns their count."""
        m, d = self.scene.model, data
        n = 0
        for c in d.contact[: d.ncon]:
            b1, b2 = m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]
            if (b1 in self._humanoid_bodies) != (b2 in self._humanoid_bodies):
                self._sphere(c.pos, 0.02, (1.0, 0.9, 0.0, 1.0))
                n += 1
        return n

    # -- all ------------------------------------------------------------------------------------
    def build(self, layers: set[str], data: mujoco.MjData, joints: np.ndarray, stage: dict | None,
              stages: list[dict], goal: np.ndarray | None) -> tuple[list[mujoco.MjvGeom], dict]:
        """Geoms of the ``layers`` switched on for one frame (``data``: the scene posed there and
        forwarded, as the viewer draws it; generated ``joints`` (28, 3); its ``stage`` record) and
        counts for the panel."""
        self.buf.ngeom = 0
        counts: dict[str, int] = {}
        if "goal" in layers and goal is not None:
            self.goal(goal)
        if "anchors" in layers:
            self.anchors()
        if "path" in layers:
            self.path(stages)
        if "contacts" in layers:
            counts["contacts"] = self.contacts(data)
        if "penetration" in layers:
            counts["penetrating points"] = self.penetration(data.qpos[self.scene.qpos_index])
        if "voxels" in layers:
            self.voxels(joints, stage)
        return [copy.deepcopy(self.buf.geoms[i]) for i in range(self.buf.ngeom)], counts
