"""A small, exact BVH reader with vectorized forward kinematics.

Conventions (the usual BVH ones):
- Angles are in degrees. A joint's rotation channels, read left to right as
  ``A1rotation A2rotation A3rotation``, give ``R = R_A1(a1) @ R_A2(a2) @ R_A3(a3)`` (intrinsic
  rotations in the listed order).
- A joint's local translation is its OFFSET; position channels on any joint (root or not) replace
  the matching offset components for that frame.
- Global pose: ``R_j = R_parent @ R_local_j`` and ``p_j = p_parent + R_parent @ t_local_j``.
- End sites are kept as channel-less joints named ``<parent>_end``.

Positions come out in the file's own units and axes (no scaling, no axis change).
"""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

_AXES = {"X": 0, "Y": 1, "Z": 2}
_VALID_CHANNELS = frozenset(f"{a}{k}" for a in "XYZ" for k in ("position", "rotation"))


@dataclass
class BvhJoint:
    """One joint of a BVH hierarchy: ``offset`` (3,) in file units, ``parent`` index (-1: root)."""

    name: str
    parent: int
    offset: np.ndarray
    channels: tuple[str, ...]


@dataclass
class BvhMotion:
    """A parsed BVH file: hierarchy, frame time (s) and the raw channel values (F, C)."""

    joints: list[BvhJoint]
    frame_time: float
    channels: np.ndarray

    @property
    def names(self) -> list[str]:
        """Joint names in file order (end sites included)."""
        return [j.name for j in self.joints]

    @property
    def fps(self) -> float:
        """Frames per second: ``1 / frame_time``, snapped to the nearest integer when within 0.01 %.

        Files print the frame time rounded (0.0083333 for 120 fps); snapping keeps 120 -> 30 fps
        resampling on exact source frames."""
        fps = 1.0 / self.frame_time
        nearest = round(fps)
        return float(nearest) if nearest > 0 and abs(fps - nearest) <= 1e-4 * fps else fps

    @property
    def num_frames(self) -> int:
        """Number of motion frames F."""
        return int(self.channels.shape[0])

    def index(self, name: str) -> int:
        """Index of the joint called ``name``; KeyError if absent."""
        for i, j in enumerate(self.joints):
            if j.name == name:
                return i
        raise KeyError(f"no joint {name!r} in BVH hierarchy")

    def _local(self) -> tuple[np.ndarray, np.ndarray]:
        """Local rotations (F, J, 3, 3) and local translations (F, J, 3) of every joint."""
        n_frames, n_joints = self.num_frames, len(self.joints)
        rot = np.broadcast_to(np.eye(3), (n_frames, n_joints, 3, 3)).copy()
        trans = np.empty((n_frames, n_joints, 3))
        col = 0
        for j, joint in enumerate(self.joints):
            trans[:, j] = joint.offset
            for ch in joint.channels:
                axis, kind = _AXES[ch[0]], ch[1:]
                values = self.channels[:, col]
                col += 1
                if kind == "position":
                    trans[:, j, axis] = values
                else:
                    rot[:, j] = rot[:, j] @ _axis_rotation(axis, np.deg2rad(values))
        return rot, trans

    def forward_kinematics(self) -> tuple[np.ndarray, np.ndarray]:
        """World positions (F, J, 3) and rotations (F, J, 3, 3) of every joint, in file units and axes."""
        rot_local, trans = self._local()
        rot = np.empty_like(rot_local)
        pos = np.empty_like(trans)
        for j, joint in enumerate(self.joints):
            p = joint.parent
            if p < 0:
                rot[:, j], pos[:, j] = rot_local[:, j], trans[:, j]
            else:
                rot[:, j] = rot[:, p] @ rot_local[:, j]
                pos[:, j] = pos[:, p] + np.einsum("fij,fj->fi", rot[:, p], trans[:, j])
        return pos, rot

    def global_positions(self) -> np.ndarray:
        """World positions (F, J, 3) of every joint, in file units and axes."""
        return self.forward_kinematics()[0]

    def global_rotations(self) -> np.ndarray:
        """World rotation matrices (F, J, 3, 3) of every joint's frame (local -> world)."""
        return self.forward_kinematics()[1]


