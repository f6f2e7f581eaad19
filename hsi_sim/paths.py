"""Where the project's data folders are: the one module that knows.

- ``scenes_mjcf/`` and ``policies/`` live at the repository root (found from the package's own
  location, so an editable install and a run from the repo root agree); ``HSI_SIM_ROOT``
  overrides the root.
- Motion capture is third-party data, never committed: ``HSI_SIM_MOCAP``, else
  ``<root>/../shared/mocap`` when it exists.
- Caches (occupancy grids, text embeddings): ``HSI_SIM_CACHE``, else ``<root>/.cache``.
"""

from __future__ import annotations

import os
from pathlib import Path


def project_root() -> Path:
    """The repository root (folder holding ``scenes_mjcf/`` and ``policies/``)."""
    env = os.environ.get("HSI_SIM_ROOT")
    if env:
        return Path(env).expanduser().resolve()
    return Path(__file__).resolve().parents[1]


def scenes_dir() -> Path:
    return project_root() / "scenes_mjcf"


def policies_dir() -> Path:
    return project_root() / "policies"


def mocap_root() -> Path | None:
    """Folder of the motion-capture data, or None when there is none."""
    env = os.environ.get("HSI_SIM_MOCAP")
    if env:
        p = Path(env).expanduser().resolve()
        return p if p.is_dir() else None
    p = (project_root() / ".." / "shared" / "mocap").resolve()
    return p if p.is_dir() else None


def cache_root() -> Path:
    """The cache folder, not created (:func:`cache_dir` creates it)."""
    env = os.environ.get("HSI_SIM_CACHE")
    return Path(env).expanduser() if env else project_root() / ".cache"


def cache_dir() -> Path:
    p = cache_root()
    p.mkdir(parents=True, exist_ok=True)
    return p


def writable_folder(path: str | os.PathLike) -> Path:
    """``path`` created if needed and proven writable (a probe file), or a UserError naming it."""
    from hsi_sim.errors import UserError
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        raise UserError(f"cannot write to the output folder {out} ({e.strerror}); choose another --out") from None
    return out
