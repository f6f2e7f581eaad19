"""The noise schedule: cosine ᾱ(t) with zero terminal SNR.

ᾱ_t = f(t) / f(0), f(t) = cos²(((t / T) + s) / (1 + s) · π / 2), s = 0.008, for t = 0..T, and
ᾱ_T = 0 exactly (f(T) = cos²(π/2)), so x_T is pure noise and sampling from N(0, I) matches
training (the reference's linear schedule left ᾱ_T ≈ 0.36). β_t = 1 − ᾱ_t / ᾱ_{t−1}, hence
β_T = 1. The networks predict x0, which stays well defined at t = T."""

from __future__ import annotations

import math

import torch


class NoiseSchedule:
    """ᾱ_t for t = 0..T (ᾱ_0 = 1, ᾱ_T = 0) as a float64 tensor, and the forward process q(x_t | x0)."""

    def __init__(self, steps: int, offset: float = 0.008) -> None:
        if steps < 1:
            raise ValueError(f"a schedule needs at least 1 step, got {steps}")
        self.steps = int(steps)
        t = torch.arange(steps + 1, dtype=torch.float64) / steps
        f = torch.cos((t + offset) / (1 + offset) * math.pi / 2) ** 2
        alpha_bar = f / f[0]
        alpha_bar[-1] = 0.0
        self.alpha_bar = alpha_bar.clamp(0.0, 1.0)
        self.beta = torch.cat([torch.zeros(1, dtype=torch.float64), 1 - self.alpha_bar[1:] / self.alpha_bar[:-1]])

    def snr(self, t: torch.Tensor) -> torch.Tensor:
        """Signal-to-noise ratio ᾱ_t / (1 − ᾱ_t) (inf at t = 0, 0 at t = T)."""
        ab = self.alpha_bar[t]
        return ab / (1 - ab)

    def q_sample(self, x0: torch.Tensor, t: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """x_t = √ᾱ_t x0 + √(1 − ᾱ_t) ε for a batch: x0 (B, ...), t (B,) int64 in 1..T."""
        ab = self.alpha_bar.to(x0.device)[t].to(x0.dtype).view(-1, *([1] * (x0.dim() - 1)))
        return ab.sqrt() * x0 + (1 - ab).sqrt() * noise
