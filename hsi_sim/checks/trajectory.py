"""A saved trajectory to check, and all checks on it in one call.

File format (``.npz``, no pickles):

| key | shape | meaning |
|---|---|---|
| ``scene`` | () string | library scene name or MJCF path (relative paths: from the working folder, else from the file's folder) |
| ``qpos`` | (T, 91) | humanoid qpos per frame (free root xyz + wxyz, 21 ball-joint quaternions) |
| ``rest`` | (28, 3), optional | the humanoid's rest joints (:class:`hsi_sim.humanoid.shape.BodyShape`), m; default shape without it |
| ``object_names`` | (K,) strings, optional | dynamic objects whose poses are given |
| ``object_qpos`` | (T, K, 7), optional | their free-joint poses per frame (position m, quaternion wxyz) |
| ``fps`` | (), optional | frame rate, 30 by default |
"""

from __future__ import annotations

import os
import time
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from hsi_sim.checks import metrics
from hsi_sim.checks.surface import sample_surface
from hsi_sim.errors import UserError
from hsi_sim.humanoid.shape import BodyShape
from hsi_sim.scene.loader import Scene, load_scene
from hsi_sim.skeleton import NUM_JOINTS

NQ = 91
REQUIRED = ("scene", "qpos")


@dataclass(frozen=True)
class Trajectory:
    """A humanoid trajectory in a scene (see the module docstring for the fields' shapes)."""

    scene: str
    qpos: np.ndarray
    rest: np.ndarray | None = None
    object_names: tuple[str, ...] = ()
    object_qpos: np.ndarray | None = None
    fps: float = 30.0
    source: Path | None = None  # the file it was loaded from, for relative scene paths

    def __post_init__(self) -> None:
        validate(self)
        for key in ("qpos", "rest", "object_qpos"):
            if getattr(self, key) is not None:
                object.__setattr__(self, key, np.asarray(getattr(self, key), dtype=np.float64))
        object.__setattr__(self, "object_names", tuple(str(n) for n in self.object_names))
        object.__setattr__(self, "fps", float(self.fps))

    @property
    def frames(self) -> int:
        return int(self.qpos.shape[0])


def _finite(arr: np.ndarray, what: str, where: str) -> None:
    if not np.issubdtype(arr.dtype, np.number):
        raise UserError(f"{what} in {where} must be numeric, got dtype {arr.dtype}")
    if not np.all(np.isfinite(arr)):
        raise UserError(f"{what} in {where} has {int(np.count_nonzero(~np.isfinite(arr)))} NaN or infinite values; "
                        f"clean or drop those frames")


def _unit_quats(quats: np.ndarray, what: str, where: str) -> None:
    norms = np.linalg.norm(quats, axis=-1)
    if np.any(norms < 1e-6):
        raise UserError(f"{what} in {where} has {int(np.count_nonzero(norms < 1e-6))} zero quaternions; "
                        f"write unit quaternions (w, x, y, z)")


def validate(traj: Trajectory) -> None:
    """Raise a one-line UserError naming the first problem of ``traj`` and its fix."""
    where = str(traj.source) if traj.source else "the trajectory"
    if not isinstance(traj.fps, (int, float, np.number)) or not (np.isfinite(traj.fps) and traj.fps > 0):
        raise UserError(f"fps in {where} must be a positive number, got {traj.fps}")
    if not isinstance(traj.scene, str) or not traj.scene:
        raise UserError(f"scene in {where} must be a library scene name or an MJCF path, got {traj.scene!r}")
    q = np.asarray(traj.qpos)
    if q.ndim != 2 or q.shape[1] != NQ or q.shape[0] < 1:
        raise UserError(f"qpos in {where} must have shape (T, {NQ}) and T >= 1, got {q.shape}; "
                        f"save the humanoid's qpos per frame")
    _finite(q, "qpos", where)
    _unit_quats(np.stack([q[:, 3:7]] + [q[:, 7 + 4 * i: 11 + 4 * i] for i in range(21)], axis=1), "qpos", where)
    if traj.rest is not None:
        r = np.asarray(traj.rest)
        if r.shape != (NUM_JOINTS, 3):
            raise UserError(f"rest in {where} must have shape ({NUM_JOINTS}, 3) (BodyShape.rest), got {r.shape}")
        _finite(r, "rest", where)
    if (traj.object_qpos is None) != (len(traj.object_names) == 0):
        raise UserError(f"{where} must have both object_names (K,) and object_qpos (T, K, 7), or neither")
    if traj.object_qpos is not None:
        o = np.asarray(traj.object_qpos)
        k = len(traj.object_names)
        if o.shape != (q.shape[0], k, 7):
            raise UserError(f"object_qpos in {where} must have shape (T, K, 7) = ({q.shape[0]}, {k}, 7) "
                            f"for {k} object_names, got {o.shape}")
        _finite(o, "object_qpos", where)
        _unit_quats(o[..., 3:], "object_qpos", where)
        if len(set(traj.object_names)) != k:
            raise UserError(f"object_names in {where} repeat a name: {list(traj.object_names)}")


