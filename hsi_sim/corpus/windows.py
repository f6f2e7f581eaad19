"""Training windows of a corpus: canonical motion, dual voxels, text, progress, goals and labels.

A window is W = 16 frames at the model's 10 fps, i.e. every 3rd frame of the 30 fps corpus:
source frames ``start + 3 k`` for k = 0..15 (46 source frames). The first 2 are history, the
other 14 are generated; ``g = start + 6`` is the window's first generated frame.

Boundaries (:func:`window_index`): a window belongs to the segment active at its first
generated frame ``g`` (``seg.start <= g < seg.end``), as in a rollout, where a window is made
under the stage that is current when it begins. So its history may lie in the previous segment
(the stage transitions the model must learn) and its generated frames may run past the
segment's end into the next one (the windows in which a stage finishes, the scheduler's positive
labels). Every frame of the window lies in the sequence; starts step by ``WindowSpec.stride``
source frames.

Labels and conditions of a window in segment ``seg``:
- ``progress`` = g - seg.start (30 fps frames): the LINGO progress indicator, the frame number
  of the first generated frame counted from the start of the stage (advances 14 x 3 = 42 per
  window at inference).
- ``stage_end`` = 1 when the generated frames reach ``seg.end_range`` (``end_range <= start +
  45``), else 0. ``end_range`` is the frame from which the stage may be considered finished, so
  a window that begins after it is positive too (the release's rule ``end_range <= end_idx``):
  the labels of a stage are 0 ... 0 1 ... 1, never 1 then 0.
- goals in the canonical frame: ``hand_goal`` (3,) = the segment's index-finger target
  (``WindowSpec.locomotion_goal`` "path": a locomotion window's pelvis goal is the rollout's
  steering point instead, ``navigation.steering_point`` on the path from the first frame's pelvis
  to the segment's goal, so training and rollout see the same thing);
  ``pelvis_goal`` (2,) = the segment's pelvis goal, for locomotion the direction towards it of
  length min(distance, 0.8 m) from the first frame's pelvis (DESIGN.md); both zero, with their
  flags False, when the segment has none and always for ``hand_held`` stages;
  ``facing_goal`` (2,) = (cos ψ, sin ψ) of the facing the stage ends in (``FACING_GOALS``: sit
  down — the heading of the seated key frame; lie down — the yaw of its pelvis→head axis; a turn on
  the spot — the heading of its last frame), ψ in the window's frame, with ``has_facing_goal``;
  zeros / False for every other stage (the rollout gives the anchor's facing, which the corpus's
  seated and lying key frames follow, and for turns the way ahead's direction).
- ``voxels``: the dual grid (``conditions.voxels``) at the first frame's pelvis and heading, the
  sequence's dynamic objects at their poses of the window's first frame; the predictive grid
  goes to the pelvis goal, else the hand goal's (x, y) (the object), else copies the current
  grid (hand-held stages always copy). Computed also where ``need_scene`` is False: the model
  decides what to do with the flag.

Normalization: ``(motion - mean) / std`` per joint coordinate, the statistics (28, 3) pooled
over all frames of all windows of the index and their mirror images, so they are
mirror-symmetric and mirroring commutes with normalization (:func:`mirror_item` works on
normalized items).

Mirroring: the reflection y -> -y of the canonical frame with left and right joints swapped
(``skeleton.MIRROR``), goals' y negated (the facing's sine too), the voxel grids' y axis flipped
(cell j <-> 31 - j, the cell centres are symmetric about the grid's x axis) and the words left / right of the text
swapped. It maps the canonical window of a sequence to the canonical window of the sequence
mirrored in its world (the mirrored heading is -heading, 0 for the first frame again), so a
mirrored item is an item of a mirrored world.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import torch
from torch.utils.data import Dataset

from hsi_sim import skeleton as sk
from hsi_sim.conditions.voxels import (LOCOMOTION_LOOKAHEAD, DynamicStamp, LocalGridSpec, LocalVoxelizer, as_channels)
from hsi_sim.corpus.format import FPS, Corpus, Segment
from hsi_sim.scene.loader import load_scene
from hsi_sim.scene.occupancy import OccupancyGrid
from hsi_sim.vocabulary.stages import FACING_GOALS, HAND_HELD, LOCOMOTION, STAGES

STATS_FILE = "stats.json"
STATS_VERSION = 1
STD_FLOOR = 1e-3
_MIRROR = np.asarray(sk.MIRROR)
_FLIP_Y = np.array([1.0, -1.0, 1.0])


@dataclass(frozen=True)
class WindowSpec:
    """Window geometry: ``frames`` (W) at ``fps`` taken every ``step`` frames of the ``source_fps``
    corpus, the first ``history`` of them given; index starts every ``stride`` source frames."""

    fps: float = 10.0
    source_fps: float = 30.0
    frames: int = 16
    history: int = 2
    stride: int = 1
    grid: LocalGridSpec = LocalGridSpec()
    locomotion_goal: str = "stage"  # "stage": the segment's goal; "path": a sub-goal on the walkable map's path

    def __post_init__(self) -> None:
        ratio = self.source_fps / self.fps
        if ratio < 1 or abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(f"source_fps / fps must be a whole number, got {self.source_fps} / {self.fps}")
        if not 0 < self.history < self.frames:
            raise ValueError(f"need 0 < history < frames, got history {self.history}, frames {self.frames}")
        if self.stride < 1:
            raise ValueError(f"stride must be >= 1, got {self.stride}")
        if self.locomotion_goal not in ("stage", "path"):
            raise ValueError(f"locomotion_goal must be stage or path, got {self.locomotion_goal!r}")

    @property
    def step(self) -> int:
        """Source frames per model frame (3)."""
        return int(round(self.source_fps / self.fps))

    @property
    def span(self) -> int:
        """Source frames from a window's first to its last frame, inclusive: (W - 1) * step + 1 (46)."""
        return (self.frames - 1) * self.step + 1

    @property
    def first_generated(self) -> int:
        """Offset (source frames) of the first generated frame from the window's start: history * step (6)."""
        return self.history * self.step

    def motion_key(self) -> dict:
        """The fields the motion statistics depend on (stored with them)."""
        return {"fps": self.fps, "source_fps": self.source_fps, "frames": self.frames, "stride": self.stride}


