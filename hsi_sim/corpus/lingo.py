"""Reader for the public LINGO release (Jiang et al., SIGGRAPH Asia 2024) into a :class:`Corpus`.

Files read from the release folder (``docs/data-format.md`` has the full mapping):

- ``human_joints_aligned.npy``: (N, 28, 3) float, metres, y up, every sequence concatenated;
  the 28 joints are ours (SMPL-X 0-21, 23, 24, 25, 34, 40, 49) in our order.
- the language motion dict, a pickle: ``language_motion_dict/language_motion_dict__inter_and_loco__16.pkl``
  as in the release (or a file ``language_motion_dict`` / ``language_motion_dict.pkl``). Its
  entries hold absolute frame indices into the joints: ``start_idx`` / ``end_idx`` (end
  exclusive), ``end_range``, ``left_hand_inter_frame`` / ``right_hand_inter_frame`` (-1 or None:
  no contact), ``text``, ``need_pelvis_dir``, ``need_scene``, ``pi``, ``need_pi``, optionally
  ``scene`` / ``scene_name`` and ``ori_sequence_idx`` / ``seq``. Accepted layouts: a dict of
  columns (the release: ``d["start_idx"][i]``), a dict keyed by segment id of per-segment dicts,
  or a list of per-segment dicts.
- ``Scene/<scene>.npy``: boolean occupancy, 2 cm voxels, array axes (x, y, z) of the y-up frame
  over x in [-nx/2, nx/2] * 2 cm, y in [0, ny * 2 cm], z in [-nz/2, nz/2] * 2 cm: the release's
  (300, 100, 400) grids span x -3..3, y 0..2, z -4..4 m (its demo grids, (400, 100, 600),
  x -4..4, z -6..6). Voxel (a, b, c) covers [lo + (a, b, c) * 2 cm, lo + (a + 1, b + 1, c + 1) * 2 cm),
  as the release indexes it with ``floor((p - lo) / voxel)``.
- optional ``start_idx.npy`` / ``end_idx.npy`` (per-sequence frame ranges) and ``scene_name.pkl``
  (one scene name per frame), as in the release.

Coordinates: LINGO is SMPL-X's frame, y up, a character in its canonical pose facing +z with its
left at +x. We map (x, y, z) -> (z, x, y), a proper rotation (a cyclic permutation, det +1), so
that pose faces +x with its left at +y, i.e. heading 0 (``skeleton.heading``), heights keep
y = 0 as the floor (z = 0), and a scene grid is only a transpose: ours[i, j, k] =
lingo[j, k, i] with origin (z_lo, x_lo, 0). (The alternative (x, -z, y) would give that pose
heading -90 degrees and flip a grid axis.)

Interpretation of the dict's fields, from the paper (sections 3.4-3.6) and the released code
that reads it:

- an entry is a stretch of one semantic clip with one text: in the release a 48-frame training
  window (16 frames every 3rd), overlapping many others of the same clip;
- ``end_range``: the frame from which the clip may be considered finished (the scheduler's
  label is ``end_range <= end_idx``); for sitting/lying the release takes the pelvis there as
  the goal; -> ``Segment.end_range``;
- ``pi``: the progress indicator, the entry's first frame counted from the start of its clip
  (the frame number added to the text embedding); ``need_pi``: whether that number is
  meaningful (False for walking, whose windows get a random one in training). It is a frame
  offset, not a key frame, and the segment's own frames give it back (frame - start), so it is
  not stored;
- ``need_pelvis_dir``: the entry has a pelvis goal (walking, sitting/lying down);
- ``need_scene``: whether the scene voxels condition the model for this text -> ``need_scene``
  holds it and it is not stored;
- ``left_hand_inter_frame`` / ``right_hand_inter_frame``: the frame that hand's index finger
  touches the object (grasp or release, marked during capture).

Grouping: sequences come from ``start_idx.npy`` / ``end_idx.npy`` when present, else from an
``ori_sequence_idx`` / ``seq`` field (one sequence per value), else from contiguity: entries
sorted by start frame form one sequence while each starts at or before the end of the previous
ones and has the same scene; a gap or a scene change starts the next. Within a sequence,
consecutive entries with the same texts and the same ``end_range`` whose frames overlap or touch
are one stage (one :class:`Segment`): the union of their frames and of their annotated frames
(end_range, contact frames); for each hand the first contact frame is kept.
"""

