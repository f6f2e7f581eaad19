"""The training loop shared by both networks: AdamW, warm-up + cosine LR, EMA, validation,
checkpoints that resume exactly, a wall-clock budget, Ctrl-C / SIGTERM safety, optional torchrun DDP.

Randomness is a pure function of (seed, step): the batch rows and paraphrases come from
``np.random.default_rng([seed, step])``, the noise from a torch generator seeded with the same
pair, dropout from ``torch.manual_seed``; so a resumed run continues the same sequence.

Output folder: ``KIND.safetensors`` + ``KIND.json`` (EMA weights, the policy), ``KIND_log.jsonl``
(one JSON line per log / validation), ``resume/KIND/state.*`` (raw weights, EMA, optimizer, step).
``init``: a network's safetensors file to start from (``checkpoint.warm_start``) when not resuming."""

from __future__ import annotations

import copy
import json
import math
import os
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from hsi_sim.model.checkpoint import save_network, warm_start
from hsi_sim.model.config import TrainConfig, to_dict
from hsi_sim.train.state import load_state, save_state
from hsi_sim.train.window_cache import WindowBatches


@dataclass
class RunResult:
    step: int
    finished: bool
    seconds: float
    validation: dict = field(default_factory=dict)
    history: list = field(default_factory=list)


def learning_rate(step: int, cfg: TrainConfig) -> float:
    """Linear warm-up to ``lr`` over ``warmup`` steps, then cosine decay to lr / 10 at ``steps``."""
    if step < cfg.warmup:
        return cfg.lr * (step + 1) / cfg.warmup
    frac = min(1.0, (step - cfg.warmup) / max(1, cfg.steps - cfg.warmup))
    return cfg.lr * (0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * frac)))


def distributed() -> tuple[int, int]:
    """(rank, world size); initializes the process group under torchrun."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return 0, 1
    import torch.distributed as dist
    if not dist.is_initialized():
        dist.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    return dist.get_rank(), world


def _stop_on_sigterm():
    """SIGTERM (a job scheduler, `kill`) stops training like Ctrl-C: checkpoint, then exit. Returns
    the previous handler (None off the main thread, where handlers cannot be set)."""
    def handler(signum, frame):
        raise KeyboardInterrupt
    try:
        return signal.signal(signal.SIGTERM, handler)
    except ValueError:
        return None


def _to(batch: dict, device: torch.device) -> dict:
    return {k: v.to(device, non_blocking=True) if torch.is_tensor(v) else v for k, v in batch.items()}


def train(task, train: WindowBatches, val: WindowBatches, stats: dict, out: str | os.PathLike, cfg: TrainConfig,
          resume: bool = False, info: dict | None = None, progress: bool = True,
          on_checkpoint=None, init: Path | None = None) -> RunResult:
    """Train ``task``'s network on ``train`` batches; see the module docstring."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rank, world = distributed()
    device = torch.device(f"cuda:{int(os.environ.get('LOCAL_RANK', 0))}" if torch.cuda.is_available() else "cpu")
    torch.manual_seed(cfg.seed)
    model = task.build().to(device)
    resume_dir = out / "resume"
    resuming = resume and (resume_dir / task.kind / "state.json").is_file()
    if init is not None and not resuming:
        started = warm_start(model, Path(init))
        if info is not None:
            info = {**info, "init": str(init), "init_widened": started["widened"], "init_fresh": started["fresh"]}
    ema = copy.deepcopy(model).eval()
    for p in ema.parameters():
        p.requires_grad_(False)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    step, spent = 0, 0.0
    if resuming:
        meta = load_state(resume_dir / task.kind, model, ema, opt)
        step, spent = int(meta["step"]), float(meta.get("seconds", 0.0))
    net = model
    if world > 1:
        net = torch.nn.parallel.DistributedDataParallel(model, device_ids=[device.index] if device.type == "cuda" else None)
    log_path = out / f"{task.kind}_log.jsonl"
    history: list[dict] = []
    validation: dict = {}
    start_wall = time.time()

    def checkpoint() -> None:
        nonlocal validation
        if rank != 0:
            return
        validation = task.validate(ema, val, stats)
        seconds = spent + time.time() - start_wall
        record = {"step": step, "seconds": round(seconds, 1), **validation}
        history.append(record)
        with open(log_path, "a") as f:
            f.write(json.dumps({"kind": "validation", **record}) + "\n")
        save_network(out, task.kind, ema, task.cfg, stats,
                     {**(info or {}), "step": step, "seconds": round(seconds, 1), "validation": validation,
                      "train": to_dict(cfg)})
        save_state(resume_dir / task.kind, step, model, ema, opt, {"seconds": seconds})
        if on_checkpoint is not None:
            on_checkpoint(step, seconds, validation)

    bar = tqdm(total=cfg.steps, initial=step, desc=f"train {task.kind}", unit="step", disable=not progress or rank)
    previous = _stop_on_sigterm()
    model.train()
    finished = step >= cfg.steps
    try:
        while step < cfg.steps:
            if cfg.max_hours and time.time() - start_wall > cfg.max_hours * 3600:
                break
            rng = np.random.default_rng([cfg.seed, step])
            rows = train.rows(rng, cfg.batch * world)[rank::world]
            batch = _to(train.batch(rows, rng), device)
            gen = torch.Generator().manual_seed(cfg.seed * 1_000_003 + step)
            torch.manual_seed(cfg.seed * 7919 + step)
            for g in opt.param_groups:
                g["lr"] = learning_rate(step, cfg)
            loss = task.loss(net, batch, gen)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
            opt.step()
            decay = min(cfg.ema, (1 + step) / (10 + step))
            with torch.no_grad():
                for pe, pm in zip(ema.parameters(), model.parameters()):
                    pe.lerp_(pm, 1 - decay)
                for be, bm in zip(ema.buffers(), model.buffers()):
                    be.copy_(bm)
            step += 1
            bar.update(1)
            if step % 25 == 0:
                bar.set_postfix(loss=f"{loss.item():.4f}")
                if rank == 0:
                    with open(log_path, "a") as f:
                        f.write(json.dumps({"kind": "train", "step": step, "loss": loss.item(),
                                            "lr": learning_rate(step - 1, cfg)}) + "\n")
            if step % cfg.checkpoint_every == 0 or step == cfg.steps:
                checkpoint()
        finished = step >= cfg.steps
        if not finished or not history or history[-1]["step"] != step:
            checkpoint()
    except KeyboardInterrupt:
        checkpoint()
        raise
    finally:
        bar.close()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    return RunResult(step, finished, spent + time.time() - start_wall, validation, history)
