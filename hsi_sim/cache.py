"""Disk caches of arrays under :func:`hsi_sim.paths.cache_root`: one file per key, ``.npy`` (raw)
or ``.npz`` (compressed, for large arrays of repeated values).

A key is a hash (:func:`digest`) of everything the value depends on, so a changed input names
another file and never reads a stale one. Entries are written atomically (a temporary file in
the same folder, then ``os.replace``): a reader sees a whole file or none, and two processes
writing the same entry at once each replace it whole. Reading is defensive: a missing,
truncated, corrupt or foreign file (other shape or dtype, non-finite values) is a miss, and the
caller recomputes and rewrites it; a write the disk refuses is skipped. No pickles."""

from __future__ import annotations

import hashlib
import zipfile
import zlib
from pathlib import Path

import numpy as np

from hsi_sim.paths import cache_root


def digest(*parts, length: int = 32) -> str:
    """Hex sha256 over ``parts`` (str, bytes or numpy arrays), each with its length, so parts
    cannot run into each other."""
    h = hashlib.sha256()
    for p in parts:
        b = p.encode() if isinstance(p, str) else np.ascontiguousarray(p).tobytes() if isinstance(p, np.ndarray) else bytes(p)
        h.update(len(b).to_bytes(8, "little"))
        h.update(b)
    return h.hexdigest()[:length]


#: what reading a damaged ``.npy`` / ``.npz`` raises
READ_ERRORS = (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, zlib.error)


def entry(kind: str, key: str, suffix: str = ".npy") -> Path:
    """The file of ``key`` in the cache ``kind`` (a folder under the cache root; nothing is created
    until :func:`save_array`, so a read-only root only makes every read a miss)."""
    return cache_root() / kind / f"{key}{suffix}"


def load_array(path: Path, shape: tuple[int, ...] | None = None, dtype=None) -> np.ndarray | None:
    """The array in ``path`` (``.npz``: its member ``array``), or None when it is missing or
    unusable (not a plain ``.npy`` / ``.npz``, other ``shape`` / ``dtype`` than expected, or
    non-finite values)."""
    try:
        if path.suffix == ".npz":
            with np.load(path, allow_pickle=False) as f:
                a = f["array"]
        else:
            a = np.load(path, allow_pickle=False)
    except READ_ERRORS:
        return None
    if not isinstance(a, np.ndarray) or (shape is not None and a.shape != tuple(shape)) or \
            (dtype is not None and a.dtype != np.dtype(dtype)) or \
            (a.dtype.kind == "f" and not np.isfinite(a).all()):
        return None
    return a


def save_array(path: Path, array: np.ndarray) -> Path | None:
    """``array`` written to ``path`` atomically (its folder created; ``.npz``: compressed); None
    when the disk refuses (read-only, full): a cache that cannot be written is only slower."""
    from hsi_sim.episode.record import atomic_write

    a = np.ascontiguousarray(array)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.suffix == ".npz":
            atomic_write(path, lambda tmp: np.savez_compressed(tmp, array=a))
        else:
            atomic_write(path, lambda tmp: np.save(tmp, a, allow_pickle=False))
    except OSError:
        return None
    return path