from __future__ import annotations

import os
import pickle
import re
from collections.abc import Sequence as SequenceABC
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hsi_sim import skeleton as sk
from hsi_sim.corpus.format import Corpus, Segment, Sequence
from hsi_sim.scene.occupancy import OccupancyGrid

try:
    from numpy._core import multiarray as _multiarray, numeric as _numeric
except ImportError:  # numpy < 2
    from numpy.core import multiarray as _multiarray, numeric as _numeric

VOXEL = 0.02  # m, the release's scene grid resolution
MOTION_DICT = "language_motion_dict__inter_and_loco__16.pkl"


# -- restricted unpickling -------------------------------------------------------------------------
class RefusedGlobal(pickle.UnpicklingError):
    """A pickle named a global outside the allowed numpy reconstruction helpers."""


def _latin1_encode(text: str, encoding: str = "latin1") -> bytes:
    """``_codecs.encode`` as protocol 0-2 pickles use it for bytes (numpy array payloads), latin-1 only."""
    if encoding not in ("latin1", "latin-1") or not isinstance(text, str):
        raise RefusedGlobal(f"refusing _codecs.encode with encoding {encoding!r}")
    return text.encode("latin1")


#: the only globals a LINGO pickle may name: numpy's array / dtype / scalar reconstruction
#: (protocol 5 arrays use _frombuffer, protocols 0-2 encode array bytes with _codecs.encode)
_ALLOWED_GLOBALS = {
    ("numpy.core.multiarray", "_reconstruct"): _multiarray._reconstruct,
    ("numpy._core.multiarray", "_reconstruct"): _multiarray._reconstruct,
    ("numpy.core.multiarray", "scalar"): _multiarray.scalar,
    ("numpy._core.multiarray", "scalar"): _multiarray.scalar,
    ("numpy.core.numeric", "_frombuffer"): _numeric._frombuffer,
    ("numpy._core.numeric", "_frombuffer"): _numeric._frombuffer,
    ("numpy", "ndarray"): np.ndarray,
    ("numpy", "dtype"): np.dtype,
    ("_codecs", "encode"): _latin1_encode,
}


class PlainDataUnpickler(pickle.Unpickler):
    """Unpickler that builds only plain containers, strings, numbers and numpy arrays: any other
    global (a class, a function such as ``os.system``) raises :class:`RefusedGlobal`."""

    def find_class(self, module: str, name: str) -> object:
        try:
            return _ALLOWED_GLOBALS[(module, name)]
        except KeyError:
            raise RefusedGlobal(f"refusing to load global {module}.{name}") from None


def load_plain_pickle(path: str | os.PathLike) -> object:
    """Unpickle the user's own LINGO data file at ``path`` with :class:`PlainDataUnpickler`.

    Unpickling is acceptable only here, for the LINGO release's own files, which exist only as
    pickles; the restricted unpickler refuses everything but plain data, so a tampered file
    raises ValueError instead of running code."""
    path = Path(path)
    try:
        with path.open("rb") as f:
            # Unpickling is acceptable here only: the LINGO release ships these files as pickles
            # and they are the user's own data; the restricted unpickler builds plain data only.
            return PlainDataUnpickler(f).load()
    except RefusedGlobal as e:
        raise ValueError(f"{path}: {e}; a LINGO pickle may hold only dicts, lists, strings, numbers "
                         "and numpy arrays, so do not load this file") from None
    except (pickle.UnpicklingError, EOFError, OSError, ValueError, TypeError, AttributeError, IndexError, KeyError) as e:
        raise ValueError(f"{path} is not a readable pickle ({type(e).__name__}: {e}); "
                         "copy it again from the LINGO release") from None


# -- coordinates and grids -------------------------------------------------------------------------
def lingo_to_zup(points: np.ndarray) -> np.ndarray:
    """LINGO y-up points (..., 3) in metres -> our z-up frame: (x, y, z) -> (z, x, y), i.e.
    p' = R p with R = [[0, 0, 1], [1, 0, 0], [0, 1, 0]] (det +1)."""
    return np.asarray(points)[..., [2, 0, 1]]


