"""Multistep consistency sampling (Song et al. 2023; LCM, Luo et al. 2023) for a consistency-distilled backbone.

A consistency model ``f(x_t, t)`` maps any point of a probability-flow ODE trajectory straight to its end
``x_0``. Sampling with ``k`` steps alternates the two moves of Song et al.'s Algorithm 1: predict ``x̂_0 =
f(x_τ, τ)``, then re-noise it to the next, smaller timestep with fresh noise, ``x_τ' = √ᾱ_τ' x̂_0 +
√(1 - ᾱ_τ') ε``; the last prediction is the sample. Each step is one network call, like DDIM's, so
guidance, inpainting and constraint corrections of :class:`~motioncraft.diffusion.sampling.Sampler` apply
unchanged.

``fresh_noise`` (γ) mixes the noise the current step implies, ``ε̂ = (x_τ - √ᾱ_τ x̂_0) / √(1 - ᾱ_τ)``, into
the re-noising: it uses ``√(1 - γ²) ε̂ + γ ε``. ``γ = 1`` is Algorithm 1; ``γ = 0`` is a deterministic DDIM step
on the same timesteps.

The timesteps are points of the grid the distillation trained on (:func:`consistency_grid`, the teacher's
DDIM-50 "leading" grid ``0, 20, …, 980``): a consistency model is only trained there. ``k`` steps start at
the noisiest grid point and are evenly spaced in grid index, e.g. 980, 740, 480, 240 for ``k = 4`` (LCM's
999, 759, 499, 259 on its own grid). With ``ends_at_zero`` they span the whole grid down to its first point
(980, 660, 320, 0): the sample is then a prediction from almost clean input rather than from t = 240, which
carries the model's error at that noise level into every frame (benchmarks/RESULTS.md, "A smooth student":
a third of the root jitter).
"""

from __future__ import annotations

import torch
from torch import Tensor

from motioncraft.diffusion.sampling import Sampler, randn
from motioncraft.diffusion.schedule import GaussianDiffusion, space_timesteps
from motioncraft.errors import ConfigError

#: points of the distillation's solver grid: the teacher's DDIM-50 timesteps
CONSISTENCY_GRID = 50


def consistency_grid(num_steps: int, points: int = CONSISTENCY_GRID) -> list[int]:
    """The distillation's solver grid on a ``num_steps`` schedule: ``points`` "leading" timesteps, ascending."""
    return space_timesteps(num_steps, min(points, num_steps), "leading")


def consistency_timesteps(
    num_steps: int, steps: int, points: int = CONSISTENCY_GRID, *, ends_at_zero: bool = False
) -> list[int]:
    """``steps`` timesteps of :func:`consistency_grid`, from its noisiest point, evenly spaced in grid index;
    ``ends_at_zero``: the last one is the grid's first point, 0 (e.g. 980, 660, 320, 0)."""
    grid = consistency_grid(num_steps, points)
    if isinstance(steps, bool) or not isinstance(steps, int) or not 1 <= steps <= len(grid):
        raise ConfigError(f"consistency sampling takes 1 to {len(grid)} steps (its grid's points), got {steps!r}")
    last = len(grid) - 1
    if ends_at_zero and steps > 1:
        return sorted(grid[round(last - j * last / (steps - 1))] for j in range(steps))
    return sorted(grid[last - (j * len(grid)) // steps] for j in range(steps))


class ConsistencySampler(Sampler):
    """``num_steps`` steps of multistep consistency sampling (module docstring); ``num_steps=1`` is one call."""

    def __init__(
        self, diffusion: GaussianDiffusion, num_steps: int = 4, fresh_noise: float = 1.0, ends_at_zero: bool = False
    ) -> None:
        if not 0.0 <= fresh_noise <= 1.0:
            raise ConfigError(f"consistency sampling's fresh_noise is a fraction in [0, 1], got {fresh_noise!r}")
        timesteps = consistency_timesteps(diffusion.num_steps, num_steps, ends_at_zero=bool(ends_at_zero))
        self.schedule = diffusion.respace(timesteps)
        self.fresh_noise = float(fresh_noise)

    def step(self, x_t: Tensor, x0: Tensor, index: int, generator: torch.Generator | None) -> Tensor:
        if index == 0:
            return x0
        gamma = self.fresh_noise
        noise = randn(x_t.shape, generator, x_t) if gamma > 0 else torch.zeros_like(x_t)
        if gamma < 1:
            carried = self.schedule.predict_noise_from_x0(x_t, index, x0)
            noise = (1 - gamma**2) ** 0.5 * carried + gamma * noise
        return self.schedule.q_sample(x0, index - 1, noise)