def window_index(corpus: Corpus, spec: WindowSpec = WindowSpec()) -> np.ndarray:
    """All windows as int64 rows (sequence, start frame at source fps, segment), segment by segment.

    A window of segment ``seg`` has its first generated frame g = start + history * step in
    ``seg.start <= g < seg.end`` (g on the segment's ``stride`` grid) and all its frames
    ``start .. start + span - 1`` inside the sequence."""
    if spec.source_fps != FPS:
        raise ValueError(f"corpora are {FPS:g} fps, the window spec reads {spec.source_fps:g} fps")
    rows = []
    for k, seg in enumerate(corpus.segments):
        n = corpus.sequences[seg.sequence].frames
        g = np.arange(seg.start, seg.end, spec.stride)
        start = g - spec.first_generated
        start = start[(start >= 0) & (start + spec.span <= n)]
        rows.append(np.stack([np.full_like(start, seg.sequence), start, np.full_like(start, k)], axis=1))
    return np.concatenate(rows).astype(np.int64) if rows else np.zeros((0, 3), np.int64)


def facing_yaw(pose: np.ndarray, axis: str) -> float:
    """World yaw (rad) of a pose (28, 3): its heading (``axis`` "heading") or its pelvis→head axis ("body")."""
    if axis == "heading":
        return float(sk.heading(pose))
    d = pose[sk.INDEX["head"], :2] - pose[sk.PELVIS, :2]
    return float(np.arctan2(d[1], d[0]))


def facing_goal(corpus: Corpus, seg: Segment, yaw: float) -> np.ndarray | None:
    """(cos ψ, sin ψ) of the facing ``seg`` ends in (module docstring), ψ relative to ``yaw``; None
    for stages without one (or without a key frame)."""
    axis = FACING_GOALS.get(seg.motion_type)
    if axis is None or seg.key_frame is None:
        return None
    psi = facing_yaw(np.asarray(corpus.sequences[seg.sequence].joints[seg.key_frame], np.float64), axis) - yaw
    return np.array([np.cos(psi), np.sin(psi)])