def lingo_grid(occupied: np.ndarray, voxel: float = VOXEL) -> OccupancyGrid:
    """A LINGO scene grid ``occupied[a, b, c]`` (x, y up, z axes; x and z centred on 0, y from
    the floor) as an :class:`OccupancyGrid` ``[i, j, k]`` = ``occupied[j, k, i]`` in our frame,
    origin (-nz/2, -nx/2, 0) * ``voxel``. No copy: the result is a view (read-only when the
    input is)."""
    nx, _, nz = occupied.shape
    origin = np.array([-nz * voxel / 2.0, -nx * voxel / 2.0, 0.0])
    return OccupancyGrid(np.asarray(occupied).transpose(2, 0, 1), origin, float(voxel))


def _read_grid(path: Path, voxel: float) -> OccupancyGrid:
    """``Scene/<scene>.npy`` (bool, or 0/1 integers) as an OccupancyGrid, checking its shape."""
    try:
        occ = np.asarray(np.load(path, mmap_mode="r", allow_pickle=False))
    except (OSError, ValueError) as e:
        raise ValueError(f"{path} is not a .npy array ({e}); copy the scene grid again from the LINGO release") from None
    if occ.ndim != 3:
        raise ValueError(f"{path} has shape {occ.shape}; a LINGO scene grid is 3-D (x, y up, z), e.g. (300, 100, 400)")
    if occ.shape[1] > min(occ.shape[0], occ.shape[2]):
        raise ValueError(f"{path} has shape {occ.shape}: axis 1 must be the height (y up, the shortest axis, "
                         "(300, 100, 400) for x -3..3, y 0..2, z -4..4 m); the file is not in the LINGO axis order")
    if occ.dtype != bool:
        if occ.dtype.kind not in "iu" or not np.isin(occ, (0, 1)).all():
            raise ValueError(f"{path} holds {occ.dtype} values other than 0/1; a LINGO scene grid is boolean occupancy")
        occ = occ.astype(bool)
    return lingo_grid(occ, voxel)


# -- stage types -----------------------------------------------------------------------------------
#: keyword phrases per stage, tried in this order (whole words, lower case); the release has no
#: stage field, its own code decides by such keywords
STAGE_KEYWORDS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("scene_interaction", ("sit down", "sit on", "sit", "sitting", "lie down", "lie on", "lie", "lying", "lay down",
                           "stand up", "get up")),
    ("release", ("put down", "put back", "put away", "place", "set down", "release", "drop")),
    ("reach", ("pick up", "grasp", "grab", "reach for", "reach")),
    ("locomotion", ("walk", "run", "jog", "go to", "move to", "turn around", "approach")),
)
_KEYWORD_RES = tuple((stage, tuple((k, re.compile(rf"\b{re.escape(k)}\b")) for k in keys)) for stage, keys in STAGE_KEYWORDS)


def stage_from_text(text: str, need_pelvis_dir: bool = False, contact: bool = False) -> tuple[str, str]:
    """(stage, motion_type) of a LINGO text.

    The first keyword phrase of :data:`STAGE_KEYWORDS` found decides (motion_type: the phrase,
    spaces as underscores); without one, a pelvis goal means locomotion (the release treats every
    pelvis-goal text other than sitting/lying down as locomotion), a hand contact frame means
    reach, anything else is a hand-held / in-place interaction (motion_type: the first word)."""
    lower = text.lower()
    for stage, keys in _KEYWORD_RES:
        for key, pattern in keys:
            if pattern.search(lower):
                return stage, key.replace(" ", "_")
    if need_pelvis_dir:
        return "locomotion", "walk"
    if contact:
        return "reach", "reach"
    words = re.findall(r"[a-z]+", lower)
    return "hand_held", words[0] if words else "interaction"


