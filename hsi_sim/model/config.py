"""Model configurations: plain dataclasses that round-trip through JSON.

Presets (``PRESETS``): ``default`` (sized to train on 2 CPU cores in hours), ``release`` (the
paper's release: 8 layers, width 512, 100 DDPM steps) and ``tiny`` (tests)."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

from hsi_sim.errors import UserError
from hsi_sim.vocabulary.stages import STAGES, routable

SCENE_INPUTS = ("dual", "single", "walkable")
SAMPLERS = ("ddpm", "ddim")
GOAL_FEATURES = ("position", "relative")


@dataclass(frozen=True)
class GeneratorConfig:
    """The motion diffusion model and how it samples.

    ``frames`` W at ``fps`` with ``history`` given; ``width`` / ``layers`` / ``heads`` / ``ff`` of
    the denoiser's transformer encoder; ``vit_layers`` of the scene ViT (patch ``patch`` cells over
    the 32 x 32 plane, heights as channels); ``scene_input`` one of dual (64 channels), single (the
    current grid, 32 channels) or walkable (a flattened 32 x 32 free-floor map) — the paper's
    ablations; ``use_progress`` adds the progress-frame embedding to the text (its ablation);
    ``diffusion_steps`` T of training; ``sampler`` / ``sampler_steps`` the default sampling;
    ``text_dropout`` the probability of dropping the text in training (classifier-free guidance);
    ``locomotion_goal`` what the locomotion goal of a window is (``corpus.windows.WindowSpec``);
    ``goal_features`` what the goal token sees (``model.goal_encoder``): "position" — the goal
    points in the window's frame (the paper's), "relative" — also the hand goal from each index
    knuckle of the last given frame and, for sitting / lying, the facing the body should end in;
    ``goal_dropout`` the probability of dropping the whole goal in training; ``goal_guidance`` the
    default scale of guidance on the goal at sampling (``model.generator``; 1 = none);
    ``goal_guidance_stages`` the scale for the stage kinds it names (e.g. {"locomotion": 3,
    "scene_interaction": 3}: strong for walks and sits, the default for reaches and releases)."""

    frames: int = 16
    history: int = 2
    fps: float = 10.0
    joints: int = 28
    width: int = 256
    layers: int = 4
    heads: int = 4
    ff: int = 512
    dropout: float = 0.1
    vit_layers: int = 2
    patch: int = 8
    grid_cells: int = 32
    scene_input: str = "dual"
    use_progress: bool = True
    text_encoder: str = "minilm"
    text_dim: int = 384
    diffusion_steps: int = 100
    sampler: str = "ddim"
    sampler_steps: int = 10
    text_dropout: float = 0.1
    locomotion_goal: str = "stage"  # the locomotion goal of the windows: the stage's goal, or "path" sub-goals
    goal_features: str = "position"  # "position" | "relative" (model.goal_encoder)
    goal_dropout: float = 0.0
    goal_guidance: float = 1.0
    goal_guidance_stages: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.locomotion_goal not in ("stage", "path"):
            raise UserError(f"locomotion_goal {self.locomotion_goal!r} is not one of stage, path")
        if self.goal_features not in GOAL_FEATURES:
            raise UserError(f"goal_features {self.goal_features!r} is not one of {', '.join(GOAL_FEATURES)}")
        if not 0.0 <= self.goal_dropout < 1.0:
            raise UserError(f"goal_dropout must be in [0, 1), got {self.goal_dropout}")
        guided = self.goal_guidance != 1.0 or any(g != 1.0 for g in self.goal_guidance_stages.values())
        if guided and self.goal_dropout == 0.0:
            raise UserError("goal_guidance needs a generator trained with goal_dropout > 0 (it never saw a dropped goal)")
        unknown = sorted(set(self.goal_guidance_stages) - set(STAGES))
        if unknown:
            raise UserError(f"goal_guidance_stages names unknown stage kind(s) {', '.join(unknown)}; "
                            f"known: {', '.join(STAGES)}")
        if self.scene_input not in SCENE_INPUTS:
            raise UserError(f"scene_input {self.scene_input!r} is not one of {', '.join(SCENE_INPUTS)}")
        if self.sampler not in SAMPLERS:
            raise UserError(f"sampler {self.sampler!r} is not one of {', '.join(SAMPLERS)}")
        if self.width % self.heads:
            raise UserError(f"width {self.width} must be a multiple of heads {self.heads}")
        if self.grid_cells % self.patch:
            raise UserError(f"grid_cells {self.grid_cells} must be a multiple of patch {self.patch}")
        if not 0 < self.history < self.frames:
            raise UserError(f"need 0 < history < frames, got {self.history} and {self.frames}")
        if not 1 <= self.sampler_steps <= self.diffusion_steps:
            raise UserError(f"sampler_steps must be in 1..{self.diffusion_steps}, got {self.sampler_steps}")


@dataclass(frozen=True)
class SchedulerConfig:
    """The autonomous stage scheduler: a transformer over [text + progress token, W motion tokens]."""

    frames: int = 16
    joints: int = 28
    width: int = 128
    layers: int = 3
    heads: int = 4
    ff: int = 256
    dropout: float = 0.1
    use_progress: bool = True
    text_encoder: str = "minilm"
    text_dim: int = 384
    threshold: float = 0.7


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation: AdamW with linear warm-up then cosine decay, EMA of the weights."""

    batch: int = 128
    lr: float = 3e-4
    weight_decay: float = 0.01
    warmup: int = 200
    steps: int = 6000
    ema: float = 0.999
    grad_clip: float = 1.0
    seed: int = 0
    window_stride: int = 3
    eval_stride: int = 12
    validate_every: int = 250
    checkpoint_every: int = 250
    mirror: bool = True
    velocity_loss: float = 1.0
    contact_loss: float = 0.0  # weight of the contact hand's knuckle at its contact frames (train.tasks)
    bone_loss: float = 0.0  # weight of the bone-length error, cm² (train.tasks)
    max_hours: float = 0.0  # stop (resumably) after this wall time; 0 = no limit
    balance: float = 0.0  # draw windows with weight n_type ** -balance (n_type: windows of its motion type); 0 = uniform
    stages: tuple[str, ...] = ()  # train (and validate) on windows of these stage kinds or motion types only (e.g.
    # "lie_down", "get_up"): a generator to route them to (``hsi-sim policy route``)
    inside_stage: tuple[str, ...] = ()  # stage kinds or motion types whose windows are kept only where every
    # frame lies inside their segment (``window_cache.inside_stages``: no sit-down window showing the stand-up after it)

    def __post_init__(self) -> None:
        unknown = sorted(k for k in (*self.stages, *self.inside_stage) if not routable(k))
        if unknown:
            raise UserError(f"train stages names unknown stage kind(s) or motion type(s) {', '.join(unknown)}; "
                            f"known kinds: {', '.join(STAGES)}, or a motion type such as lie_down")
        object.__setattr__(self, "stages", tuple(self.stages))
        object.__setattr__(self, "inside_stage", tuple(self.inside_stage))


