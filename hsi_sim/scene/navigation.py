"""Where the character can walk: a 2-D walkable map, shortest paths and locomotion sub-goals.

Walkable map: a floor cell (``cell`` metres, 4 cm by default) is blocked when any static voxel
of its column between ``z_range`` (3 cm .. 1.9 m: things a walking body would touch; a rug
below 3 cm is not) is occupied, or when it lies outside the room grid. It is walkable when the
distance from its centre to the nearest blocked cell is at least ``clearance`` (0.25 m, about
half the shoulder width), so the map is the set of feasible pelvis positions.

Paths: Dijkstra over the 8-connected walkable cells (``scipy.sparse.csgraph``; edge length =
centre distance), then shortened by keeping only the points where the straight line to the
next kept point stops being walkable (string pulling). Sub-goals (the paper's locomotion
goal): the farthest point of the path within ``lookahead`` metres whose straight segment from
the character (from the walkable cell nearest it, within ``SNAP_M``, when a cut corner has taken
it inside the clearance band) is walkable.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage, sparse
from scipy.sparse import csgraph

from hsi_sim.errors import UserError
from hsi_sim.scene.occupancy import OccupancyGrid

SNAP_M = 0.3  # m: a position off the map tests its way ahead from the walkable cell this near it
OFF_MAP_LOOKAHEAD_M = 0.3  # m: ... and its sub-goal is at most this far: back onto the map at a slant


@dataclass
class WalkableMap:
    walkable: np.ndarray  # (nx, ny) bool
    origin: np.ndarray  # (2,) corner of cell (0, 0), m
    cell: float
    clearance: float

    @classmethod
    def from_grid(cls, grid: OccupancyGrid, clearance: float = 0.25, cell: float = 0.04,
                  z_range: tuple[float, float] = (0.03, 1.9)) -> "WalkableMap":
        zs = grid.centres(2)
        band = (zs >= z_range[0]) & (zs <= z_range[1])
        blocked_fine = grid.occupied[:, :, band].any(axis=2)
        f = max(1, int(round(cell / grid.voxel)))
        nx, ny = (np.array(blocked_fine.shape) + f - 1) // f
        padded = np.ones((nx * f, ny * f), dtype=bool)  # cells past the grid edge are blocked
        padded[: blocked_fine.shape[0], : blocked_fine.shape[1]] = blocked_fine
        blocked = padded.reshape(nx, f, ny, f).any(axis=(1, 3))
        border = np.pad(~blocked, 1, constant_values=False)  # the room's edge is blocked too
        dist = ndimage.distance_transform_edt(border)[1:-1, 1:-1] * (grid.voxel * f)
        return cls(dist - 0.5 * grid.voxel * f >= clearance, grid.origin[:2].copy(), grid.voxel * f, clearance)

    # -- cells <-> metres ------------------------------------------------------------------------
    def to_cell(self, xy: np.ndarray) -> np.ndarray:
        return np.floor((np.asarray(xy, dtype=np.float64) - self.origin) / self.cell).astype(np.int64)

    def to_xy(self, ij: np.ndarray) -> np.ndarray:
        return self.origin + (np.asarray(ij) + 0.5) * self.cell

    def is_walkable(self, xy: np.ndarray) -> np.ndarray:
        ij = np.atleast_2d(self.to_cell(xy))
        ok = np.all((ij >= 0) & (ij < np.array(self.walkable.shape)), axis=1)
        out = np.zeros(len(ij), dtype=bool)
        out[ok] = self.walkable[ij[ok, 0], ij[ok, 1]]
        return out if np.ndim(xy) > 1 else bool(out[0])

    def line_walkable(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether the straight segment a -> b (m) stays on walkable cells (sampled every cell/2)."""
        return bool(self.lines_walkable(a, np.asarray(b, dtype=np.float64)[None, :2])[0])

    def lines_walkable(self, a: np.ndarray, bs: np.ndarray) -> np.ndarray:
        """(M,) whether each straight segment a -> bs[i] (m; bs (M, 2)) stays on walkable cells: each
        sampled at n_i = max(2, ⌈|b_i − a| / (cell/2)⌉ + 1) evenly spaced points, ends included, all
        segments in one lookup."""
        a = np.asarray(a, dtype=np.float64)[:2]
        bs = np.asarray(bs, dtype=np.float64).reshape(-1, 2)
        n = np.maximum(2, np.ceil(np.linalg.norm(bs - a, axis=1) / (0.5 * self.cell)).astype(np.int64) + 1)
        j = np.arange(int(n.max(initial=2)))[None, :]
        t = np.minimum(j, n[:, None] - 1) / (n[:, None] - 1)  # past a segment's n_i samples: its end again
        pts = a + t[..., None] * (bs - a)[:, None, :]
        return self.is_walkable(pts.reshape(-1, 2)).reshape(t.shape).all(axis=1)

    def nearest_walkable(self, xy: np.ndarray, radius: float) -> np.ndarray | None:
        """The walkable cell centre nearest to ``xy`` within ``radius`` m, else None."""
        c = self.to_cell(xy)
        r = int(np.ceil(radius / self.cell)) + 1
        lo = np.maximum(c - r, 0)
        hi = np.minimum(c + r + 1, np.array(self.walkable.shape))
        if np.any(lo >= hi):
            return None
        sub = self.walkable[lo[0]: hi[0], lo[1]: hi[1]]
        ij = np.argwhere(sub) + lo
        if len(ij) == 0:
            return None
        pts = self.to_xy(ij)
        d = np.linalg.norm(pts - np.asarray(xy)[:2], axis=1)
        k = int(np.argmin(d))
        return pts[k] if d[k] <= radius else None

    # -- paths -----------------------------------------------------------------------------------
    def _graph(self) -> sparse.csr_matrix:
        if getattr(self, "_csr", None) is None:
            nx, ny = self.walkable.shape
            ids = np.arange(nx * ny).reshape(nx, ny)
            rows, cols, lens = [], [], []
            for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
                a = self.walkable[max(0, -di): nx - max(0, di), max(0, -dj): ny - max(0, dj)]
                b = self.walkable[max(0, di): nx - max(0, -di) or None, max(0, dj): ny - max(0, -dj) or None]
                both = a & b
                ia = ids[max(0, -di): nx - max(0, di), max(0, -dj): ny - max(0, dj)][both]
                ib = ids[max(0, di): nx - max(0, -di) or None, max(0, dj): ny - max(0, -dj) or None][both]
                rows += [ia, ib]
                cols += [ib, ia]
                lens += [np.full(2 * len(ia), np.hypot(di, dj) * self.cell)]
            self._csr = sparse.csr_matrix((np.concatenate(lens), (np.concatenate(rows), np.concatenate(cols))),
                                          shape=(nx * ny, nx * ny))
        return self._csr

    def _checked_cell(self, xy: np.ndarray, what: str, snap: float) -> np.ndarray:
        xy = np.asarray(xy, dtype=np.float64)[:2]
        if self.is_walkable(xy):
            return self.to_cell(xy)
        near = self.nearest_walkable(xy, snap) if snap > 0 else None
        if near is None:
            raise UserError(f"{what} ({xy[0]:.2f}, {xy[1]:.2f}) is inside furniture, off the floor or closer than "
                            f"{self.clearance:.2f} m to an obstacle; choose a free spot")
        return self.to_cell(near)

    def walking_distance(self, start: np.ndarray, snap: float = 0.0) -> np.ndarray:
        """Length (m) of the shortest 8-connected walk from ``start`` (snapped up to ``snap`` m onto the
        map) to every cell, (nx, ny); inf where furniture closes the way or the cell is blocked."""
        s = self._checked_cell(start, "start", snap)
        dist = csgraph.dijkstra(self._graph(), directed=False, indices=s[0] * self.walkable.shape[1] + s[1])
        return dist.reshape(self.walkable.shape)

    def shortest_path(self, start: np.ndarray, goal: np.ndarray, snap: float = 0.0) -> np.ndarray:
        """Path (K, 2) in metres from ``start`` to ``goal`` (both snapped up to ``snap`` m onto the map),
        shortened to its corners; UserError when either end is blocked or the goal is unreachable."""
        s = self._checked_cell(start, "start", snap)
        g = self._checked_cell(goal, "goal", snap)
        ny = self.walkable.shape[1]
        si, gi = s[0] * ny + s[1], g[0] * ny + g[1]
        dist, pred = csgraph.dijkstra(self._graph(), directed=False, indices=si, return_predecessors=True)
        if not np.isfinite(dist[gi]):
            raise UserError(f"goal ({goal[0]:.2f}, {goal[1]:.2f}) cannot be reached from ({start[0]:.2f}, {start[1]:.2f}): "
                            "furniture closes every way; choose another goal")
        chain = [gi]
        while chain[-1] != si:
            chain.append(pred[chain[-1]])
        cells = np.array([divmod(int(i), ny) for i in chain[::-1]])
        pts = self.to_xy(cells)
        pts[0] = np.asarray(start, dtype=np.float64)[:2] if self.is_walkable(start[:2]) else pts[0]
        pts[-1] = np.asarray(goal, dtype=np.float64)[:2] if self.is_walkable(goal[:2]) else pts[-1]
        return self._string_pull(pts)

    def _string_pull(self, pts: np.ndarray) -> np.ndarray:
        """Keep a point only where the straight line from the last kept one stops being walkable."""
        keep, anchor = [0], 0
        for j in range(2, len(pts)):
            if not self.line_walkable(pts[anchor], pts[j]):
                anchor = j - 1
                keep.append(anchor)
        keep.append(len(pts) - 1)
        return pts[keep]

    def subgoal(self, position: np.ndarray, path: np.ndarray, lookahead: float = 1.5) -> np.ndarray:
        """Farthest point of ``path`` (K, 2) within ``lookahead`` m of ``position`` that can be walked
        to in a straight line; the first path point after ``position`` when none can. Only the part
        of the path after the point nearest ``position`` counts (:func:`remaining_path`): what has
        been walked is behind. A ``position`` inside the clearance band (off the map by a corner cut)
        is tested from the walkable cell nearest it (within ``SNAP_M``; from the position itself no
        line is walkable, and the sub-goal was the path's point beside it, across the way), and looks
        at most ``OFF_MAP_LOOKAHEAD_M`` ahead: the way back onto the map at a slant (pure pursuit)."""
        p = np.asarray(position, dtype=np.float64)[:2]
        dense = _densify(np.vstack([p, remaining_path(p, path)]), 0.5 * self.cell)
        d = np.linalg.norm(dense - p, axis=1)
        best = dense[min(1, len(dense) - 1)]
        if not self.is_walkable(p):
            p_on_map = self.nearest_walkable(p, SNAP_M)
            if p_on_map is None:
                return best
            origin, lookahead = p_on_map, min(lookahead, OFF_MAP_LOOKAHEAD_M)
        else:
            origin = p
        ahead = d[1:] > lookahead
        cand = dense[1:][: int(np.argmax(ahead)) if ahead.any() else len(ahead)]  # up to the first beyond it
        ok = np.flatnonzero(self.lines_walkable(origin, cand)) if len(cand) else []
        return cand[ok[-1]] if len(ok) else best

    def sample_blocked_pairs(self, count: int, rng: np.random.Generator, min_distance: float = 2.0,
                             max_tries: int = 20000) -> list[tuple[np.ndarray, np.ndarray]]:
        """Start/goal pairs (the paper's locomotion protocol): both walkable, connected, at least
        ``min_distance`` apart, with a straight line between them that is NOT walkable."""
        cells = np.argwhere(self.walkable)
        if len(cells) < 2:
            return []
        labels, _ = ndimage.label(self.walkable, structure=np.ones((3, 3)))
        pairs = []
        for _ in range(max_tries):
            a, b = cells[rng.integers(len(cells), size=2)]
            if labels[tuple(a)] != labels[tuple(b)]:
                continue
            pa, pb = self.to_xy(a), self.to_xy(b)
            if np.linalg.norm(pa - pb) < min_distance or self.line_walkable(pa, pb):
                continue
            pairs.append((pa, pb))
            if len(pairs) == count:
                break
        return pairs