# -- the motion dict -------------------------------------------------------------------------------
@dataclass
class _Entries:
    """The dict's entries as columns (absolute frames; -1 = none)."""

    start: np.ndarray
    end: np.ndarray
    end_range: np.ndarray
    left: np.ndarray
    right: np.ndarray
    pelvis_dir: np.ndarray
    texts: list[tuple[str, ...]]
    scene: list[str | None]
    seq: np.ndarray | None
    need_scene: np.ndarray  # bool; a missing column means every text uses the scene


def _columns(raw: object, path: Path) -> tuple[dict[str, object], int]:
    """The dict's layouts (dict of columns / dict of records / list of records) as columns."""
    if isinstance(raw, dict) and "start_idx" in raw and not isinstance(raw["start_idx"], dict):
        cols = raw
    elif isinstance(raw, (dict, list, tuple)):
        records = list(raw.values()) if isinstance(raw, dict) else list(raw)
        ids = list(raw.keys()) if isinstance(raw, dict) else list(range(len(records)))
        for rid, r in zip(ids, records):
            if not isinstance(r, dict):
                raise ValueError(f"{path}: segment {rid!r} is a {type(r).__name__}, expected a dict with start_idx, end_idx, text ...")
        keys = {k for r in records for k in r}
        cols = {k: [r.get(k) for r in records] for k in keys}
    else:
        raise ValueError(f"{path} holds a {type(raw).__name__}; expected the LINGO language motion dict "
                         "(a dict of columns, a dict of segments or a list of segments)")
    n = len(cols["start_idx"]) if "start_idx" in cols else 0
    for key in ("start_idx", "end_idx", "text"):
        if key not in cols:
            raise ValueError(f"{path}: the segments lack {key!r}; every LINGO segment needs start_idx, end_idx and text")
        if not isinstance(cols[key], (SequenceABC, np.ndarray)) or len(cols[key]) != n:
            raise ValueError(f"{path}: {key!r} must hold one value per segment ({n}), got {type(cols[key]).__name__}")
    return cols, n


def _int_column(cols: dict[str, object], key: str, n: int, path: Path, required: bool = False) -> np.ndarray:
    """Integer frame column ``key``; None or a missing key -> -1 unless ``required``."""
    values = cols.get(key)
    if values is None:
        return np.full(n, -1, dtype=np.int64)
    arr = np.asarray(values) if isinstance(values, np.ndarray) else None
    if arr is not None and arr.shape == (n,) and arr.dtype.kind in "iu":
        return arr.astype(np.int64)
    if not isinstance(values, (SequenceABC, np.ndarray)) or len(values) != n:
        raise ValueError(f"{path}: {key!r} must hold one value per segment ({n})")
    out = np.empty(n, dtype=np.int64)
    for i, v in enumerate(values):
        if v is None and not required:
            out[i] = -1
        elif isinstance(v, (int, np.integer)) or (isinstance(v, (float, np.floating)) and float(v).is_integer()):
            out[i] = int(v)
        else:
            raise ValueError(f"{path}: segment {i} has {key} = {v!r}; frame indices must be integers"
                             + ("" if required else " (-1 or None for none)"))
    return out


def _bool_column(cols: dict[str, object], key: str, n: int, path: Path) -> np.ndarray:
    """Boolean column ``key``; None or a missing key -> False."""
    values = cols.get(key)
    if values is None:
        return np.zeros(n, dtype=bool)
    if isinstance(values, np.ndarray) and values.shape == (n,) and values.dtype.kind in "biu" and np.isin(values, (0, 1)).all():
        return values.astype(bool)
    if not isinstance(values, (SequenceABC, np.ndarray)) or len(values) != n:
        raise ValueError(f"{path}: {key!r} must hold one value per segment ({n})")
    out = np.zeros(n, dtype=bool)
    for i, v in enumerate(values):
        if v is None or isinstance(v, (bool, np.bool_)) or (isinstance(v, (int, np.integer)) and v in (0, 1)):
            out[i] = bool(v)
        else:
            raise ValueError(f"{path}: segment {i} has {key} = {v!r}; expected a boolean")
    return out


