"""The corpus in memory and on disk: sequences of joints with stage-annotated segments.

A corpus is a list of :class:`Sequence` (one continuous take: joints (N, 28, 3) at 30 fps in
the world frame of its scene, z up, metres, plus the poses of the objects it moves) and a list
of :class:`Segment` (one stage of one sequence, LINGO style: text with paraphrases, frames,
stage type, key frame, hand contact frames, object and goals).

On disk (``docs/data-format.md``): ``index.json`` (format version, sequences without arrays,
segments) plus ``arrays.npz`` (all joints concatenated as float32 (sum N, 28, 3) with
per-sequence offsets; object poses as float32 rows (sum N * K, 7) with per-sequence object
counts). Writing is atomic (temporary files, then rename).
"""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from hsi_sim import skeleton as sk
from hsi_sim.errors import InputError, MissingInput
from hsi_sim.vocabulary.stages import STAGES

FORMAT_VERSION = 1
FPS = 30.0


@dataclass
class Segment:
    """One stage of a sequence. Frames are indices into the sequence, ``start`` <= f < ``end``.

    ``key_frame``: the stage's decisive frame (arrival, seated, lying, grasp contact, release)
    or None; ``end_range``: from this frame on the stage may be considered finished (the
    scheduler's positive labels), defaults to ``end - 1``; ``left_hand`` / ``right_hand``:
    frames where that hand's index finger touches the object (grasp or release) or None;
    ``pelvis_goal`` (x, y) and ``hand_goal`` (x, y, z) in world metres, or None."""

    sequence: int
    start: int
    end: int
    stage: str
    motion_type: str
    texts: list[str]
    key_frame: int | None = None
    end_range: int | None = None
    left_hand: int | None = None
    right_hand: int | None = None
    object: str | None = None
    pelvis_goal: list[float] | None = None
    hand_goal: list[float] | None = None
    need_scene: bool = True  # whether the scene voxels condition the model for this text

    def __post_init__(self) -> None:
        if self.stage not in STAGES:
            raise ValueError(f"segment stage {self.stage!r} is not one of {', '.join(STAGES)}")
        if not 0 <= self.start < self.end:
            raise ValueError(f"segment frames must satisfy 0 <= start < end, got {self.start}..{self.end}")
        if not self.texts or not all(isinstance(t, str) and t.strip() for t in self.texts):
            raise ValueError("a segment needs at least one non-empty text")
        if self.end_range is None:
            self.end_range = self.end - 1
        for name in ("key_frame", "end_range", "left_hand", "right_hand"):
            f = getattr(self, name)
            if f is not None and not self.start <= f < self.end:
                raise ValueError(f"segment {name} {f} lies outside its frames {self.start}..{self.end - 1}")


@dataclass
class Sequence:
    """One continuous take in one scene."""

    name: str
    scene: str  # library scene name, MJCF path, or a LINGO scene id
    joints: np.ndarray  # (N, 28, 3) float32, m
    object_names: list[str] = field(default_factory=list)
    object_pose: np.ndarray | None = None  # (N, K, 7) position + quaternion (w, x, y, z)
    source: str = ""  # how it was made (clips, generator seed) or where it was read from

    def __post_init__(self) -> None:
        self.joints = sk.check_joints(self.joints, f"joints of {self.name}").astype(np.float32)
        if self.joints.ndim != 3:
            raise ValueError(f"joints of {self.name} must be (N, 28, 3), got {self.joints.shape}")
        k = len(self.object_names)
        if k and (self.object_pose is None or self.object_pose.shape != (len(self.joints), k, 7)):
            raise ValueError(f"object_pose of {self.name} must be ({len(self.joints)}, {k}, 7)")

    @property
    def frames(self) -> int:
        return len(self.joints)