def _nearest_on_path(p: np.ndarray, path: np.ndarray) -> tuple[int, float, np.ndarray]:
    """The point of polyline ``path`` (K >= 2, 2) nearest ``p``: (segment k, its parameter t, the point)."""
    a, b = path[:-1], path[1:]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12), 0.0, 1.0)
    foot = a + t[:, None] * ab
    k = int(np.argmin(np.linalg.norm(foot - p, axis=1)))
    return k, float(t[k]), foot[k]


def off_path(position: np.ndarray, path: np.ndarray) -> float:
    """Distance (m) from ``position`` (2,) to the polyline ``path`` (K, 2)."""
    p, path = np.asarray(position, np.float64)[:2], np.asarray(path, np.float64)
    if len(path) < 2:
        return float(np.linalg.norm(path[-1] - p)) if len(path) else 0.0
    return float(np.linalg.norm(_nearest_on_path(p, path)[2] - p))


def remaining_path(position: np.ndarray, path: np.ndarray) -> np.ndarray:
    """``path`` (K, 2) from its point nearest ``position`` (2,) on: that point, then the later vertices."""
    p, path = np.asarray(position, np.float64)[:2], np.asarray(path, np.float64)
    if len(path) < 2:
        return path
    k, _, foot = _nearest_on_path(p, path)
    return np.vstack([foot, path[k + 1:]])