def _texts(values: object, path: Path) -> list[tuple[str, ...]]:
    out = []
    for i, v in enumerate(values):
        items = [v] if isinstance(v, str) else list(v) if isinstance(v, (list, tuple, np.ndarray)) else None
        if not items or not all(isinstance(t, str) and t.strip() for t in items):
            raise ValueError(f"{path}: segment {i} has text {v!r}; expected a non-empty string or list of strings")
        out.append(tuple(str(t) for t in items))
    return out


def _entries(raw: object, path: Path, frame_scenes: list[str] | None) -> _Entries:
    cols, n = _columns(raw, path)
    start = _int_column(cols, "start_idx", n, path, required=True)
    end = _int_column(cols, "end_idx", n, path, required=True)
    bad = np.flatnonzero((start < 0) | (end <= start))
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"{path}: segment {i} has start_idx {start[i]}, end_idx {end[i]}; needs 0 <= start_idx < end_idx")
    end_range = _int_column(cols, "end_range", n, path)
    scene_key = next((k for k in ("scene", "scene_name") if k in cols), None)
    if scene_key is not None:
        scene = [None if s is None else str(s) for s in cols[scene_key]]
    elif frame_scenes is not None:
        scene = [frame_scenes[s] if s < len(frame_scenes) else None for s in start]
    else:
        scene = [None] * n
    seq_key = next((k for k in ("ori_sequence_idx", "seq", "sequence") if k in cols), None)
    return _Entries(start, end, end_range,
                    _int_column(cols, "left_hand_inter_frame", n, path),
                    _int_column(cols, "right_hand_inter_frame", n, path),
                    _bool_column(cols, "need_pelvis_dir", n, path), _texts(cols["text"], path), scene,
                    None if seq_key is None else _int_column(cols, seq_key, n, path, required=True),
                    _bool_column(cols, "need_scene", n, path) if "need_scene" in cols else np.ones(n, dtype=bool))


def _motion_dict_path(folder: Path) -> Path:
    for p in (folder / "language_motion_dict", folder / "language_motion_dict.pkl"):
        if p.is_file():
            return p
    d = folder / "language_motion_dict"
    if d.is_dir():
        if (d / MOTION_DICT).is_file():
            return d / MOTION_DICT
        pkls = sorted(d.glob("*.pkl"))
        if len(pkls) == 1:
            return pkls[0]
        raise ValueError(f"{d} holds {len(pkls)} pickles and no {MOTION_DICT}; pass motion_dict= the one to read")
    raise ValueError(f"{folder} has no language_motion_dict; copy language_motion_dict/{MOTION_DICT} from the LINGO release")


# -- grouping --------------------------------------------------------------------------------------
def _entry_frames(e: _Entries, i: int) -> tuple[int, int]:
    """[first, last + 1) of entry i including its annotated frames."""
    marks = [f for f in (e.end_range[i], e.left[i], e.right[i]) if f >= 0]
    return min([int(e.start[i])] + marks), max([int(e.end[i])] + [f + 1 for f in marks])


def _spans(e: _Entries, folder: Path, dict_path: Path, n_frames: int) -> list[tuple[int, int]]:
    """Sequence frame ranges [a, b), sorted and disjoint (see the module docstring)."""
    s_path, e_path = folder / "start_idx.npy", folder / "end_idx.npy"
    if s_path.is_file() and e_path.is_file():
        starts, ends = (np.load(p, allow_pickle=False).astype(np.int64).ravel() for p in (s_path, e_path))
        spans = list(zip(starts.tolist(), ends.tolist()))
        if not spans or len(starts) != len(ends) or any(not 0 <= a < b <= n_frames for a, b in spans):
            raise ValueError(f"{s_path} / {e_path} must list sequence ranges 0 <= start < end <= {n_frames} of equal count")
    elif e.seq is not None:
        groups: dict[int, list[int]] = {}
        for i, s in enumerate(e.seq.tolist()):
            groups.setdefault(s, []).append(i)
        spans = []
        for members in groups.values():
            frames = [_entry_frames(e, i) for i in members]
            spans.append((min(f[0] for f in frames), max(f[1] for f in frames)))
    else:
        spans, scene = [], None
        for i in np.argsort(e.start, kind="stable"):
            a, b = _entry_frames(e, i)
            if spans and a <= spans[-1][1] and e.scene[i] == scene:
                spans[-1] = (spans[-1][0], max(spans[-1][1], b))
            else:
                spans.append((a, b))
                scene = e.scene[i]
    spans.sort()
    for (a0, b0), (a1, _) in zip(spans, spans[1:]):
        if a1 < b0:
            raise ValueError(f"{dict_path}: sequences at frames {a0}..{b0 - 1} and {a1}.. overlap; "
                             "give each segment its ori_sequence_idx or fix start_idx.npy / end_idx.npy")
    if spans and spans[-1][1] > n_frames:
        raise ValueError(f"{dict_path}: segments reach frame {spans[-1][1] - 1}, human_joints_aligned.npy has {n_frames} frames")
    return spans


