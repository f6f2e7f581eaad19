"""``hsi-sim corpus merge A B ... --out C``: one corpus that is the concatenation of others.

The sequences of A, then B, ...; each part's segments with their sequence indices shifted by the
sequences before it; the arrays concatenated in the same order (``Corpus.save``: the same on-disk
format, atomic writes). A sequence name already taken by an earlier part gets ``@<part folder>``
appended. The meta lists the parts (folder, counts, hours, split, seed, focus, licence) and joins
their licences. The parts must have this version's format and frame rate.

``cut_before`` ("MOTION" or "MOTION@CATEGORY", ``--cut-before``) drops what an older synthesizer made
wrong from the parts: each sequence ends where its first segment of that motion type (on an object of
that category: the object's name less its ``_K`` suffix, e.g. ``lie_down@sofa``) starts, with that
segment and every later one; a sequence left shorter than ``MIN_FRAMES`` goes. The meta counts what
was cut.
"""

from __future__ import annotations

import json
import os
from dataclasses import replace
from pathlib import Path

from hsi_sim.corpus.format import FORMAT_VERSION, FPS, Corpus
from hsi_sim.errors import InputError, MissingInput, UserError

#: a sequence cut shorter than this (frames, 2 s) is dropped: too short for the training windows' span
MIN_FRAMES = 60


def _header(folder: Path) -> tuple[object, object]:
    """(format_version, fps) of the corpus in ``folder``, from its index.json."""
    if not folder.is_dir():
        raise MissingInput(f"no corpus folder {folder}")
    index = folder / "index.json"
    if not index.is_file() or not (folder / "arrays.npz").is_file():
        raise MissingInput(f"{folder} is not a corpus (needs index.json and arrays.npz); build one with hsi-sim corpus build")
    try:
        head = json.loads(index.read_text())
    except (OSError, ValueError) as e:
        raise InputError(f"corpus {folder} is damaged ({type(e).__name__}); rebuild it with hsi-sim corpus build") from None
    if not isinstance(head, dict):
        raise InputError(f"corpus {folder} is damaged (index.json is not an object); rebuild it with hsi-sim corpus build")
    return head.get("format_version"), head.get("fps")


def _cuts(segments: list, motion: str, category: str | None) -> dict[int, int]:
    """sequence -> the start frame of its first segment of ``motion`` (on an object of ``category``)."""
    out: dict[int, int] = {}
    for seg in segments:
        if seg.motion_type != motion or (category is not None and (seg.object or "").rsplit("_", 1)[0] != category):
            continue
        out[seg.sequence] = min(out.get(seg.sequence, seg.start), seg.start)
    return out


def cut_corpus(part: Corpus, cut_before: str) -> tuple[Corpus, dict]:
    """``part`` with each sequence ended before its first ``cut_before`` segment (module docstring);
    the counts of what was cut."""
    motion, _, category = cut_before.partition("@")
    cuts = _cuts(part.segments, motion, category or None)
    keep, remap, dropped = [], {}, 0
    for i, seq in enumerate(part.sequences):
        end = cuts.get(i, seq.frames)
        if end < MIN_FRAMES:
            dropped += 1
            continue
        remap[i] = len(keep)
        keep.append(seq if end == seq.frames else replace(
            seq, joints=seq.joints[:end], object_pose=None if seq.object_pose is None else seq.object_pose[:end]))
    segments = []
    for seg in part.segments:
        if seg.sequence in remap and seg.end <= cuts.get(seg.sequence, seg.end):
            seg.sequence = remap[seg.sequence]
            segments.append(seg)
    counts = {"cut_before": cut_before, "sequences_cut": len(cuts), "sequences_dropped": dropped,
              "segments_dropped": len(part.segments) - len(segments)}
    return Corpus(keep, segments, part.meta), counts


def merge_corpora(parts: list[str | os.PathLike], out: str | os.PathLike, cut_before: str | None = None) -> Corpus:
    """The corpora in the folders ``parts`` (two or more) concatenated, saved in ``out`` (see the
    module docstring; ``cut_before``: what is cut from each part first); a UserError for a missing
    folder, a mismatched format or frame rate, or an ``out`` that is one of the parts."""
    folders, out = [Path(p) for p in parts], Path(out)
    if len(folders) < 2:
        raise UserError(f"corpus merge needs two or more corpora, got {len(folders)}")
    if cut_before is not None and not cut_before.partition("@")[0]:
        raise UserError(f"--cut-before {cut_before!r} names no motion type; give MOTION or MOTION@CATEGORY, "
                        "e.g. lie_down@sofa")
    heads = [_header(f) for f in folders]
    for f, (version, fps) in zip(folders, heads):
        if version != FORMAT_VERSION:
            raise InputError(f"cannot merge {f}: it has corpus format {version}, this version reads {FORMAT_VERSION} "
                             "(rebuild it with hsi-sim corpus build)")
        if fps != FPS:
            raise InputError(f"cannot merge {f}: it is at {fps} fps, corpora here are {FPS:g} fps")
    if out.exists() and any(out.resolve() == f.resolve() for f in folders):
        raise UserError(f"--out {out} is one of the corpora merged; choose a new folder")
    merged = Corpus()
    names: set[str] = set()
    listing, licences = [], []
    for f in folders:
        part, cut = Corpus.load(f), None
        if cut_before is not None:
            part, cut = cut_corpus(part, cut_before)
        shift = len(merged.sequences)
        for seq in part.sequences:
            name, k = seq.name, 1
            while name in names:
                name = f"{seq.name}@{f.name}" + (f"_{k}" if k > 1 else "")
                k += 1
            names.add(name)
            seq.name = name
        for seg in part.segments:
            seg.sequence += shift
        merged.sequences += part.sequences
        merged.segments += part.segments
        licence = part.meta.get("licence")
        if licence and licence not in licences:
            licences.append(licence)
        entry = {"folder": str(f), "sequences": len(part.sequences), "segments": len(part.segments),
                 "hours": round(part.hours, 4), "first_sequence": shift}
        entry.update({k: part.meta[k] for k in ("split", "seed", "focus", "licence") if k in part.meta})
        if cut is not None:
            entry["cut"] = cut
        listing.append(entry)
    splits = {e.get("split") for e in listing}
    merged.meta = {"split": splits.pop() if len(splits) == 1 else "mixed", "hours": round(merged.hours, 4),
                   "licence": "; ".join(licences), "parts": listing}
    try:
        merged.save(out)
    except OSError as exc:
        raise UserError(f"cannot write the merged corpus to {out} ({exc.strerror}); choose another --out") from exc
    return merged