@dataclass
class Corpus:
    sequences: list[Sequence] = field(default_factory=list)
    segments: list[Segment] = field(default_factory=list)
    meta: dict = field(default_factory=dict)  # split, seed, generator version, licence of the data

    def validate(self) -> None:
        for s in self.segments:
            if not 0 <= s.sequence < len(self.sequences):
                raise ValueError(f"segment refers to sequence {s.sequence}, the corpus has {len(self.sequences)}")
            if s.end > self.sequences[s.sequence].frames:
                raise ValueError(f"segment {s.start}..{s.end} runs past sequence {self.sequences[s.sequence].name}")

    @property
    def hours(self) -> float:
        return sum(s.frames for s in self.sequences) / FPS / 3600.0

    # -- disk ----------------------------------------------------------------------------------
    def save(self, folder: str | os.PathLike) -> Path:
        """Write ``index.json`` and ``arrays.npz`` into ``folder`` (atomically)."""
        self.validate()
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        lengths = np.array([s.frames for s in self.sequences], dtype=np.int64)
        offsets = np.concatenate([[0], np.cumsum(lengths)])
        joints = np.concatenate([s.joints for s in self.sequences]) if self.sequences else np.zeros((0, 28, 3), np.float32)
        poses = [s.object_pose.reshape(-1, 7) for s in self.sequences if s.object_names]  # (N * K, 7) rows
        obj = np.concatenate(poses).astype(np.float32) if poses else np.zeros((0, 7), np.float32)
        obj_counts = np.array([len(s.object_names) for s in self.sequences], dtype=np.int64)
        tmp = folder / ".arrays.partial.npz"
        np.savez(tmp, joints=joints.astype(np.float32), offsets=offsets, object_pose=obj, object_counts=obj_counts)
        index = {
            "format_version": FORMAT_VERSION, "fps": FPS, "meta": self.meta,
            "sequences": [{"name": s.name, "scene": s.scene, "frames": s.frames, "object_names": s.object_names,
                           "source": s.source} for s in self.sequences],
            "segments": [asdict(s) for s in self.segments],
        }
        tmp_index = folder / ".index.partial.json"
        tmp_index.write_text(json.dumps(index))
        os.replace(tmp, folder / "arrays.npz")
        os.replace(tmp_index, folder / "index.json")
        return folder

    @classmethod
    def load(cls, folder: str | os.PathLike) -> "Corpus":
        folder = Path(folder)
        index_path, arrays_path = folder / "index.json", folder / "arrays.npz"
        if not index_path.is_file() or not arrays_path.is_file():
            raise MissingInput(f"{folder} is not a corpus (needs index.json and arrays.npz); build one with hsi-sim corpus build")
        try:  # a damaged corpus is the user's file, named as such (errors.InputError is also a ValueError)
            index = json.loads(index_path.read_text())
            version = index.get("format_version") if isinstance(index, dict) else None
            if version != FORMAT_VERSION:
                raise InputError(f"corpus {folder} has format {version}, this version reads {FORMAT_VERSION}; "
                                 "rebuild it with hsi-sim corpus build")
            with np.load(arrays_path, allow_pickle=False) as a:
                joints, offsets = a["joints"], a["offsets"]
                obj, counts = a["object_pose"], a["object_counts"]
        except (ValueError, KeyError, OSError, EOFError, zipfile.BadZipFile) as e:
            if isinstance(e, InputError):
                raise
            raise InputError(f"corpus {folder} is damaged ({type(e).__name__}: {' '.join(str(e).split())[:120]}); "
                             "rebuild it with hsi-sim corpus build") from None
        sequences, row = [], 0
        for i, meta in enumerate(index["sequences"]):
            seq_joints = joints[offsets[i]: offsets[i + 1]]
            k = int(counts[i])
            pose = None
            if k:
                pose = obj[row: row + len(seq_joints) * k].reshape(len(seq_joints), k, 7)
                row += len(seq_joints) * k
            sequences.append(Sequence(meta["name"], meta["scene"], seq_joints, list(meta["object_names"]), pose, meta["source"]))
        corpus = cls(sequences, [Segment(**s) for s in index["segments"]], index.get("meta", {}))
        corpus.validate()
        return corpus