PRESETS: dict[str, dict] = {
    "default": {"generator": GeneratorConfig(), "scheduler": SchedulerConfig(), "train": TrainConfig()},
    "release": {"generator": GeneratorConfig(width=512, layers=8, heads=8, ff=1024, vit_layers=4, sampler="ddpm",
                                             sampler_steps=100),
                "scheduler": SchedulerConfig(width=256, layers=3, ff=512), "train": TrainConfig()},
    "tiny": {"generator": GeneratorConfig(width=32, layers=1, heads=2, ff=64, vit_layers=1, dropout=0.0,
                                          diffusion_steps=20, sampler_steps=4),
             "scheduler": SchedulerConfig(width=32, layers=1, heads=2, ff=64, dropout=0.0),
             "train": TrainConfig(batch=32, warmup=10, steps=200, validate_every=50, checkpoint_every=50)},
}


def to_dict(cfg) -> dict:
    return asdict(cfg)


def from_dict(cls, data: dict):
    """``cls(**data)`` that names unknown keys instead of a TypeError."""
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise UserError(f"unknown {cls.__name__} field(s) {', '.join(unknown)}; known: {', '.join(sorted(names))}")
    return cls(**data)


def load_config(preset: str = "default", file: str | Path | None = None) -> dict:
    """The preset's configs, overridden by a JSON ``file`` with optional sections generator,
    scheduler, train (e.g. ``{"generator": {"layers": 8}, "train": {"steps": 100}}``)."""
    if preset not in PRESETS:
        raise UserError(f"unknown preset {preset!r}; presets: {', '.join(PRESETS)}")
    out = dict(PRESETS[preset])
    if file is None:
        return out
    path = Path(file)
    try:
        data = json.loads(path.read_text())
    except OSError as e:
        raise UserError(f"cannot read config {path}: {e.strerror}") from None
    except json.JSONDecodeError as e:
        raise UserError(f"config {path} is not valid JSON: {e}") from None
    classes = {"generator": GeneratorConfig, "scheduler": SchedulerConfig, "train": TrainConfig}
    bad = sorted(set(data) - set(classes))
    if bad:
        raise UserError(f"config {path}: unknown section(s) {', '.join(bad)}; sections: generator, scheduler, train")
    for key, cls in classes.items():
        if key in data:
            out[key] = from_dict(cls, {**to_dict(out[key]), **data[key]})
    return out


__all__ = ["GeneratorConfig", "SchedulerConfig", "TrainConfig", "PRESETS", "load_config", "to_dict", "from_dict",
           "replace", "field"]