def _string(arr: np.ndarray, key: str, where: Path) -> str:
    if arr.dtype.kind != "U" or arr.size != 1:
        raise UserError(f"{key} in {where} must be one string (a 0-d array), got dtype {arr.dtype} shape {arr.shape}")
    return str(arr.reshape(()))


ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")  # an .npz is a zip archive (an empty one: PK\x05\x06) of .npy members
NPY_MAGIC = b"\x93NUMPY"


def load_trajectory(path: str | os.PathLike) -> Trajectory:
    """Read and validate a trajectory ``.npz``; UserError (one line) on any problem: not a file, not
    a zip archive, a damaged one, a member that is not a ``.npy`` array (numpy would hand back its
    raw bytes), a missing key, a wrong shape or value."""
    path = Path(path)
    if path.is_dir():
        raise UserError(f"{path} is a folder; give a trajectory .npz (an episode folder holds episode.npz)")
    if not path.is_file():
        raise UserError(f"trajectory file {path} not found")
    hint = "write it with hsi_sim.checks.trajectory.save_trajectory (or numpy.savez)"
    try:
        with open(path, "rb") as fh:
            head = fh.read(len(NPY_MAGIC))
    except OSError as e:
        raise UserError(f"cannot read {path} ({e.strerror})") from None
    if head == NPY_MAGIC:
        raise UserError(f"{path} holds a single array, not a trajectory .npz; {hint}")
    if head[:4] not in ZIP_MAGIC:  # numpy would try to unpickle it, and say so
        raise UserError(f"{path} is not an .npz file (it does not start like a zip archive); {hint}")
    try:
        with np.load(path, allow_pickle=False) as f:
            arrays = {}
            for k in f.files:
                a = f[k]
                if not isinstance(a, np.ndarray):  # numpy's raw bytes of a member that is not .npy
                    member = f"{k}.npy" if f"{k}.npy" in f.zip.namelist() else k
                    raise UserError(f"{path} holds {member!r}, which is not a .npy array; {hint}")
                arrays[k] = a
    except (ValueError, OSError, zipfile.BadZipFile, EOFError, zlib.error, NotImplementedError, RuntimeError) as exc:
        # RuntimeError: an encrypted member; NotImplementedError: a compression zipfile cannot read
        raise UserError(f"{path} is a damaged .npz ({' '.join(str(exc).split())}); {hint}") from None
    missing = [k for k in REQUIRED if k not in arrays]
    if missing:
        raise UserError(f"{path} is missing {', '.join(missing)}; a trajectory needs scene (name or MJCF path) "
                        f"and qpos (T, {NQ})")
    names = arrays.get("object_names")
    if names is not None and (names.ndim != 1 or (names.size and names.dtype.kind != "U")):
        raise UserError(f"object_names in {path} must be a 1-d array of strings, "
                        f"got dtype {names.dtype} shape {names.shape}")
    fps = arrays.get("fps", np.float64(30.0))
    if fps.size != 1 or not np.issubdtype(fps.dtype, np.number):
        raise UserError(f"fps in {path} must be one number, got dtype {fps.dtype} shape {fps.shape}")
    return Trajectory(scene=_string(arrays["scene"], "scene", path), qpos=arrays["qpos"],
                      rest=arrays.get("rest"), object_names=tuple(str(n) for n in (names if names is not None else ())),
                      object_qpos=arrays.get("object_qpos"), fps=float(fps.reshape(())), source=path)


