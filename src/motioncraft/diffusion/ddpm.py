"""Ancestral DDPM sampling (Ho et al. 2020) for an ``x_0``-predicting network."""

from __future__ import annotations

from types import MappingProxyType

import torch
from torch import Tensor

from motioncraft.diffusion.sampling import Sampler, randn
from motioncraft.diffusion.schedule import GaussianDiffusion, space_timesteps
from motioncraft.errors import ConfigError


def _small_log_variance(schedule: GaussianDiffusion) -> Tensor:
    return schedule.posterior_log_variance_clipped


def _large_log_variance(schedule: GaussianDiffusion) -> Tensor:
    # improved-diffusion's "fixed large": beta_t, with the posterior variance at t = 0
    head = schedule.posterior_variance[1:2] if schedule.num_steps > 1 else schedule.betas[:1]
    return torch.cat([head, schedule.betas[1:]]).log()


#: Fixed reverse-process variances by name: the posterior's ("small") or ``beta_t`` ("large").
VARIANCES = MappingProxyType({"small": _small_log_variance, "large": _large_log_variance})


class DDPMSampler(Sampler):
    """``x_{t-1} ~ q(x_{t-1} | x_t, x̂_0)``: one network call per step, 1000 steps by default.

    ``num_steps`` respaces the schedule (``None`` keeps all of its steps); ``variance`` picks the
    fixed reverse variance from :data:`VARIANCES`.
    """

    def __init__(
        self,
        diffusion: GaussianDiffusion,
        num_steps: int | None = None,
        *,
        variance: str = "small",
        spacing: str = "leading",
    ) -> None:
        if variance not in VARIANCES:
            raise ConfigError(f"unknown DDPM variance {variance!r}; expected one of {', '.join(VARIANCES)}")
        if num_steps is None or num_steps == diffusion.num_steps:
            self.schedule = diffusion
        else:
            self.schedule = diffusion.respace(space_timesteps(diffusion.num_steps, num_steps, spacing))
        self.variance = variance
        self._std = (0.5 * VARIANCES[variance](self.schedule)).exp()

    def step(self, x_t: Tensor, x0: Tensor, index: int, generator: torch.Generator | None) -> Tensor:
        mean, _, _ = self.schedule.posterior_mean_variance(x0, x_t, index)
        if index == 0:
            return mean
        return mean + float(self._std[index]) * randn(x_t.shape, generator, x_t)
