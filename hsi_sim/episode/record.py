"""Episode record: arrays in ``episode.npz``, the story in ``episode.json``; both written atomically.

``episode.npz`` (no pickles) is also a trajectory file of ``hsi-sim check`` (keys ``scene``,
``qpos``, ``rest``, ``object_names``, ``object_qpos``, ``fps``) plus:

| key | shape | meaning |
|---|---|---|
| ``joints`` | (T, 28, 3) | generated joints at ``fps`` (30), world, m |
| ``played_joints`` | (T, 28, 3) | the played skeleton: forward kinematics of ``qpos`` (what MuJoCo shows; the checks and strict success use it), m |
| ``stage`` | (T,) int | index of the stage each frame belongs to (−1: the start pose) |
| ``contact_frame`` / ``contact_depth`` | (C,) | per contact pair and frame: the frame, its depth (m, > 0 penetrating) |
| ``contact_body`` / ``contact_other`` | (C,) str | the humanoid body and the scene object or geom it touches |

``episode.json``: ``scene``, ``instructions``, ``seed``, ``policy``, ``stages`` (kind, motion type,
text, target, goals, start / end frame, grasp / release frame, the strict ``success`` and its
``reason`` judged on the played body (``checks.success``), the rollout's run-time
``engine_success`` / ``engine_reason``), ``success`` (every planned stage ran and passed), ``rigidity``
(played vs generated joints, mean and 95th percentile, mm),
``timings`` (seconds per part and output frames per second), ``checks`` (``hsi-sim check``'s report)
and ``interrupted`` (a Ctrl-C stopped the run; then ``interrupted_during``: generation, finish, saving or
video, and ``success`` is false unless only the video was cut) and, with a video, ``video`` (file,
frames, complete). Files are written with the mode a plain ``open()`` gives (umask), not 0600."""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hsi_sim.errors import UserError

NPZ, JSON = "episode.npz", "episode.json"


@dataclass
class Episode:
    scene: str
    joints: np.ndarray  # (T, 28, 3)
    qpos: np.ndarray  # (T, 91)
    rest: np.ndarray  # (28, 3)
    stage: np.ndarray  # (T,)
    object_names: list[str] = field(default_factory=list)
    object_qpos: np.ndarray | None = None  # (T, K, 7)
    contacts: dict[str, np.ndarray] = field(default_factory=dict)
    meta: dict = field(default_factory=dict)
    fps: float = 30.0
    played: np.ndarray | None = None  # (T, 28, 3) FK of qpos

    @property
    def frames(self) -> int:
        return len(self.joints)


def scene_qpos(scene, ep: Episode) -> np.ndarray:
    """(F, nq) qpos of the whole scene model for each episode frame: the scene's rest state with the
    humanoid's and the moved objects' recorded poses put in."""
    qpos = np.repeat(scene.make_data().qpos[None], ep.frames, axis=0)
    qpos[:, scene.qpos_index] = ep.qpos
    if ep.object_names:
        qpos[:, scene.object_qpos_index(ep.object_names)] = ep.object_qpos
    return qpos


def file_mode() -> int:
    """The mode a plain ``open()`` would give a new file (0666 less the umask), not mkstemp's 0600."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def atomic_write(path: Path, write) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=f".partial{path.suffix}")
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, file_mode())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def save_episode(folder: str | os.PathLike, ep: Episode) -> tuple[Path, Path]:
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UserError(f"cannot create the output folder {folder}: {e.strerror}; choose another --out") from None
    arrays = {"scene": np.array(ep.scene), "qpos": ep.qpos.astype(np.float64), "fps": np.float64(ep.fps),
              "rest": ep.rest.astype(np.float64), "joints": ep.joints.astype(np.float32),
              "stage": ep.stage.astype(np.int32)}
    if ep.played is not None:
        arrays["played_joints"] = ep.played.astype(np.float32)
    if ep.object_names:
        arrays["object_names"] = np.array(ep.object_names, dtype=str)
        arrays["object_qpos"] = ep.object_qpos.astype(np.float64)
    for k in ("frame", "depth", "body", "other"):
        if f"contact_{k}" in ep.contacts:
            arrays[f"contact_{k}"] = ep.contacts[f"contact_{k}"]
    npz = folder / NPZ
    atomic_write(npz, lambda tmp: np.savez_compressed(tmp, **arrays))
    return npz, save_meta(folder, ep.meta)


def save_meta(folder: str | os.PathLike, meta: dict) -> Path:
    """Rewrite ``episode.json`` alone (atomically), e.g. once the video is done."""
    js = Path(folder) / JSON
    atomic_write(js, lambda tmp: Path(tmp).write_text(json.dumps(meta, indent=1)))
    return js


def load_episode(folder: str | os.PathLike) -> Episode:
    folder = Path(folder)
    npz, js = folder / NPZ, folder / JSON
    if not npz.is_file() or not js.is_file():
        raise UserError(f"{folder} holds no episode ({NPZ} and {JSON}); make one with `hsi-sim rollout`")
    try:
        with np.load(npz, allow_pickle=False) as z:
            d = {k: z[k] for k in z.files}
        meta = json.loads(js.read_text())
    except (OSError, ValueError) as e:
        raise UserError(f"the episode in {folder} is damaged ({e})") from None
    names = [str(n) for n in d.get("object_names", [])]
    contacts = {k: d[k] for k in d if k.startswith("contact_")}
    return Episode(str(d["scene"]), d["joints"], d["qpos"], d["rest"], d["stage"], names, d.get("object_qpos"),
                   contacts, meta, float(d["fps"]), d.get("played_joints"))
