"""``hsi-sim corpus merge A B ... --out C``: one corpus that is the concatenation of others.

The sequences of A, then B, ...; each part's segments with their sequence indices shifted by the
sequences before it; the arrays concatenated in the same order (``Corpus.save``: the same on-disk
format, atomic writes). A sequence name already taken by an earlier part gets ``@<part folder>``
appended. The meta lists the parts (folder, counts, hours, split, seed, focus, licence) and joins
their licences. The parts must have this version's format and frame rate.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from hsi_sim.corpus.format import FORMAT_VERSION, FPS, Corpus
from hsi_sim.errors import InputError, MissingInput, UserError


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


def merge_corpora(parts: list[str | os.PathLike], out: str | os.PathLike) -> Corpus:
    """The corpora in the folders ``parts`` (two or more) concatenated, saved in ``out`` (see the
    module docstring); a UserError for a missing folder, a mismatched format or frame rate, or an
    ``out`` that is one of the parts."""
    folders, out = [Path(p) for p in parts], Path(out)
    if len(folders) < 2:
        raise UserError(f"corpus merge needs two or more corpora, got {len(folders)}")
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
        part = Corpus.load(f)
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
        listing.append(entry)
    splits = {e.get("split") for e in listing}
    merged.meta = {"split": splits.pop() if len(splits) == 1 else "mixed", "hours": round(merged.hours, 4),
                   "licence": "; ".join(licences), "parts": listing}
    try:
        merged.save(out)
    except OSError as exc:
        raise UserError(f"cannot write the merged corpus to {out} ({exc.strerror}); choose another --out") from exc
    return merged