def facing_goals(corpus: Corpus, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(facing goals (N, 2) float32, has them (N,) bool) of the windows ``index`` (:func:`window_index` rows)."""
    out, has = np.zeros((len(index), 2), np.float32), np.zeros(len(index), bool)
    for i, (s, start, k) in enumerate(index):
        seg = corpus.segments[int(k)]
        if seg.motion_type not in FACING_GOALS:
            continue
        f = facing_goal(corpus, seg, float(sk.heading(corpus.sequences[int(s)].joints[int(start)])))
        if f is not None:
            out[i], has[i] = f, True
    return out, has


def contact_frames(corpus: Corpus, index: np.ndarray, spec: WindowSpec) -> tuple[np.ndarray, np.ndarray]:
    """(contact frame (N,) int64: the window frame (0..W-1, a generated one) nearest the segment's hand
    contact (grasp, touch or release: ``Segment.left_hand`` / ``right_hand``), -1 where the contact is
    not among the window's generated frames; the hand (N,) int64, 0 left, 1 right) of the windows
    ``index`` (:func:`window_index` rows)."""
    frame, hand = np.full(len(index), -1, np.int64), np.zeros(len(index), np.int64)
    for i, (s, start, k) in enumerate(index):
        seg = corpus.segments[int(k)]
        f, h = (seg.left_hand, 0) if seg.left_hand is not None else (seg.right_hand, 1)
        if f is None:
            continue
        j = int(round((f - int(start)) / spec.step))
        if spec.history <= j < spec.frames:
            frame[i], hand[i] = j, h
    return frame, hand


def canonical_window(joints: np.ndarray, start: int,
                     spec: WindowSpec = WindowSpec()) -> tuple[np.ndarray, np.ndarray, float]:
    """Window ``joints[start + step * k]``, k < W, of a (N, 28, 3) sequence in its canonical frame.

    Returns (motion (W, 28, 3) float64 m, origin (3,) = first-frame pelvis on the floor, heading rad)."""
    frames = joints[start: start + spec.span: spec.step]
    motion, origin, yaw = sk.canonicalize(frames)
    return motion, origin, float(yaw)


def _mirror_joints(motion: np.ndarray) -> np.ndarray:
    """Reflection y -> -y with left/right joints swapped, (..., 28, 3)."""
    return motion[..., _MIRROR, :] * _FLIP_Y


# -- normalization statistics -------------------------------------------------------------------
def compute_stats(corpus: Corpus, spec: WindowSpec = WindowSpec(), chunk: int = 2048) -> dict:
    """Per-coordinate mean and std (28, 3), metres, of the canonical motion of every frame of every
    window of :func:`window_index` and of its mirror image; std floored at 1e-3 m.

    Moments are accumulated in float64: mean = E[x], std = sqrt(E[x^2] - mean^2)."""
    index = window_index(corpus, spec)
    total, total_sq, count = np.zeros((sk.NUM_JOINTS, 3)), np.zeros((sk.NUM_JOINTS, 3)), 0
    offsets = np.arange(spec.frames) * spec.step
    for s, seq in enumerate(corpus.sequences):
        starts = index[index[:, 0] == s, 1]
        joints = seq.joints.astype(np.float64)
        for lo in range(0, len(starts), chunk):
            windows = joints[starts[lo: lo + chunk, None] + offsets]  # (n, W, 28, 3)
            motion, _, _ = sk.canonicalize(windows)
            total += motion.sum(axis=(0, 1))
            total_sq += (motion ** 2).sum(axis=(0, 1))
            count += motion.shape[0] * motion.shape[1]
    if count == 0:
        raise ValueError("the corpus has no window: no segment has W frames around it inside its sequence")
    mean, second = total / count, total_sq / count
    mean = 0.5 * (mean + _mirror_joints(mean))  # the statistics of windows and their mirror images
    second = 0.5 * (second + second[_MIRROR])
    std = np.maximum(np.sqrt(np.maximum(second - mean ** 2, 0.0)), STD_FLOOR)
    return {"version": STATS_VERSION, "spec": spec.motion_key(), "windows": int(len(index)), "mean": mean, "std": std}


def save_stats(folder: str | os.PathLike, stats: dict) -> Path:
    """Write ``stats`` to ``folder/stats.json`` atomically (temporary file, then rename)."""
    folder = Path(folder)
    out = {**stats, "mean": np.asarray(stats["mean"]).tolist(), "std": np.asarray(stats["std"]).tolist()}
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".stats.", suffix=".partial.json")
    with os.fdopen(fd, "w") as f:
        json.dump(out, f)
    path = folder / STATS_FILE
    os.replace(tmp, path)
    return path


def load_stats(folder: str | os.PathLike) -> dict | None:
    """The statistics in ``folder/stats.json`` (mean, std as float64 (28, 3)), or None when absent."""
    path = Path(folder) / STATS_FILE
    if not path.is_file():
        return None
    stats = json.loads(path.read_text())
    stats["mean"], stats["std"] = np.asarray(stats["mean"], np.float64), np.asarray(stats["std"], np.float64)
    return stats


def normalize(motion: torch.Tensor, stats: dict) -> torch.Tensor:
    """(motion - mean) / std for motion (..., 28, 3) in metres."""
    mean, std = (torch.as_tensor(stats[k], dtype=motion.dtype, device=motion.device) for k in ("mean", "std"))
    return (motion - mean) / std


def denormalize(motion: torch.Tensor, stats: dict) -> torch.Tensor:
    """Inverse of :func:`normalize`: motion * std + mean, metres."""
    mean, std = (torch.as_tensor(stats[k], dtype=motion.dtype, device=motion.device) for k in ("mean", "std"))
    return motion * std + mean


# -- mirroring ----------------------------------------------------------------------------------
_SIDES = re.compile(r"\b(left|right)\b", re.IGNORECASE)


def swap_sides(text: str) -> str:
    """The words left and right exchanged (case kept for lower, Capitalized and UPPER)."""
    def repl(m: re.Match) -> str:
        w = m.group(0)
        other = "right" if w.lower() == "left" else "left"
        return other.upper() if w.isupper() else other.capitalize() if w[0].isupper() else other
    return _SIDES.sub(repl, text)


def mirror_item(item: dict) -> dict:
    """The mirror image of an item or a collated batch (see the module docstring); an involution.

    Valid on normalized motion because the statistics are mirror-symmetric."""
    out = dict(item)
    motion = item["motion"]
    flip = torch.tensor([1.0, -1.0, 1.0], dtype=motion.dtype, device=motion.device)
    out["motion"] = motion[..., list(sk.MIRROR), :] * flip
    out["voxels"] = item["voxels"].flip(-1)
    for key in ("hand_goal", "pelvis_goal", "facing_goal"):
        if key not in item:
            continue
        goal = item[key].clone()
        goal[..., 1] = -goal[..., 1]
        out[key] = goal
    text = item["text"]
    out["text"] = swap_sides(text) if isinstance(text, str) else [swap_sides(t) for t in text]
    out["mirrored"] = ~item["mirrored"]
    return out


# -- the dataset --------------------------------------------------------------------------------
class _SceneVoxels:
    """A scene's voxelizer with one MjData for stamping dynamic objects (one per worker process)."""

    def __init__(self, scene: str, grid_spec: LocalGridSpec, grid: OccupancyGrid | None) -> None:
        self._nav = None
        if grid is not None:  # a bare occupancy grid (e.g. a LINGO release scene): no dynamic objects
            self.model, self.data, self.qpos0 = None, None, None
            self.grid = grid
            self.voxelizer = LocalVoxelizer(grid, grid_spec)
            return
        s = load_scene(scene)
        self.model, self.data = s.model, s.make_data()
        self.qpos0 = self.data.qpos.copy()
        self.grid = s.grid()
        self.voxelizer = LocalVoxelizer(self.grid, grid_spec, dynamic=DynamicStamp(s.model))

    def steer(self, pelvis_xy: np.ndarray, goal_xy: np.ndarray) -> np.ndarray:
        """The rollout's locomotion goal on this scene's walkable map (``navigation.steering_point``);
        the goal itself when there is no path."""
        from hsi_sim.errors import UserError
        from hsi_sim.scene.navigation import WalkableMap, steering_point
        if self._nav is None:
            self._nav = WalkableMap.from_grid(self.grid, clearance=0.25)
        try:
            path = self._nav.shortest_path(pelvis_xy, goal_xy, snap=0.6)
        except UserError:
            return np.asarray(goal_xy, np.float64)
        return steering_point(self._nav, pelvis_xy, path, 1.5, LOCOMOTION_LOOKAHEAD)

    def object_qpos(self, names: list[str]) -> np.ndarray:
        """qpos addresses (K,) of the free joints of the named bodies."""
        adr = []
        for name in names:
            try:
                body = self.model.body(name)
            except KeyError:
                raise ValueError(f"the corpus moves object {name!r}, which its scene does not have") from None
            j = body.jntadr[0]
            if body.jntnum[0] != 1 or self.model.jnt_type[j] != mujoco.mjtJoint.mjJNT_FREE:
                raise ValueError(f"object {name!r} of the corpus is not a free body in its scene")
            adr.append(int(self.model.jnt_qposadr[j]))
        return np.asarray(adr, dtype=np.int64)

    def dual(self, pelvis_xy: np.ndarray, heading: float, stage: str, goal_xy: np.ndarray | None,
             adr: np.ndarray, poses: np.ndarray) -> np.ndarray:
        """Dual grid (2, n, n, n) with the free joints at qpos ``adr`` (K,) set to ``poses`` (K, 7)."""
        if self.data is None:
            return self.voxelizer.dual(pelvis_xy, heading, stage, goal_xy)
        self.data.qpos[:] = self.qpos0
        for a, pose in zip(adr, poses):
            self.data.qpos[a: a + 7] = pose
        mujoco.mj_kinematics(self.model, self.data)
        return self.voxelizer.dual(pelvis_xy, heading, stage, goal_xy, self.data)


def _goals(seg: Segment, origin: np.ndarray, yaw: float,
           pelvis_goal: np.ndarray | None = None) -> tuple[np.ndarray, bool, np.ndarray, bool]:
    """(hand goal (3,), has it, pelvis goal (2,), has it) in the canonical frame, metres;
    ``pelvis_goal`` (x, y) replaces the segment's (a locomotion sub-goal)."""
    hand, pelvis = np.zeros(3), np.zeros(2)
    if seg.stage == HAND_HELD:
        return hand, False, pelvis, False
    if seg.hand_goal is not None:
        hand = sk.to_frame(np.asarray(seg.hand_goal, np.float64)[None, None], origin, yaw)[0, 0]
    if seg.pelvis_goal is not None:
        target = seg.pelvis_goal if pelvis_goal is None else pelvis_goal
        pelvis = sk.to_frame(np.r_[target, 0.0][None, None], origin, yaw)[0, 0, :2]
        dist = float(np.linalg.norm(pelvis))
        if seg.stage == LOCOMOTION and dist > LOCOMOTION_LOOKAHEAD:
            pelvis = pelvis * (LOCOMOTION_LOOKAHEAD / dist)
    return hand, seg.hand_goal is not None, pelvis, seg.pelvis_goal is not None


class CorpusWindows(Dataset):
    """Item i of :func:`window_index` as a dict of tensors (module docstring for the meanings):

    ``motion`` (W, 28, 3) float32 canonical joints (normalized when ``normalize``), ``history_mask``
    (W,) bool, ``voxels`` (64, 32, 32) float32, ``text`` str, ``progress`` int64, ``stage`` int64
    (index into ``format.STAGES``), ``hand_goal`` (3,) / ``pelvis_goal`` (2,) float32 with
    ``has_hand_goal`` / ``has_pelvis_goal`` bool, ``facing_goal`` (2,) with ``has_facing_goal``, ``stage_end`` float32, ``need_scene`` bool,
    ``mirrored`` bool.

    ``corpus``: a Corpus or its folder; with a folder the statistics are read from its
    ``stats.json``, computed and saved there when missing or made for another window spec or
    corpus. ``stats`` overrides them. ``mirror``: each item mirrored with probability 1/2. The text
    choice and the mirror coin are drawn from a generator seeded by (seed, epoch, i), so items are
    reproducible; call :meth:`set_epoch` before each epoch for fresh draws (DataLoader workers
    see it when they are not persistent). ``grids``: occupancy grids for scene names that are not
    loadable scenes (``lingo.load_lingo``'s); their sequences get no dynamic objects.
    Scenes are loaded on first use in each process and kept."""

    def __init__(self, corpus: Corpus | str | os.PathLike, spec: WindowSpec = WindowSpec(), normalize: bool = True,
                 mirror: bool = False, seed: int = 0, stats: dict | None = None,
                 grids: Mapping[str, OccupancyGrid] | None = None) -> None:
        folder = None
        if not isinstance(corpus, Corpus):
            folder, corpus = Path(corpus), Corpus.load(corpus)
        self.corpus, self.spec, self.normalize, self.mirror, self.seed = corpus, spec, normalize, mirror, seed
        self.index = window_index(corpus, spec)
        self.grids = dict(grids or {})
        self.epoch = 0
        if stats is None and normalize:
            stats = load_stats(folder) if folder is not None else None
            if stats is None or stats.get("spec") != spec.motion_key() or stats.get("windows") != len(self.index):
                stats = compute_stats(corpus, spec)
                if folder is not None:
                    save_stats(folder, stats)
        self.stats = stats
        self._scenes: dict[str, _SceneVoxels] = {}
        self._object_qpos: dict[int, np.ndarray] = {}

    def __len__(self) -> int:
        return len(self.index)

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)  # MjModel / MjData stay in the process that made them
        state["_scenes"], state["_object_qpos"] = {}, {}
        return state

    def _scene(self, s: int) -> tuple[_SceneVoxels, np.ndarray]:
        """The scene of sequence ``s`` and the qpos addresses of its objects (none for bare grids)."""
        seq = self.corpus.sequences[s]
        if seq.scene not in self._scenes:
            self._scenes[seq.scene] = _SceneVoxels(seq.scene, self.spec.grid, self.grids.get(seq.scene))
        vox = self._scenes[seq.scene]
        if s not in self._object_qpos:
            self._object_qpos[s] = vox.object_qpos(seq.object_names) if vox.data is not None else np.zeros(0, np.int64)
        return vox, self._object_qpos[s]

    def __getitem__(self, i: int) -> dict:
        s, start, k = (int(v) for v in self.index[i])
        seq, seg = self.corpus.sequences[s], self.corpus.segments[k]
        rng = np.random.default_rng([self.seed, self.epoch, int(i)])
        text = seg.texts[int(rng.integers(len(seg.texts)))]
        flip = bool(rng.random() < 0.5) and self.mirror

        motion, origin, yaw = canonical_window(seq.joints, start, self.spec)
        vox, adr = self._scene(s)
        steer = None
        if self.spec.locomotion_goal == "path" and seg.stage == LOCOMOTION and seg.pelvis_goal is not None:
            steer = vox.steer(origin[:2], np.asarray(seg.pelvis_goal, np.float64))
        hand, has_hand, pelvis, has_pelvis = _goals(seg, origin, yaw, steer)
        goal_xy = (steer if steer is not None else np.asarray(seg.pelvis_goal) if seg.pelvis_goal is not None
                   else np.asarray(seg.hand_goal)[:2] if seg.hand_goal is not None else None)
        poses = seq.object_pose[start] if seq.object_names else np.zeros((0, 7))
        voxels = as_channels(vox.dual(origin[:2], yaw, seg.stage, goal_xy, adr, poses))
        facing = facing_goal(self.corpus, seg, yaw)
        has_facing = facing is not None
        facing = np.zeros(2) if facing is None else facing
        if flip:
            motion, voxels, text = _mirror_joints(motion), voxels[..., ::-1], swap_sides(text)
            hand, pelvis, facing = hand * _FLIP_Y, pelvis * _FLIP_Y[:2], facing * _FLIP_Y[:2]
        motion_t = torch.from_numpy(motion.astype(np.float32))
        if self.normalize:
            motion_t = normalize(motion_t, self.stats)
        history = torch.zeros(self.spec.frames, dtype=torch.bool)
        history[: self.spec.history] = True
        return {
            "motion": motion_t,
            "history_mask": history,
            "voxels": torch.from_numpy(np.ascontiguousarray(voxels, dtype=np.float32)),
            "text": text,
            "progress": torch.tensor(start + self.spec.first_generated - seg.start, dtype=torch.int64),
            "stage": torch.tensor(STAGES.index(seg.stage), dtype=torch.int64),
            "hand_goal": torch.from_numpy(hand.astype(np.float32)),
            "has_hand_goal": torch.tensor(has_hand),
            "pelvis_goal": torch.from_numpy(pelvis.astype(np.float32)),
            "has_pelvis_goal": torch.tensor(has_pelvis),
            "facing_goal": torch.from_numpy(facing.astype(np.float32)),
            "has_facing_goal": torch.tensor(has_facing),
            "stage_end": torch.tensor(float(seg.end_range <= start + self.spec.span - 1), dtype=torch.float32),
            "need_scene": torch.tensor(bool(seg.need_scene)),
            "mirrored": torch.tensor(flip),
        }