def save_trajectory(path: str | os.PathLike, traj: Trajectory) -> Path:
    """Write ``traj`` as a compressed ``.npz`` atomically (temporary file, then ``os.replace``)."""
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_suffix(".npz")
    arrays = {"scene": np.array(traj.scene), "qpos": np.asarray(traj.qpos, dtype=np.float64), "fps": np.float64(traj.fps)}
    if traj.rest is not None:
        arrays["rest"] = np.asarray(traj.rest, dtype=np.float64)
    if traj.object_qpos is not None:
        arrays["object_names"] = np.array(traj.object_names, dtype=str)
        arrays["object_qpos"] = np.asarray(traj.object_qpos, dtype=np.float64)
    tmp = path.with_name(f".{path.stem}.partial.npz")
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, path)
    return path


def _scene_ref(traj: Trajectory) -> str:
    """The scene as given, or a relative MJCF path resolved from the trajectory file's folder."""
    p = Path(traj.scene)
    if traj.source is not None and not p.is_absolute() and not p.exists() and (traj.source.parent / p).is_file():
        return str(traj.source.parent / p)
    return traj.scene


def _velocity(qpos: np.ndarray, fps: float) -> np.ndarray:
    """Free-joint velocity (6,) at the last frame of poses (T, 7): world linear, body angular."""
    if len(qpos) < 2:
        return np.zeros(6)
    ang = np.zeros(3)
    mujoco.mju_subQuat(ang, qpos[-1, 3:] / np.linalg.norm(qpos[-1, 3:]), qpos[-2, 3:] / np.linalg.norm(qpos[-2, 3:]))
    return np.concatenate([(qpos[-1, :3] - qpos[-2, :3]) * fps, ang * fps])


def run_checks(trajectory: Trajectory | str | os.PathLike, drop_objects: bool = True, scene: Scene | None = None,
               contacts: list[list[dict]] | None = None, workers: int = 1) -> dict:
    """All checks of a trajectory, as a JSON-ready dict (units in the key names: _m metres,
    _cm centimetres per 30 fps frame, _s seconds, _n newtons; fractions in [0, 1]).

    Loads the scene with the trajectory's body shape and the cached static occupancy grid, samples
    the 10,475 skin points, then: ``penetration`` and ``ground`` (:mod:`hsi_sim.checks.metrics`),
    ``foot_sliding`` (joints by forward kinematics), ``contacts`` (per (body, object) summary of
    the MuJoCo contact report), and with ``drop_objects`` an ``objects`` drop test per given object
    from its last pose and velocity (what it does when let go at the end).

    A caller that holds them already passes ``scene``, the trajectory's scene as ``load_scene``
    gave it with the trajectory's body shape (a rollout's: the rollout never changes its model),
    so it is not loaded again and its grid and SDF are reused, and ``contacts``, that scene's
    :func:`metrics.contact_report` of the trajectory. ``workers``: threads for the skin distances."""
    traj = trajectory if isinstance(trajectory, Trajectory) else load_trajectory(trajectory)
    started = time.perf_counter()
    if scene is None:
        scene = load_scene(_scene_ref(traj), shape=BodyShape(traj.rest) if traj.rest is not None else None)
    scene.object_qpos_index(traj.object_names)  # unknown or static objects: UserError now
    grid = scene.grid()
    surface = sample_surface(scene.humanoid)
    sdf, lowest = metrics.skin_distances(surface, scene.humanoid, traj.qpos, grid, scene.index.bounds, workers=workers)
    report = contacts if contacts is not None else \
        metrics.contact_report(scene, traj.qpos, traj.object_names, traj.object_qpos)
    out = {
        "scene": scene.name, "frames": traj.frames, "fps": traj.fps, "points": len(surface),
        "penetration": metrics.penetration(sdf),
        "foot_sliding": metrics.foot_sliding(scene.humanoid.joints_from_qpos(traj.qpos), traj.fps),
        "ground": metrics.ground_and_floating(lowest, sdf),
        "contacts": metrics.contact_summary(report),
    }
    if drop_objects and traj.object_qpos is not None:
        last = {n: traj.object_qpos[-1, k] for k, n in enumerate(traj.object_names)}
        out["objects"] = [metrics.drop_test(scene, n, traj.object_qpos[-1, k], _velocity(traj.object_qpos[:, k], traj.fps),
                                            grid=grid, object_poses=last).to_dict()
                          for k, n in enumerate(traj.object_names)]
    out["seconds"] = round(time.perf_counter() - started, 3)
    return out