def remaining_length(position: np.ndarray, path: np.ndarray) -> float:
    """Length (m) of ``path`` (K, 2) from the point of it nearest to ``position`` (2,) to its end."""
    p, path = np.asarray(position, np.float64)[:2], np.asarray(path, np.float64)
    if len(path) < 2:
        return float(np.linalg.norm(path[-1] - p)) if len(path) else 0.0
    return float(np.linalg.norm(np.diff(remaining_path(p, path), axis=0), axis=1).sum())


def steering_point(nav: "WalkableMap", position: np.ndarray, path: np.ndarray, lookahead: float = 1.5,
                   cap: float = 0.8) -> np.ndarray:
    """A locomotion goal (2,) that follows ``path`` (K, 2): from ``position`` towards the path's
    sub-goal (:meth:`WalkableMap.subgoal`, ``lookahead`` m), at a distance of min(path length left,
    ``cap``) m — the direction of the path, the length of what is still to walk."""
    p = np.asarray(position, np.float64)[:2]
    sub = nav.subgoal(p, path, lookahead)
    d = sub - p
    n = float(np.linalg.norm(d))
    if n < 1e-6:
        return sub
    return p + d / n * min(remaining_length(p, path), cap)


def _densify(pts: np.ndarray, step: float) -> np.ndarray:
    out = [pts[0]]
    for a, b in zip(pts[:-1], pts[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        out.extend(a + (b - a) * t for t in np.linspace(0.0, 1.0, n + 1)[1:])
    return np.array(out)
