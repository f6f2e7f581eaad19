"""Resumable training state without pickles: tensors in safetensors, the rest in JSON.

``resume/state.safetensors`` holds ``model.*`` (the raw weights), ``ema.*`` and ``opt.<i>.<key>``
(AdamW's per-parameter tensors); ``resume/state.json`` the step, the optimizer's param groups
and the run's configs. Randomness is a function of (seed, step), so nothing else is needed to
continue a run exactly where it stopped."""

from __future__ import annotations

import json
from pathlib import Path

import torch

from hsi_sim.errors import UserError
from hsi_sim.model.checkpoint import atomic_save_tensors, atomic_write_text, read_tensors

STATE_VERSION = 1


def save_state(folder: Path, step: int, model: torch.nn.Module, ema: torch.nn.Module, opt: torch.optim.Optimizer,
               meta: dict) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    tensors = {f"model.{k}": v for k, v in model.state_dict().items()}
    tensors.update({f"ema.{k}": v for k, v in ema.state_dict().items()})
    sd = opt.state_dict()
    for i, st in sd["state"].items():
        for key, v in st.items():
            tensors[f"opt.{i}.{key}"] = v if torch.is_tensor(v) else torch.tensor(v)
    atomic_save_tensors(folder / "state.safetensors", tensors)
    atomic_write_text(folder / "state.json", json.dumps({"version": STATE_VERSION, "step": int(step),
                                                         "param_groups": sd["param_groups"], **meta}, indent=1))


def load_state(folder: Path, model: torch.nn.Module, ema: torch.nn.Module, opt: torch.optim.Optimizer) -> dict:
    """Restore the three objects in place; returns the JSON (with ``step``)."""
    path = folder / "state.json"
    try:
        meta = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise UserError(f"cannot resume from {path}: {e}; start again without --resume") from None
    if meta.get("version") != STATE_VERSION:
        raise UserError(f"{path} is training state version {meta.get('version')!r}, expected {STATE_VERSION}")
    tensors = read_tensors(folder / "state.safetensors")
    try:
        model.load_state_dict({k[6:]: v for k, v in tensors.items() if k.startswith("model.")})
        ema.load_state_dict({k[4:]: v for k, v in tensors.items() if k.startswith("ema.")})
        state: dict[int, dict] = {}
        for k, v in tensors.items():
            if k.startswith("opt."):
                _, i, key = k.split(".", 2)
                state.setdefault(int(i), {})[key] = v
        opt.load_state_dict({"state": state, "param_groups": meta["param_groups"]})
    except (RuntimeError, KeyError, ValueError) as e:
        raise UserError(f"the training state in {folder} does not fit this configuration ({str(e)[:160]}); "
                        "start again without --resume or with the config it was made with") from None
    return meta
