"""Train a policy folder end to end: caches, statistics, the task, the loop, the model card.

``train_policy("generator" | "scheduler", corpus, eval_corpus, out, ...)`` is what
``hsi-sim train`` calls. The motion statistics come from the training corpus's windows
(``corpus.windows.compute_stats``) and are stored with the weights; a resumed run reuses the
stored ones."""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
import torch

from hsi_sim.corpus.format import Corpus
from hsi_sim.corpus.windows import WindowSpec, compute_stats
from hsi_sim.errors import UserError
from hsi_sim.model.checkpoint import read_meta
from hsi_sim.model.config import load_config, to_dict
from hsi_sim.train.loop import RunResult, distributed, train
from hsi_sim.train.model_card import write_model_card
from hsi_sim.train.tasks import GeneratorTask, SchedulerTask
from hsi_sim.train.window_cache import (WindowBatches, balanced_weights, inside_stages, only_stages, open_corpus,
                                         window_cache)

KINDS = ("generator", "scheduler")
START_POSE = "start_pose.json"


def write_start_pose(corpus: Corpus, out: str | os.PathLike) -> Path:
    """``out/start_pose.json``: the corpus's first frame (a relaxed standing pose (28, 3), m) in its
    canonical frame (pelvis over the origin, heading 0): the pose a rollout starts from."""
    from hsi_sim import skeleton as sk
    from hsi_sim.model.checkpoint import atomic_write_text
    first = corpus.sequences[0].joints[:1].astype(np.float64)
    canonical, _, _ = sk.canonicalize(first[None])
    path = Path(out) / START_POSE
    atomic_write_text(path, json.dumps({"joints": np.round(canonical[0, 0], 5).tolist(),
                                        "source": "first frame of the training corpus, canonical"}))
    return path


def train_policy(kind: str, corpus: str | os.PathLike, eval_corpus: str | os.PathLike, out: str | os.PathLike,
                 preset: str = "default", config_file: str | None = None, resume: bool = False,
                 steps: int | None = None, max_hours: float | None = None, workers: int = 2,
                 command: str | None = None, progress: bool = True,
                 init: str | os.PathLike | None = None) -> RunResult:
    if kind not in KINDS:
        raise UserError(f"unknown network {kind!r}; train one of: {', '.join(KINDS)}")
    corpus, eval_corpus, out = Path(corpus), Path(eval_corpus), Path(out)
    init_file = None
    if init is not None:
        init_file = Path(init) / f"{kind}.safetensors"
        if not init_file.is_file():
            raise UserError(f"--init {init}: no {init_file.name} there; give a policy folder with a trained {kind}")
    train_corpus, _ = open_corpus(corpus)  # our corpus or a LINGO release; a clear error otherwise
    val_corpus, _ = open_corpus(eval_corpus)
    cfgs = load_config(preset, config_file)
    tcfg = cfgs["train"]
    if steps is not None or max_hours is not None:
        from dataclasses import replace
        tcfg = replace(tcfg, **({"steps": steps} if steps is not None else {}),
                       **({"max_hours": max_hours} if max_hours is not None else {}))
    net_cfg = cfgs[kind]
    torch.set_num_threads(max(1, os.cpu_count() or 1))
    t0 = time.time()
    rank, world = distributed()
    if world > 1 and rank != 0:  # under torchrun the first process builds the caches, the others read them
        torch.distributed.barrier()
    goal = getattr(net_cfg, "locomotion_goal", "stage")
    train_data = window_cache(corpus, tcfg.window_stride, workers, net_cfg.text_encoder, progress and rank == 0, goal)
    val_data = window_cache(eval_corpus, tcfg.eval_stride, workers, net_cfg.text_encoder, progress and rank == 0, goal)
    if world > 1 and rank == 0:
        torch.distributed.barrier()
    train_data = only_stages(train_data, [seg.stage for seg in train_corpus.segments], tcfg.stages, corpus,
                             [seg.motion_type for seg in train_corpus.segments])
    val_data = only_stages(val_data, [seg.stage for seg in val_corpus.segments], tcfg.stages, eval_corpus,
                           [seg.motion_type for seg in val_corpus.segments])
    if tcfg.inside_stage:
        def inside(data: dict, c) -> dict:
            marked = [seg.stage in tcfg.inside_stage or seg.motion_type in tcfg.inside_stage for seg in c.segments]
            return inside_stages(data, [seg.end for seg in c.segments], marked, WindowSpec().span)
        train_data, val_data = inside(train_data, train_corpus), inside(val_data, val_corpus)
    if resume and (out / f"{kind}.json").is_file():
        stats = read_meta(out, kind)["stats"]
    elif init is not None:  # the weights expect the statistics they were trained with
        stats = read_meta(init, kind)["stats"]
    else:
        stats = compute_stats(train_corpus, WindowSpec(stride=tcfg.window_stride))
    if kind == "generator":
        task = GeneratorTask(net_cfg, tcfg.velocity_loss, tcfg.contact_loss, tcfg.bone_loss, stats)
    else:
        pos = float(train_data["stage_end"].mean())
        task = SchedulerTask(net_cfg, pos_weight=(1 - pos) / max(pos, 1e-6))
    info = {"corpus": str(corpus), "eval_corpus": str(eval_corpus), "preset": preset, "config_file": config_file,
            "command": command or " ".join(sys.argv), "train_windows": int(len(train_data["motion"])),
            "eval_windows": int(len(val_data["motion"])), "corpus_hours": train_corpus.hours,
            "parameters": int(sum(p.numel() for p in task.build().parameters())),
            "machine": f"{platform.machine()}, {os.cpu_count()} CPU cores"
                       + (f", {torch.cuda.get_device_name(0)}" if torch.cuda.is_available() else ""),
            "torch": torch.__version__, "cache_seconds": round(time.time() - t0, 1),
            **({"init": str(init)} if init is not None else {})}
    out.mkdir(parents=True, exist_ok=True)
    if rank == 0 and not (out / START_POSE).is_file():
        write_start_pose(train_corpus, out)
    history = getattr(net_cfg, "history", 2)
    train_batches = WindowBatches(train_data, stats, mirror=tcfg.mirror, history=history)
    val_batches = WindowBatches(val_data, stats, mirror=False, history=history)
    train_batches.set_weights(balanced_weights(train_data["segment"], [seg.motion_type for seg in train_corpus.segments],
                                               tcfg.balance))

    def card(step: int, seconds: float, validation: dict) -> None:
        write_model_card(out)

    return train(task, train_batches, val_batches, stats, out, tcfg, resume, info, progress, on_checkpoint=card,
                 init=init_file)
