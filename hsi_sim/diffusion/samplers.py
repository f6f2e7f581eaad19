"""Samplers: from noise to motion with a network that predicts x0, history frames kept clean.

A sampler never knows the network: it calls ``denoise(x_t, t) -> x0_hat`` with x_t (B, W, D) and
t (B,) int64 and returns x0. The history frames (``history`` (B, H, D), the first H frames) are
written into x_t before every call and into the result, exactly as in training, so they come
out bit-identical. ``guide(x0_hat, t) -> x0_hat`` (optional) edits the prediction in the last
``guide_steps`` steps (e.g. the hand-penetration guidance of the rollout).

- :class:`DDPMSampler`: ancestral sampling over all T steps, posterior
  q(x_{t−1} | x_t, x0) = N(c0 x0 + ct x_t, β̃_t) with c0 = β_t √ᾱ_{t−1} / (1 − ᾱ_t),
  ct = (1 − ᾱ_{t−1}) √α_t / (1 − ᾱ_t), β̃_t = β_t (1 − ᾱ_{t−1}) / (1 − ᾱ_t).
- :class:`DDIMSampler`: K evenly spaced steps t_K = T > ... > t_1 > 0 (Song et al. 2021),
  ε̂ = (x_t − √ᾱ_t x0) / √(1 − ᾱ_t), x_s = √ᾱ_s x0 + √(1 − ᾱ_s − σ²) ε̂ + σ z with
  σ = η √((1 − ᾱ_s) / (1 − ᾱ_t)) √(1 − ᾱ_t / ᾱ_s); η = 0 is deterministic.
"""

from __future__ import annotations

from collections.abc import Callable

import torch

from hsi_sim.diffusion.schedule import NoiseSchedule

Denoise = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]
Guide = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]


class Sampler:
    """Common interface: ``sample(denoise, shape, history, generator)`` -> x0 (B, W, D)."""

    def __init__(self, schedule: NoiseSchedule, guide_steps: int = 0) -> None:
        self.schedule = schedule
        self.guide_steps = int(guide_steps)

    def timesteps(self) -> list[int]:
        """The t values visited, from T down (each > 0)."""
        raise NotImplementedError

    def step(self, x_t: torch.Tensor, x0: torch.Tensor, t: int, s: int, generator: torch.Generator | None) -> torch.Tensor:
        """x_s from x_t and the prediction x0 (s < t, s = 0 on the last step)."""
        raise NotImplementedError

    @staticmethod
    def _keep(x: torch.Tensor, history: torch.Tensor | None) -> torch.Tensor:
        if history is None or history.shape[1] == 0:
            return x
        x = x.clone()
        x[:, : history.shape[1]] = history
        return x

    @torch.no_grad()
    def sample(self, denoise: Denoise, shape: tuple[int, ...], history: torch.Tensor | None = None,
               generator: torch.Generator | None = None, guide: Guide | None = None,
               device: torch.device | str = "cpu", dtype: torch.dtype = torch.float32) -> torch.Tensor:
        x = torch.randn(shape, generator=generator, device=device, dtype=dtype)
        ts = self.timesteps()
        for k, t in enumerate(ts):
            s = ts[k + 1] if k + 1 < len(ts) else 0
            x = self._keep(x, history)
            tt = torch.full((shape[0],), t, dtype=torch.int64, device=device)
            x0 = self._keep(denoise(x, tt), history)
            if guide is not None and k >= len(ts) - self.guide_steps:
                x0 = self._keep(guide(x0, tt), history)
            x = x0 if s == 0 else self.step(x, x0, t, s, generator)
        return self._keep(x, history)


class DDPMSampler(Sampler):
    """Ancestral DDPM over every step T..1."""

    def timesteps(self) -> list[int]:
        return list(range(self.schedule.steps, 0, -1))

    def step(self, x_t, x0, t, s, generator):
        ab, beta = self.schedule.alpha_bar, self.schedule.beta
        ab_t, ab_s, b_t = float(ab[t]), float(ab[s]), float(beta[t])
        c0 = b_t * ab_s ** 0.5 / (1 - ab_t)
        ct = (1 - ab_s) * (1 - b_t) ** 0.5 / (1 - ab_t)
        var = b_t * (1 - ab_s) / (1 - ab_t)
        noise = torch.randn(x_t.shape, generator=generator, device=x_t.device, dtype=x_t.dtype)
        return c0 * x0 + ct * x_t + var ** 0.5 * noise


class DDIMSampler(Sampler):
    """DDIM over ``steps`` evenly spaced timesteps (η = 0: deterministic given the first noise)."""

    def __init__(self, schedule: NoiseSchedule, steps: int, eta: float = 0.0, guide_steps: int = 0) -> None:
        super().__init__(schedule, guide_steps)
        if not 1 <= steps <= schedule.steps:
            raise ValueError(f"DDIM steps must be in 1..{schedule.steps}, got {steps}")
        self.steps, self.eta = int(steps), float(eta)

    def timesteps(self) -> list[int]:
        T = self.schedule.steps
        ts = torch.linspace(T, 0, self.steps + 1)[:-1].round().long().tolist()
        return sorted({max(int(t), 1) for t in ts}, reverse=True)

    def step(self, x_t, x0, t, s, generator):
        ab = self.schedule.alpha_bar
        ab_t, ab_s = float(ab[t]), float(ab[s])
        eps = (x_t - ab_t ** 0.5 * x0) / (1 - ab_t) ** 0.5
        sigma = self.eta * ((1 - ab_s) / (1 - ab_t)) ** 0.5 * (1 - ab_t / ab_s) ** 0.5 if self.eta > 0 else 0.0
        out = ab_s ** 0.5 * x0 + max(1 - ab_s - sigma ** 2, 0.0) ** 0.5 * eps
        if sigma > 0:
            out = out + sigma * torch.randn(x_t.shape, generator=generator, device=x_t.device, dtype=x_t.dtype)
        return out


def make_sampler(name: str, schedule: NoiseSchedule, steps: int | None = None, guide_steps: int = 0) -> Sampler:
    """``ddpm`` (all T steps) or ``ddim`` (``steps`` of them)."""
    if name == "ddpm":
        return DDPMSampler(schedule, guide_steps)
    if name == "ddim":
        return DDIMSampler(schedule, schedule.steps if steps is None else steps, guide_steps=guide_steps)
    raise ValueError(f"unknown sampler {name!r}; samplers: ddpm, ddim")