def _segment(e: _Entries, members: list[int], seq: int, span: tuple[int, int], joints: np.ndarray, path: Path) -> Segment:
    """One stage from consecutive entries ``members`` of sequence ``seq`` (frames in ``span``)."""
    a, b = span
    first = members[0]
    end_range = int(e.end_range[first])
    if end_range == b:  # the exclusive sequence end used as "until the end"
        end_range = b - 1
    left = next((int(e.left[i]) for i in members if e.left[i] >= 0), -1)
    right = next((int(e.right[i]) for i in members if e.right[i] >= 0), -1)
    marks = [f for f in (end_range, left, right) if f >= 0]
    if 0 <= end_range < min(int(e.start[i]) for i in members):
        raise ValueError(f"{path}: segment {first} has end_range {end_range} before its start_idx {int(e.start[first])}")
    for name, f in (("end_range", end_range), ("left_hand_inter_frame", left), ("right_hand_inter_frame", right)):
        if f >= 0 and not a <= f < b:
            raise ValueError(f"{path}: segment {first} has {name} {f} outside its sequence's frames {a}..{b - 1}")
    start = min([int(e.start[i]) for i in members] + marks)
    end = max([int(e.end[i]) for i in members] + [f + 1 for f in marks])
    if end_range < 0:
        end_range = end - 1
    contact = left if left >= 0 else right
    stage, motion = stage_from_text(e.texts[first][0], bool(e.pelvis_dir[first]), contact >= 0)
    key_frame = {"locomotion": end_range, "scene_interaction": end_range, "reach": contact, "release": contact}.get(stage, -1)
    pelvis_goal = hand_goal = None
    if e.pelvis_dir[first]:
        goal_frame = end_range if stage == "scene_interaction" else end - 1
        pelvis_goal = [float(v) for v in joints[goal_frame, sk.PELVIS, :2]]
    if contact >= 0:
        finger = sk.INDEX["left_index1"] if left >= 0 else sk.INDEX["right_index1"]
        hand_goal = [float(v) for v in joints[contact, finger]]

    def rel(f: int) -> int | None:
        return None if f < 0 else f - a

    return Segment(sequence=seq, start=start - a, end=end - a, stage=stage, motion_type=motion,
                   texts=list(e.texts[first]), key_frame=rel(key_frame), end_range=rel(end_range),
                   left_hand=rel(left), right_hand=rel(right), pelvis_goal=pelvis_goal, hand_goal=hand_goal,
                   need_scene=bool(e.need_scene[first]))


