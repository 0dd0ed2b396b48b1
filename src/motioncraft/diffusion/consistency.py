"""Multistep consistency sampling (Song et al. 2023; LCM, Luo et al. 2023) for a consistency-distilled backbone.

A consistency model ``f(x_t, t)`` maps any point of a probability-flow ODE trajectory straight to its end
``x_0``. Sampling with ``k`` steps alternates the two moves of Song et al.'s Algorithm 1: predict ``x̂_0 =
f(x_τ, τ)``, then re-noise it to the next, smaller timestep with fresh noise, ``x_τ' = √ᾱ_τ' x̂_0 +
√(1 - ᾱ_τ') ε``; the last prediction is the sample. Each step is one network call, like DDIM's, so
guidance, inpainting and constraint corrections of :class:`~motioncraft.diffusion.sampling.Sampler` apply
unchanged.

The timesteps are points of the grid the distillation trained on (:func:`consistency_grid`, the teacher's
DDIM-50 "leading" grid ``0, 20, …, 980``): a consistency model is only trained there. ``k`` steps start at
the noisiest grid point and are evenly spaced in grid index, e.g. 980, 740, 480, 240 for ``k = 4`` (LCM's
999, 759, 499, 259 on its own grid).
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


def consistency_timesteps(num_steps: int, steps: int, points: int = CONSISTENCY_GRID) -> list[int]:
    """``steps`` timesteps of :func:`consistency_grid`, from its noisiest point, evenly spaced in grid index."""
    grid = consistency_grid(num_steps, points)
    if isinstance(steps, bool) or not isinstance(steps, int) or not 1 <= steps <= len(grid):
        raise ConfigError(f"consistency sampling takes 1 to {len(grid)} steps (its grid's points), got {steps!r}")
    last = len(grid) - 1
    return sorted(grid[last - (j * len(grid)) // steps] for j in range(steps))


class ConsistencySampler(Sampler):
    """``num_steps`` steps of multistep consistency sampling (module docstring); ``num_steps=1`` is one call."""

    def __init__(self, diffusion: GaussianDiffusion, num_steps: int = 4) -> None:
        self.schedule = diffusion.respace(consistency_timesteps(diffusion.num_steps, num_steps))

    def step(self, x_t: Tensor, x0: Tensor, index: int, generator: torch.Generator | None) -> Tensor:
        if index == 0:
            return x0
        return self.schedule.q_sample(x0, index - 1, randn(x_t.shape, generator, x_t))