def _axis_rotation(axis: int, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices (F, 3, 3) about coordinate ``axis`` (0, 1, 2 = x, y, z) by ``angle`` rad."""
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros(angle.shape + (3, 3))
    i, k = (axis + 1) % 3, (axis + 2) % 3
    out[..., axis, axis] = 1.0
    out[..., i, i], out[..., i, k] = c, -s
    out[..., k, i], out[..., k, k] = s, c
    return out


def _parse_hierarchy(tokens: list[str], where: str) -> list[BvhJoint]:
    """Parse the whitespace-split tokens between ``HIERARCHY`` and ``MOTION``."""
    joints: list[BvhJoint] = []
    stack: list[tuple[int, bool]] = []  # (joint index, is end site) of each open '{'
    pending: tuple[str, int, bool] | None = None  # (name, parent, is end site) awaiting its '{'
    i, n = 0, len(tokens)

    def take(count: int) -> list[str]:
        if i + count > n:
            raise ValueError(f"{where}: hierarchy ends early after {tokens[-1]!r}")
        return tokens[i:i + count]

    while i < n:
        tok = tokens[i]
        i += 1
        in_joint = bool(stack) and not stack[-1][1] and pending is None
        if tok in ("ROOT", "JOINT", "End"):
            if pending is not None or (tok == "ROOT") != (not stack) or (stack and not in_joint):
                raise ValueError(f"{where}: misplaced {tok!r} in hierarchy")
            name = take(1)[0]
            i += 1
            if tok == "End":
                if name != "Site":
                    raise ValueError(f"{where}: expected 'End Site', got 'End {name}'")
                pending = (f"{joints[stack[-1][0]].name}_end", stack[-1][0], True)
            else:
                pending = (name, stack[-1][0] if stack else -1, False)
        elif tok == "{":
            if pending is None:
                raise ValueError(f"{where}: '{{' without a joint name")
            joints.append(BvhJoint(pending[0], pending[1], np.zeros(3), ()))
            stack.append((len(joints) - 1, pending[2]))
            pending = None
        elif tok == "}":
            if not stack or pending is not None:
                raise ValueError(f"{where}: unbalanced '}}' in hierarchy")
            stack.pop()
        elif tok == "OFFSET":
            if not stack or pending is not None:
                raise ValueError(f"{where}: OFFSET outside a joint")
            joint = joints[stack[-1][0]]
            try:
                joint.offset = np.array([float(v) for v in take(3)])
            except ValueError:
                raise ValueError(f"{where}: non-numeric OFFSET {take(3)} in {joint.name}") from None
            i += 3
        elif tok == "CHANNELS":
            if not in_joint:
                raise ValueError(f"{where}: CHANNELS outside a joint")
            joint = joints[stack[-1][0]]
            count_tok = take(1)[0]
            if not count_tok.isdigit():
                raise ValueError(f"{where}: bad CHANNELS count {count_tok!r} in {joint.name}")
            i += 1
            chans = tuple(take(int(count_tok)))
            bad = [c for c in chans if c not in _VALID_CHANNELS]
            if bad:
                raise ValueError(f"{where}: unknown channel {bad[0]!r} in {joint.name}")
            joint.channels = chans
            i += len(chans)
        else:
            raise ValueError(f"{where}: unexpected token {tok!r} in hierarchy")
    if stack or pending is not None:
        raise ValueError(f"{where}: hierarchy has unclosed braces")
    if not joints:
        raise ValueError(f"{where}: hierarchy has no joints")
    return joints


_FRAMES_RE = re.compile(r"\s*Frames:\s*(\S+)\s*\n\s*Frame\s+Time:\s*(\S+)[^\n]*\n?")


def read_bvh(path: str | Path) -> BvhMotion:
    """Read a BVH file. ValueError (naming the file and the fault) if malformed."""
    path = Path(path)
    where = str(path)
    text = path.read_text(encoding="utf-8", errors="replace")
    head, sep, body = text.partition("MOTION")
    if not sep:
        raise ValueError(f"{where}: no MOTION section")
    head_tokens = head.split()
    if not head_tokens or head_tokens[0] != "HIERARCHY":
        raise ValueError(f"{where}: file does not start with HIERARCHY")
    joints = _parse_hierarchy(head_tokens[1:], where)
    n_chan = sum(len(j.channels) for j in joints)

    m = _FRAMES_RE.match(body)
    if m is None:
        raise ValueError(f"{where}: MOTION section lacks 'Frames:' and 'Frame Time:' lines")
    try:
        n_frames, frame_time = int(m.group(1)), float(m.group(2))
    except ValueError:
        raise ValueError(f"{where}: bad Frames / Frame Time values {m.group(1)!r}, {m.group(2)!r}") from None
    if n_frames < 0 or not frame_time > 0:
        raise ValueError(f"{where}: Frames must be >= 0 and Frame Time > 0, got {n_frames}, {frame_time}")

    rows = body[m.end():]
    lines = [ln for ln in rows.splitlines() if ln.strip()]
    try:  # on text that is not numbers, numpy < 2.3 warns and stops early, later versions raise
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            values = np.fromstring(rows, dtype=np.float64, sep=" ") if lines else np.empty(0)
    except ValueError:
        values = np.empty(0)
    if values.size != len(lines) * n_chan or not np.all(np.isfinite(values)):
        _diagnose_rows(lines, n_chan, where)
    if len(lines) != n_frames:
        raise ValueError(f"{where}: header says {n_frames} frames but MOTION has {len(lines)} rows")
    return BvhMotion(joints=joints, frame_time=frame_time, channels=values.reshape(n_frames, n_chan))


def _diagnose_rows(lines: list[str], n_chan: int, where: str) -> None:
    """Raise ValueError naming the first motion row with a wrong value count or a bad value."""
    for k, line in enumerate(lines):
        fields = line.split()
        if len(fields) != n_chan:
            raise ValueError(f"{where}: motion row {k} has {len(fields)} values, expected {n_chan}")
        for v in fields:
            try:
                finite = np.isfinite(float(v))
            except ValueError:
                raise ValueError(f"{where}: motion row {k} has a non-numeric value {v!r}") from None
            if not finite:
                raise ValueError(f"{where}: motion row {k} has a non-finite value {v!r}")
    raise ValueError(f"{where}: motion data could not be parsed")


def resample(values: np.ndarray, src_fps: float, dst_fps: float) -> np.ndarray:
    """Linearly resample ``values`` (F, ...) from ``src_fps`` to ``dst_fps`` along axis 0.

    Output frame k samples time ``k / dst_fps``, for all k with that time within the clip
    ``[0, (F - 1) / src_fps]``. Meant for positions; Euler angles do not interpolate linearly."""
    arr = np.asarray(values, dtype=np.float64)
    if src_fps <= 0 or dst_fps <= 0:
        raise ValueError(f"fps must be positive, got {src_fps} -> {dst_fps}")
    if arr.shape[0] < 2 or src_fps == dst_fps:
        return arr.copy()
    n_out = int(np.floor((arr.shape[0] - 1) * dst_fps / src_fps + 1e-9)) + 1
    t = np.arange(n_out) * (src_fps / dst_fps)  # fractional source frame of each output frame
    lo = np.minimum(np.floor(t).astype(np.int64), arr.shape[0] - 2)
    w = (t - lo).reshape((-1,) + (1,) * (arr.ndim - 1))
    return arr[lo] * (1.0 - w) + arr[lo + 1] * w
