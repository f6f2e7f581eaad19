"""Training windows computed once and kept as arrays, so CPU training spends its time on the net.

A corpus is one of our corpus folders or a LINGO release folder (``corpus.lingo``), read alike.

:func:`window_cache` turns every ``stride``-th window of a corpus (``corpus.windows``) into
arrays: raw canonical motion (N, W, 28, 3) float32 metres, the dual voxels bit-packed (N, 8192)
uint8, progress, stage, goals and flags, the scheduler label, and the segment of each window. The
facing goals and hand contact frames (``corpus.windows.facing_goals`` / ``contact_frames``, cheap) are
computed from the corpus on every load.
The segments' paraphrases become ids into one text table, with each text's left/right-swapped
twin (for mirroring) and the table's sentence embeddings. The arrays are saved under
``<cache>/windows/<key>.npz`` (key: the corpus files, the window spec, the encoder, the cache
version) and reused; the voxels are computed by ``workers`` processes with a progress bar.

:class:`WindowBatches` draws batches from the arrays: the paraphrase per item and the mirror
coin from a numpy generator, motion normalized by the given statistics, voxels unpacked to
float32, mirrored items reflected exactly as ``corpus.windows.mirror_item`` does."""

from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import os
import tempfile
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from hsi_sim import paths
from hsi_sim import skeleton as sk
from hsi_sim.corpus.format import Corpus
from hsi_sim.corpus.windows import CorpusWindows, WindowSpec, contact_frames, facing_goals, swap_sides, window_index
from hsi_sim.errors import UserError

CACHE_VERSION = 1
_FIELDS = ("progress", "stage", "hand_goal", "has_hand_goal", "pelvis_goal", "has_pelvis_goal", "stage_end",
           "need_scene")


def is_lingo_release(folder: str | os.PathLike) -> bool:
    """A LINGO release folder (``human_joints_aligned.npy`` ...) rather than one of our corpora."""
    return (Path(folder) / "human_joints_aligned.npy").is_file()


def open_corpus(folder: str | os.PathLike) -> tuple[Corpus, dict | None]:
    """(corpus, occupancy grids by scene name or None) of our corpus folder or a LINGO release folder."""
    folder = Path(folder)
    if is_lingo_release(folder):
        from hsi_sim.corpus.lingo import load_lingo
        try:
            return load_lingo(folder)
        except ValueError as e:
            raise UserError(str(e)) from None
    if not (folder / "index.json").is_file():
        raise UserError(f"{folder} is not a corpus folder (no index.json) nor a LINGO release "
                        "(no human_joints_aligned.npy); build one with `hsi-sim corpus build`")
    return Corpus.load(folder), None


def _cache_key(folder: Path, spec: WindowSpec, encoder: str) -> str:
    h = hashlib.sha1()
    files = sorted(p for p in folder.rglob("*") if p.is_file()) if is_lingo_release(folder) \
        else [folder / "index.json", folder / "arrays.npz"]
    for p in files:
        st = p.stat()
        h.update(f"{p.relative_to(folder)}|{st.st_size}|{st.st_mtime_ns}".encode())
    if not is_lingo_release(folder):
        h.update((folder / "index.json").read_bytes())
    h.update(f"{CACHE_VERSION}|{encoder}|{spec}".encode())
    return h.hexdigest()[:16]


_WORKER: dict = {}


def _dataset(folder: str, spec: WindowSpec) -> CorpusWindows:
    corpus, grids = open_corpus(folder)
    if grids is None:
        return CorpusWindows(folder, spec, normalize=False, mirror=False)
    return CorpusWindows(corpus, spec, normalize=False, mirror=False, grids=grids)


def _init_worker(folder: str, spec: WindowSpec) -> None:
    torch.set_num_threads(1)
    _WORKER["ds"] = _dataset(folder, spec)


def _compute(rows: np.ndarray) -> dict[str, np.ndarray]:
    ds: CorpusWindows = _WORKER["ds"]
    out: dict[str, list] = {k: [] for k in ("motion", "voxels", *_FIELDS)}
    for i in rows:
        item = ds[int(i)]
        out["motion"].append(item["motion"].numpy())
        out["voxels"].append(np.packbits(item["voxels"].numpy().astype(bool).ravel()))
        for k in _FIELDS:
            out[k].append(item[k].numpy())
    return {k: np.stack(v) for k, v in out.items()}


def _text_table(corpus: Corpus) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray]:
    """(texts, segment offsets (S + 1,), text ids of the segments, swapped-twin id per text)."""
    texts: list[str] = []
    ids: dict[str, int] = {}

    def tid(t: str) -> int:
        if t not in ids:
            ids[t] = len(texts)
            texts.append(t)
        return ids[t]

    offsets, flat = [0], []
    for seg in corpus.segments:
        flat.extend(tid(t) for t in seg.texts)
        offsets.append(len(flat))
    swapped, i = [], 0
    while i < len(texts):  # twins may add texts, whose twins are already there
        swapped.append(tid(swap_sides(texts[i])))
        i += 1
    return texts, np.asarray(offsets, np.int64), np.asarray(flat, np.int64), np.asarray(swapped, np.int64)


