"""A policy folder as the rollout uses it: the generator(s) and the stage scheduler, loaded together.

``policies/NAME/`` holds ``generator.*`` and ``scheduler.*`` (``hsi_sim.model.checkpoint``). Both
must share the text encoder and the window length; a folder without a scheduler still rolls out,
with stages ended by their goals and the length guard only.

A folder may also route stage kinds to generators of their own (``policy.json``:
``{"stage_generators": {"locomotion": "stages/locomotion", "turn": "."}}``, each a sub-folder with
``generator.*``, "." the folder's own): the rollout samples a window of that kind from that generator
and every other window from the folder's own. A motion type's route overrides its stage kind's (above:
walks from ``stages/locomotion``, turns on the spot from the folder's own generator). All must share the window layout (frames, history, fps, joints) and
the text encoder, since each one's history is the other's output. :func:`route_stage` writes a route.

``policy.json`` may also cap the progress its generators are given per motion type
(``{"progress_caps": {"sit_down": 126}}``: the largest at which 3 in 4 of the generator's training
windows of that type still end inside their segment; ``RolloutEngine.model_progress``)."""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from hsi_sim import paths
from hsi_sim.errors import UserError
from hsi_sim.model.checkpoint import ROUTES, load_network, read_progress_caps, read_routes, write_policy_json
from hsi_sim.model.generator import MotionGenerator
from hsi_sim.model.stage_scheduler import StageScheduler
from hsi_sim.model.text import TextEncoder, text_encoder
from hsi_sim.vocabulary.stages import STAGES, routable

DEFAULT_POLICY = "default"
GENERATOR_FILES = ("generator.json", "generator.safetensors")
#: what the window layout is made of: generators that differ in these cannot hand windows to each other
LAYOUT = ("frames", "history", "fps", "joints", "text_encoder")


@dataclass
class Policy:
    folder: Path
    generator: MotionGenerator
    scheduler: StageScheduler | None
    scheduler_stats: dict | None
    text: TextEncoder
    start_pose: np.ndarray  # (28, 3) canonical standing pose the rollout starts from
    #: stage kind or motion type -> the generator its windows come from (``policy.json``); others: ``generator``
    stage_generators: dict[str, MotionGenerator] = field(default_factory=dict)
    #: motion type -> the largest progress its generator is given (``policy.json``, ``RolloutEngine.model_progress``)
    progress_caps: dict[str, int] = field(default_factory=dict)

    def generator_for(self, stage_kind: str, motion_type: str | None = None) -> MotionGenerator:
        """The generator that samples windows of ``stage_kind``: the motion type's route first (a turn on
        the spot routed apart from the walks), then the stage kind's, else the folder's own."""
        if motion_type is not None and motion_type in self.stage_generators:
            return self.stage_generators[motion_type]
        return self.stage_generators.get(stage_kind, self.generator)

    @property
    def generators(self) -> list[MotionGenerator]:
        """Every distinct generator of the policy, the folder's own first."""
        out = [self.generator]
        for g in self.stage_generators.values():
            if all(g is not o for o in out):
                out.append(g)
        return out

    @property
    def threshold(self) -> float:
        return self.scheduler.cfg.threshold if self.scheduler is not None else 1.0

    def stage_end_probability(self, window: np.ndarray, text: np.ndarray, progress: int) -> float:
        """p(stage ends) for a canonical window (W, 28, 3) m, a text embedding, the progress frame."""
        if self.scheduler is None:
            return 0.0
        mean, std = self.scheduler_stats["mean"], self.scheduler_stats["std"]
        x = torch.as_tensor(((window - mean) / std).reshape(1, len(window), -1), dtype=torch.float32)
        return float(self.scheduler.probability(x, torch.as_tensor(text[None]), torch.tensor([progress]))[0])


def resolve_policy(name_or_path: str | os.PathLike | None) -> Path:
    """A folder path, or a name under ``policies/`` (default ``policies/default``)."""
    p = Path(name_or_path) if name_or_path else paths.policies_dir() / DEFAULT_POLICY
    if not p.is_dir() and not p.is_absolute() and (paths.policies_dir() / p).is_dir():
        p = paths.policies_dir() / p
    if not (p / "generator.json").is_file():
        raise UserError(f"no trained policy in {p} (generator.json missing); train one with `hsi-sim train generator "
                        f"--out {p}` or pass --policy")
    return p