# -- the loader ------------------------------------------------------------------------------------
def load_lingo(folder: str | os.PathLike, motion_dict: str | os.PathLike | None = None,
               voxel: float = VOXEL) -> tuple[Corpus, dict[str, OccupancyGrid]]:
    """Read a LINGO release folder into a :class:`Corpus` (z up, metres, 30 fps) and its scene
    grids ``{scene name: OccupancyGrid}`` (memory-mapped, read-only).

    ``motion_dict``: the language motion dict to read, default as found in ``folder`` (the
    module docstring). Raises ValueError naming the file and the fix for missing files, wrong
    shapes and malformed entries."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ValueError(f"{folder} is not a folder; pass the LINGO release folder (human_joints_aligned.npy, "
                         "language_motion_dict, Scene/)")
    joints_path = folder / "human_joints_aligned.npy"
    if not joints_path.is_file():
        raise ValueError(f"{joints_path} is missing; copy human_joints_aligned.npy from the LINGO release")
    try:
        raw_joints = np.load(joints_path, mmap_mode="r", allow_pickle=False)
    except (OSError, ValueError) as e:
        raise ValueError(f"{joints_path} is not a .npy array ({e}); copy it again from the LINGO release") from None
    if raw_joints.ndim != 3 or raw_joints.shape[1:] != (sk.NUM_JOINTS, 3):
        raise ValueError(f"{joints_path} has shape {raw_joints.shape}; LINGO joints are (N, {sk.NUM_JOINTS}, 3)")
    joints = lingo_to_zup(np.asarray(raw_joints, dtype=np.float32))
    bad = int(np.count_nonzero(~np.isfinite(joints).all(axis=(1, 2))))
    if bad:
        raise ValueError(f"{joints_path} has {bad} frames with NaN or infinite joints; clean or drop those frames")

    scene_dir = folder / "Scene"
    if not scene_dir.is_dir():
        raise ValueError(f"{scene_dir} is missing; copy the Scene/ folder (one <scene>.npy grid per scene) from the LINGO release")
    grids = {p.stem: _read_grid(p, voxel) for p in sorted(scene_dir.glob("*.npy"))}

    frame_scenes = None
    names_path = folder / "scene_name.pkl"
    if names_path.is_file():
        names = load_plain_pickle(names_path)
        if not isinstance(names, (list, tuple, np.ndarray)) or len(names) != len(joints):
            raise ValueError(f"{names_path} must list one scene name per frame ({len(joints)}); "
                             "copy it again from the LINGO release or delete it")
        frame_scenes = [str(s) for s in names]

    dict_path = Path(motion_dict) if motion_dict is not None else _motion_dict_path(folder)
    if not dict_path.is_file():
        raise ValueError(f"{dict_path} is missing; pass the path of the LINGO language motion dict")
    entries = _entries(load_plain_pickle(dict_path), dict_path, frame_scenes)
    spans = _spans(entries, folder, dict_path, len(joints))

    span_starts = np.array([a for a, _ in spans], dtype=np.int64)
    span_ends = np.array([b for _, b in spans], dtype=np.int64)
    owner = np.searchsorted(span_starts, entries.start, side="right") - 1
    outside = np.flatnonzero((owner < 0) | (entries.end > span_ends[np.maximum(owner, 0)]))
    if outside.size:
        i = int(outside[0])
        raise ValueError(f"{dict_path}: segment {i} (frames {entries.start[i]}..{entries.end[i] - 1}) "
                         "crosses a sequence boundary of start_idx.npy / end_idx.npy")
    members: list[list[int]] = [[] for _ in spans]
    for i in np.argsort(entries.start, kind="stable").tolist():
        members[owner[i]].append(i)

    sequences, segments = [], []
    for k, ((a, b), idx) in enumerate(zip(spans, members)):
        scenes = {entries.scene[i] for i in idx if entries.scene[i] is not None}
        if len(scenes) > 1:
            raise ValueError(f"{dict_path}: sequence at frames {a}..{b - 1} mixes scenes {sorted(scenes)}; "
                             "give its segments one scene or separate ori_sequence_idx")
        scene = scenes.pop() if scenes else (frame_scenes[a] if frame_scenes is not None else "")
        sequences.append(Sequence(f"lingo_{k:05d}", scene, joints[a:b],
                                  source=f"LINGO {folder}: frames {a}..{b - 1} of human_joints_aligned.npy"))
        group: list[int] = []
        group_end = -1
        for i in idx:
            if group and not (entries.texts[i] == entries.texts[group[0]] and entries.start[i] <= group_end
                              and entries.end_range[i] == entries.end_range[group[0]]):
                segments.append(_segment(entries, group, k, (a, b), joints, dict_path))
                group = []
            group_end = max(group_end, int(entries.end[i])) if group else int(entries.end[i])
            group.append(i)
        if group:
            segments.append(_segment(entries, group, k, (a, b), joints, dict_path))

    corpus = Corpus(sequences, segments, {"source": "LINGO release", "folder": str(folder)})
    corpus.validate()
    return corpus, grids
