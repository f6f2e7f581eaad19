"""Checkpoints: weights as safetensors, everything else as JSON; nothing is ever unpickled.

A policy folder holds, per network ``KIND`` (generator or scheduler), ``KIND.safetensors`` (the
EMA weights, float32) and ``KIND.json``: ``format_version``, ``kind``, ``config`` (the network's
dataclass), ``stats`` (the motion normalization mean / std (28, 3) in metres) and ``info``
(training facts). Loading checks the version, the kind, the config fields and every tensor's
name and shape, and turns a corrupt, truncated or mismatched file into a one-line
:class:`UserError`. Writes are atomic (temporary file, then rename).

``policy.json`` (optional, :func:`read_routes`) routes stage kinds to generators of their own in
sub-folders (``hsi_sim.rollout.policy``)."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from hsi_sim.errors import UserError
from hsi_sim.model.config import GeneratorConfig, SchedulerConfig, from_dict, to_dict
from hsi_sim.vocabulary.stages import STAGES, routable

FORMAT_VERSION = 1
KINDS = {"generator": GeneratorConfig, "scheduler": SchedulerConfig}
ROUTES = "policy.json"  # optional: stage kind -> the sub-folder of its own generator; progress caps


def atomic_write_text(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".partial")
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.replace(tmp, path)


def atomic_save_tensors(path: Path, tensors: dict[str, torch.Tensor], metadata: dict[str, str] | None = None) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".partial")
    os.close(fd)
    try:
        save_file({k: v.detach().contiguous().cpu() for k, v in tensors.items()}, tmp, metadata=metadata)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def read_tensors(path: Path) -> dict[str, torch.Tensor]:
    """All tensors of a safetensors file, or a UserError naming the file."""
    if not path.is_file():
        raise UserError(f"missing checkpoint file {path}")
    try:
        return load_file(str(path))
    except (SafetensorError, OSError, ValueError, RuntimeError) as e:
        raise UserError(f"{path} is not a readable safetensors file ({str(e).splitlines()[0][:120]}); "
                        "retrain it or copy it again") from None


def save_network(folder: str | os.PathLike, kind: str, module: torch.nn.Module, config, stats: dict,
                 info: dict | None = None) -> Path:
    """Write ``folder/KIND.safetensors`` and ``folder/KIND.json``; returns the JSON path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    atomic_save_tensors(folder / f"{kind}.safetensors", {k: v.float() for k, v in module.state_dict().items()})
    meta = {"format_version": FORMAT_VERSION, "kind": kind, "config": to_dict(config),
            "stats": {"mean": np.asarray(stats["mean"]).tolist(), "std": np.asarray(stats["std"]).tolist()},
            "info": info or {}}
    atomic_write_text(folder / f"{kind}.json", json.dumps(meta, indent=1))
    return folder / f"{kind}.json"


def read_meta(folder: str | os.PathLike, kind: str) -> dict:
    """The JSON half of a checkpoint, validated; config as its dataclass, stats as float64 arrays."""
    path = Path(folder) / f"{kind}.json"
    if not path.is_file():
        raise UserError(f"no {kind} in {folder}: {path.name} is missing (train one with `hsi-sim train {kind}`)")
    try:
        meta = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise UserError(f"{path} is not valid JSON ({e}); the checkpoint is damaged") from None
    if meta.get("format_version") != FORMAT_VERSION:
        raise UserError(f"{path} has checkpoint format {meta.get('format_version')!r}, this version reads "
                        f"{FORMAT_VERSION}; retrain or use the matching hsi-sim")
    if meta.get("kind") != kind:
        raise UserError(f"{path} holds a {meta.get('kind')!r}, not a {kind}")
    try:
        meta["config"] = from_dict(KINDS[kind], meta["config"])
        meta["stats"] = {k: np.asarray(meta["stats"][k], np.float64).reshape(28, 3) for k in ("mean", "std")}
    except (KeyError, TypeError, ValueError) as e:
        raise UserError(f"{path}: config or stats are malformed ({e})") from None
    if not all(np.isfinite(v).all() for v in meta["stats"].values()) or not (meta["stats"]["std"] > 0).all():
        raise UserError(f"{path}: the motion stats (mean, std) hold NaN, infinite or non-positive values; "
                        "the checkpoint is damaged: retrain it or copy it again")
    return meta


def load_weights(module: torch.nn.Module, path: Path) -> None:
    """Load ``path`` into ``module`` strictly: same names, same shapes, or a UserError."""
    tensors = read_tensors(path)
    own = module.state_dict()
    missing, extra = sorted(set(own) - set(tensors)), sorted(set(tensors) - set(own))
    if missing or extra:
        raise UserError(f"{path} does not match its config: missing {missing[:3]}, unexpected {extra[:3]}")
    for k, v in tensors.items():
        if v.shape != own[k].shape:
            raise UserError(f"{path}: tensor {k} has shape {tuple(v.shape)}, the config expects {tuple(own[k].shape)}")
        if v.is_floating_point() and not bool(torch.isfinite(v).all()):
            raise UserError(f"{path}: tensor {k} holds {int((~torch.isfinite(v)).sum())} NaN or infinite weights; "
                            "the checkpoint is damaged: retrain it or copy it again")
    module.load_state_dict(tensors)