def window_cache(folder: str | os.PathLike, stride: int, workers: int = 2, encoder: str = "minilm",
                 progress: bool = True, locomotion_goal: str = "stage") -> dict[str, np.ndarray]:
    """The cached arrays of corpus ``folder`` at window ``stride`` (built on first use)."""
    folder = Path(folder)
    open_corpus(folder) if not (folder / "index.json").is_file() else None  # a clear error for other folders
    spec = WindowSpec(stride=stride, locomotion_goal=locomotion_goal)
    key = _cache_key(folder, spec, encoder)
    out_dir = paths.cache_dir() / "windows"
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{key}.npz"
    if path.is_file():
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
        data["texts"] = json.loads(str(data.pop("texts_json")))
        return _with_labels(data, folder, spec)

    ds = _dataset(str(folder), spec)
    n = len(ds)
    if n == 0:
        raise UserError(f"corpus {folder} has no training window (sequences shorter than {spec.span} frames)")
    chunks = np.array_split(np.arange(n), max(1, n // 256))
    parts = []
    bar = tqdm(total=n, desc=f"windows of {folder.name}", unit="win", disable=not progress)
    if workers > 1:
        ctx = mp.get_context("spawn")
        with ctx.Pool(workers, initializer=_init_worker, initargs=(str(folder), spec)) as pool:
            for part in pool.imap(_compute, chunks):
                parts.append(part)
                bar.update(len(part["motion"]))
    else:
        _init_worker(str(folder), spec)
        for rows in chunks:
            parts.append(_compute(rows))
            bar.update(len(rows))
    bar.close()
    data = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    data["segment"] = ds.index[:, 2].copy()
    texts, offsets, flat, swapped = _text_table(ds.corpus)
    from hsi_sim.model.text import text_encoder
    data.update(text_offsets=offsets, text_ids=flat, text_swapped=swapped,
                embeddings=text_encoder(encoder).encode(texts).astype(np.float32))
    fd, tmp = tempfile.mkstemp(dir=out_dir, prefix=f".{key}.", suffix=".partial.npz")
    os.close(fd)
    np.savez(tmp, texts_json=np.asarray(json.dumps(texts)), **data)
    os.replace(tmp, path)
    data["texts"] = texts
    return _with_labels(data, folder, spec)


def _with_labels(data: dict, folder: Path, spec: WindowSpec) -> dict:
    corpus, _ = open_corpus(folder)
    index = window_index(corpus, spec)
    if len(index) != len(data["motion"]) or not np.array_equal(index[:, 2], data["segment"]):
        raise UserError(f"the window cache of {folder} does not match its corpus; delete "
                        f"{paths.cache_dir() / 'windows'} and train again")
    data["window_start"] = index[:, 1].copy()  # source frame of each window's first frame
    data["facing_goal"], data["has_facing_goal"] = facing_goals(corpus, index)
    data["contact_frame"], data["contact_hand"] = contact_frames(corpus, index, spec)
    return data


#: entries of a window cache that are tables (texts and their embeddings), not one row per window
_TABLES = ("texts", "text_offsets", "text_ids", "text_swapped", "embeddings")


def only_stages(data: dict, stage_kinds: list[str], stages: tuple[str, ...], folder: str | os.PathLike,
                motion_types: list[str] | None = None) -> dict:
    """The windows of cache ``data`` whose segment's stage kind (``stage_kinds``, one per segment
    of the corpus ``folder``) or motion type (``motion_types``, likewise) is one of ``stages``; all of
    them when ``stages`` is empty."""
    if not stages:
        return data
    keep = np.isin(np.asarray(stage_kinds)[data["segment"]], list(stages))
    if motion_types is not None:
        keep |= np.isin(np.asarray(motion_types)[data["segment"]], list(stages))
    if not keep.any():
        raise UserError(f"corpus {folder} has no window of the stage kind(s) or motion type(s) {', '.join(stages)}; "
                        f"train on a corpus that has them or drop train.stages")
    return {k: (v if k in _TABLES else v[keep]) for k, v in data.items()}


def inside_stages(data: dict, segment_ends: list[int], marked: list[bool], span: int) -> dict:
    """The windows of cache ``data`` less those of a ``marked`` segment whose frames run past its end
    (``window_start + span > end``: into the next stage). A generator trained so never sees, under a
    sit-down's text, the stand-up that follows it in the corpus; ``segment_ends`` and ``marked``: one
    per segment of the corpus."""
    seg = data["segment"]
    drop = (data["window_start"] + span > np.asarray(segment_ends)[seg]) & np.asarray(marked, bool)[seg]
    return {k: (v if k in _TABLES else v[~drop]) for k, v in data.items()} if drop.any() else data


def balanced_weights(segment: np.ndarray, motion_types: list[str], balance: float) -> np.ndarray | None:
    """Draw probabilities (N,) of windows whose segments are ``segment``: each window weighs
    n_type ** -balance, n_type the windows of its segment's motion type (0: None, uniform; 1: every
    motion type drawn equally often)."""
    if balance == 0:
        return None
    kinds = np.asarray(motion_types)[segment]
    _, inverse, counts = np.unique(kinds, return_inverse=True, return_counts=True)
    w = counts[inverse].astype(np.float64) ** -float(balance)
    return w / w.sum()


class WindowBatches:
    """Batches of cached windows as the model's inputs (see the module docstring)."""

    def __init__(self, data: dict[str, np.ndarray], stats: dict, mirror: bool = False, history: int = 2) -> None:
        self.data, self.mirror, self.history = data, mirror, int(history)
        self._cdf: np.ndarray | None = None
        self.mean = np.asarray(stats["mean"], np.float32)
        self.std = np.asarray(stats["std"], np.float32)
        self.n = len(data["motion"])
        self.cells = int(round((data["voxels"].shape[1] * 8 / 2) ** (1 / 3)))

    def __len__(self) -> int:
        return self.n

    def set_weights(self, weights: np.ndarray | None) -> None:
        """Draw :meth:`rows` with these probabilities (N,) instead of uniformly (None)."""
        self._cdf = None if weights is None else np.cumsum(np.asarray(weights, np.float64) / np.sum(weights))

    def rows(self, rng: np.random.Generator, count: int) -> np.ndarray:
        """``count`` window rows drawn with replacement: uniformly, or by :meth:`set_weights`."""
        if self._cdf is None:
            return rng.integers(0, self.n, count)
        return np.minimum(np.searchsorted(self._cdf, rng.random(count), side="right"), self.n - 1)

    def batch(self, rows: np.ndarray, rng: np.random.Generator) -> dict[str, torch.Tensor]:
        d, rows = self.data, np.asarray(rows, np.int64)
        b, n = len(rows), self.cells
        motion = (d["motion"][rows] - self.mean) / self.std
        voxels = np.unpackbits(d["voxels"][rows], axis=1).reshape(b, 2 * n, n, n).astype(np.float32)
        seg = d["segment"][rows]
        lo, hi = d["text_offsets"][seg], d["text_offsets"][seg + 1]
        text = d["text_ids"][lo + (rng.random(b) * (hi - lo)).astype(np.int64)]
        hand, pelvis = d["hand_goal"][rows].copy(), d["pelvis_goal"][rows].copy()
        facing = d["facing_goal"][rows].copy() if "facing_goal" in d else np.zeros((b, 2), np.float32)
        has_facing = d["has_facing_goal"][rows] if "has_facing_goal" in d else np.zeros(b, bool)
        hands = d["motion"][rows, self.history - 1][:, list(sk.INDEX_FINGERS)].copy()
        contact = d["contact_frame"][rows] if "contact_frame" in d else np.full(b, -1, np.int64)
        contact_hand = d["contact_hand"][rows].copy() if "contact_hand" in d else np.zeros(b, np.int64)
        flip = (rng.random(b) < 0.5) if self.mirror else np.zeros(b, bool)
        if flip.any():
            motion[flip] = motion[flip][:, :, list(sk.MIRROR)] * np.array([1.0, -1.0, 1.0], np.float32)
            voxels[flip] = voxels[flip][..., ::-1]
            hand[flip, 1] *= -1
            pelvis[flip, 1] *= -1
            facing[flip, 1] *= -1
            hands[flip] = hands[flip][:, ::-1] * np.array([1.0, -1.0, 1.0], np.float32)  # left <-> right, y -> -y
            contact_hand[flip] = 1 - contact_hand[flip]
            text[flip] = d["text_swapped"][text[flip]]
        return {
            "motion": torch.from_numpy(np.ascontiguousarray(motion, np.float32)).reshape(b, motion.shape[1], -1),
            "voxels": torch.from_numpy(np.ascontiguousarray(voxels)),
            "text": torch.from_numpy(d["embeddings"][text]),
            "text_id": torch.from_numpy(text),
            "progress": torch.from_numpy(d["progress"][rows].astype(np.int64)),
            "stage": torch.from_numpy(d["stage"][rows].astype(np.int64)),
            "hand_goal": torch.from_numpy(hand.astype(np.float32)),
            "has_hand_goal": torch.from_numpy(d["has_hand_goal"][rows].astype(bool)),
            "pelvis_goal": torch.from_numpy(pelvis.astype(np.float32)),
            "has_pelvis_goal": torch.from_numpy(d["has_pelvis_goal"][rows].astype(bool)),
            "facing_goal": torch.from_numpy(facing.astype(np.float32)),
            "has_facing_goal": torch.from_numpy(np.asarray(has_facing, bool)),
            "hands_now": torch.from_numpy(np.ascontiguousarray(hands, np.float32)),
            "contact_frame": torch.from_numpy(np.asarray(contact, np.int64)),
            "contact_hand": torch.from_numpy(np.asarray(contact_hand, np.int64)),
            "need_scene": torch.from_numpy(d["need_scene"][rows].astype(bool)),
            "stage_end": torch.from_numpy(d["stage_end"][rows].astype(np.float32)),
        }