def route_stage(folder: str | os.PathLike, stage_kind: str, source: str | os.PathLike | None,
                inherit: bool = False) -> Path | None:
    """Route the windows of ``stage_kind`` (a stage kind, or a motion type: its route overrides its stage
    kind's) of the policy in ``folder`` to the generator of the policy folder ``source`` (its
    ``generator.*`` copied into ``folder/stages/KEY``), or to the folder's own generator (``source``
    None: a stage kind's route is removed, a motion type's is written as "."; ``inherit``: a motion
    type's route is removed, so it follows its stage kind's). A ``source`` inside ``folder`` (e.g.
    ``folder/stages/lie_down``, another key's generator) is shared, not copied; a folder that other keys
    share is neither replaced nor removed (a UserError says which keys to route first). Checks the
    layouts match; writes ``policy.json`` atomically."""
    folder = resolve_policy(folder)
    if not routable(stage_kind):
        raise UserError(f"{stage_kind!r} is not a stage kind ({', '.join(STAGES)}) or a motion type; choose one of "
                        "those")
    routes = {k: (str(v.relative_to(folder)) if v != folder else ".") for k, v in read_routes(folder).items()}
    target = folder / "stages" / stage_kind
    src = None if source is None else resolve_policy(source)
    inside = src is not None and src.resolve() != folder.resolve() and src.resolve().is_relative_to(folder.resolve())
    sharing = [k for k, v in routes.items() if k != stage_kind and (folder / v).resolve() == target.resolve()]
    if sharing and not inside:
        raise UserError(f"{target} also takes the {', '.join(sharing)} windows; route "
                        f"{' and '.join(sharing)} elsewhere first")
    if source is None:
        routes.pop(stage_kind, None)
        if stage_kind not in STAGES and not inherit:
            routes[stage_kind] = "."
        if target.is_dir():
            shutil.rmtree(target)
    elif inside:  # a generator the folder already holds (another route's): shared, not copied
        routes[stage_kind] = str(src.resolve().relative_to(folder.resolve()))
        if target.is_dir() and target.resolve() != src.resolve() and not sharing:
            shutil.rmtree(target)  # this key's own copy, now unused
    else:
        own = json.loads((folder / "generator.json").read_text())["config"]
        theirs = json.loads((src / "generator.json").read_text())["config"]
        differ = [k for k in LAYOUT if own.get(k) != theirs.get(k)]
        if differ:
            raise UserError(f"the generator in {src} cannot take {stage_kind} windows in {folder}: their "
                            f"{', '.join(differ)} differ; route a generator trained on the same window layout")
        tmp = target.with_name(target.name + ".tmp")
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        for name in GENERATOR_FILES:
            shutil.copyfile(src / name, tmp / name)  # follows links: the folder holds its own copy
        (tmp / "SOURCE").write_text(f"copied from {src}\n")
        if target.is_dir():
            shutil.rmtree(target)
        tmp.rename(target)
        routes[stage_kind] = str(target.relative_to(folder))
    write_policy_json(folder, stage_generators=routes)  # its other entries (progress caps) kept
    return None if source is None else src if inside else target


def load_policy(name_or_path: str | os.PathLike | None = None, sampler: str | None = None, steps: int | None = None,
                guidance: float = 1.0, guide_steps: int = 0, goal_guidance: float | None = None) -> Policy:
    """The policy folder's networks; ``goal_guidance`` None: the generator config's scale."""
    folder = resolve_policy(name_or_path)

    def load(where: Path) -> MotionGenerator:
        return MotionGenerator.load(where, sampler=sampler, steps=steps, guidance=guidance, guide_steps=guide_steps,
                                    goal_guidance=goal_guidance)

    generator = load(folder)
    stage_generators = {}
    loaded = {folder.resolve(): generator}  # "." and shared folders: one object each (their guides once)
    for kind, sub in read_routes(folder).items():
        if sub.resolve() in loaded:
            stage_generators[kind] = loaded[sub.resolve()]
            continue
        if not (sub / "generator.json").is_file():
            raise UserError(f"{folder / ROUTES} routes {kind} windows to {sub}, which holds no generator.json; "
                            "route it again with `hsi-sim policy route`")
        stage_generators[kind] = loaded[sub.resolve()] = load(sub)
        differ = [k for k in LAYOUT if getattr(stage_generators[kind].cfg, k) != getattr(generator.cfg, k)]
        if differ:
            raise UserError(f"the {kind} generator in {sub} and the generator in {folder} differ in "
                            f"{', '.join(differ)}; route a generator trained on the same window layout")
    scheduler, stats = None, None
    if (folder / "scheduler.json").is_file():
        scheduler, meta = load_network(folder, "scheduler", StageScheduler)
        stats = meta["stats"]
        if scheduler.cfg.text_encoder != generator.cfg.text_encoder or scheduler.cfg.frames != generator.cfg.frames:
            raise UserError(f"the scheduler and the generator in {folder} do not match (text encoder or window "
                            "length differ); train them on the same settings")
    pose_file = folder / "start_pose.json"
    try:
        pose = np.asarray(json.loads(pose_file.read_text())["joints"], np.float64).reshape(28, 3)
    except (OSError, KeyError, ValueError) as e:
        raise UserError(f"{pose_file} is missing or damaged ({e}); retrain or copy the policy folder again") from None
    if not np.isfinite(pose).all():
        raise UserError(f"{pose_file} holds NaN or infinite joint positions; retrain or copy the policy folder again")
    return Policy(folder, generator, scheduler, stats, text_encoder(generator.cfg.text_encoder), pose, stage_generators,
                  read_progress_caps(folder))