def warm_start(module: torch.nn.Module, path: Path) -> dict[str, list[str]]:
    """Start ``module`` from another network's weights (fine-tuning after a change of inputs).

    A tensor of the same name and shape is copied; a weight whose input width grew (same leading
    dims, more columns: a Linear given new input features) gets the old columns and zeros in the new
    ones, so the network computes what the old one did until training uses the new inputs; anything
    else keeps its fresh initialization (a UserError when that is half of the tensors or more: not
    the same network). Returns the names per outcome: copied, widened, fresh."""
    tensors = read_tensors(path)
    own = module.state_dict()
    out: dict[str, list[str]] = {"copied": [], "widened": [], "fresh": []}
    with torch.no_grad():
        for name, mine in own.items():
            old = tensors.get(name)
            if old is not None and old.shape == mine.shape:
                mine.copy_(old)
                out["copied"].append(name)
            elif (old is not None and old.dim() == mine.dim() == 2 and old.shape[0] == mine.shape[0]
                  and old.shape[1] < mine.shape[1]):
                mine.zero_()
                mine[:, : old.shape[1]] = old
                out["widened"].append(name)
            else:
                out["fresh"].append(name)
    if 2 * (len(out["copied"]) + len(out["widened"])) < len(own):
        raise UserError(f"{path} matches only {len(out['copied']) + len(out['widened'])} of this network's "
                        f"{len(own)} tensors: it is not a warm start for it (another size?)")
    return out


def load_network(folder: str | os.PathLike, kind: str, build) -> tuple[torch.nn.Module, dict]:
    """(module with its weights in eval mode, meta) for ``build(config) -> module``."""
    meta = read_meta(folder, kind)
    module = build(meta["config"])
    load_weights(module, Path(folder) / f"{kind}.safetensors")
    return module.eval(), meta


def _policy_json(folder: Path) -> dict:
    """``folder``'s ``policy.json`` as a dict ({} without it); a damaged one is a UserError."""
    path = folder / ROUTES
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text())
        if not isinstance(data, dict):
            raise ValueError("not a JSON object")
    except (OSError, ValueError) as e:
        raise UserError(f"{path} is damaged ({e}); write it again with `hsi-sim policy route`") from None
    return data


def write_policy_json(folder: str | os.PathLike, **entries) -> None:
    """Set (or, with None, remove) top-level entries of ``folder``'s ``policy.json``, keeping the
    others; written atomically, removed when nothing is left."""
    folder = Path(folder)
    data = _policy_json(folder)
    for key, value in entries.items():
        if value:
            data[key] = value
        else:
            data.pop(key, None)
    if data:
        atomic_write_text(folder / ROUTES, json.dumps(data, indent=1) + "\n")
    elif (folder / ROUTES).is_file():
        (folder / ROUTES).unlink()


def read_progress_caps(folder: str | os.PathLike) -> dict[str, int]:
    """``policy.json``'s ``progress_caps`` of ``folder``: motion type -> the largest progress (30 fps frames
    from the stage's start) its generator is given (``RolloutEngine.model_progress``), {} without them."""
    folder = Path(folder)
    caps = _policy_json(folder).get("progress_caps", {})
    path = folder / ROUTES
    if not isinstance(caps, dict) or not all(isinstance(v, int) and not isinstance(v, bool) and v > 0
                                             for v in caps.values()):
        raise UserError(f"{path}: progress_caps must map motion types to whole frame counts > 0; fix or remove it")
    unknown = [k for k in caps if not routable(k) or k in STAGES]
    if unknown:
        raise UserError(f"{path}: progress_caps names {', '.join(map(repr, unknown))}, not a motion type; fix or remove it")
    return dict(caps)


def read_routes(folder: str | os.PathLike) -> dict[str, Path]:
    """``policy.json``'s generator routes of ``folder``: stage kind or motion type -> generator folder
    (inside ``folder``; "." is the folder's own generator, for a motion type whose stage kind is routed
    elsewhere); {} without the file. A route of an unknown key or outside the folder is a UserError."""
    folder = Path(folder)
    path = folder / ROUTES
    routes = _policy_json(folder).get("stage_generators", {})
    if not isinstance(routes, dict) or not all(isinstance(v, str) for v in routes.values()):
        raise UserError(f"{path} is damaged (stage_generators must map stage kinds or motion types to folder "
                        "names); write it again with `hsi-sim policy route`")
    out = {}
    for kind, sub in routes.items():
        if not routable(kind):
            raise UserError(f"{path} routes {kind!r}, which is neither a stage kind ({', '.join(STAGES)}) nor a "
                            "motion type; fix or remove it")
        target = (folder / sub).resolve()
        if not target.is_relative_to(folder.resolve()):
            raise UserError(f"{path} routes {kind} to {sub!r}, outside the policy folder; a policy folder must hold "
                            "its generators (use `hsi-sim policy route`, which copies them in)")
        out[kind] = folder / sub if sub != "." else folder
    return out
