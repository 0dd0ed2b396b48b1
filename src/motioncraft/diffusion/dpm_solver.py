"""DPM-Solver++ (Lu et al. 2022), multistep, for an ``x_0``-predicting network on the discrete schedule.

DPM-Solver++ is written in data-prediction form: each step is an exponential integrator of the
probability-flow ODE in ``λ_t = log(α_t / σ_t)`` (``α_t = √ᾱ_t``, ``σ_t = √(1 - ᾱ_t)``) driven by the
network's ``x̂_0`` directly, which is what MotionCraft's network predicts (no conversion through ``ε``).
With ``h = λ_t - λ_s`` from schedule index ``s`` to the next one ``t``:

* first order (= DDIM with ``η = 0``): ``x_t = (σ_t/σ_s) x_s + α_t (1 - e^{-h}) x̂_0(s)``;
* second order, "2M" (midpoint form): ``x̂_0(s)`` is replaced by ``x̂_0(s) + (x̂_0(s) - x̂_0(s')) / (2 r)``
  with the previous step's prediction ``x̂_0(s')`` and ``r = (λ_s - λ_{s'}) / h``: one network call per step.

The first step has no history and is first order. The last step goes to clean data (``σ = 0``,
``h = ∞``): there the first-order update is exactly ``x̂_0`` and the second-order correction is
undefined (``r = 0``), so that step is always first order — diffusers' ``lower_order_final`` with
``final_sigmas_type="zero"`` is thus built in rather than an option.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from motioncraft.diffusion.sampling import Sampler, Step
from motioncraft.diffusion.schedule import SPACINGS, GaussianDiffusion, space_timesteps
from motioncraft.errors import ConfigError


def _log_snr(alphas_cumprod: Tensor) -> Tensor:
    """``λ = log(α/σ) = ½ log(ᾱ / (1 - ᾱ))`` (``+inf`` where ``ᾱ = 1``)."""
    return 0.5 * (alphas_cumprod.log() - torch.log1p(-alphas_cumprod))


def uniform_lambda_timesteps(diffusion: GaussianDiffusion, count: int) -> list[int]:
    """``count`` distinct indices of ``diffusion`` nearest to a uniform grid in ``λ`` from the noisiest to ``t = 0``."""
    space_timesteps(diffusion.num_steps, count)  # validates count
    lam = _log_snr(diffusion.alphas_cumprod)  # decreasing in t
    targets = torch.linspace(float(lam[-1]), float(lam[0]), count, dtype=torch.float64)
    picked: set[int] = set()
    for target in targets.tolist():
        order = (lam - target).abs().argsort().tolist()
        picked.add(next(i for i in order if i not in picked))
    return sorted(picked)


def _timesteps(diffusion: GaussianDiffusion, count: int, spacing: str) -> list[int]:
    if spacing == "lambda":
        return uniform_lambda_timesteps(diffusion, count)
    if spacing not in SPACINGS:
        raise ConfigError(
            f"unknown DPM-Solver++ timestep spacing {spacing!r}; expected one of {', '.join(DPM_SPACINGS)}"
        )
    return space_timesteps(diffusion.num_steps, count, spacing)


#: Timestep spacings of :class:`DPMSolverSampler`: the schedule's own (``"leading"``, ``"trailing"``) and
#: ``"lambda"`` (uniform in log-SNR, as diffusers' ``use_lu_lambdas``).
DPM_SPACINGS: tuple[str, ...] = (*SPACINGS, "lambda")


class DPMSolverSampler(Sampler):
    """DPM-Solver++ multistep of ``order`` 1 (≡ deterministic DDIM) or 2 ("2M", the default) over ``num_steps``.

    ``spacing`` picks the visited training timesteps (:data:`DPM_SPACINGS`). The default, ``"lambda"``, was
    measured best at 5-20 steps on the Gaussian known-answer problem (tests/diffusion/test_dpm_solver.py,
    benchmarks/RESULTS.md): ``"leading"`` ends with one long step in λ from ``t = 0`` whose second-order
    extrapolation overshoots, and ``"trailing"`` leaves the low-noise end coarse.
    """

    def __init__(
        self, diffusion: GaussianDiffusion, num_steps: int = 20, *, order: int = 2, spacing: str = "lambda"
    ) -> None:
        if order not in (1, 2):
            raise ConfigError(f"DPM-Solver++ order must be 1 or 2, got {order!r}")
        self.schedule = diffusion.respace(_timesteps(diffusion, num_steps, spacing))
        self.order, self.spacing = int(order), spacing
        acp, acp_prev = self.schedule.alphas_cumprod, self.schedule.alphas_cumprod_prev
        # per index s (from) and its target t = s - 1, in float64 Python numbers
        self._alpha_t = acp_prev.sqrt().tolist()
        self._sigma_ratio = ((1 - acp_prev) / (1 - acp)).sqrt().tolist()  # σ_t / σ_s
        self._lambda = _log_snr(acp).tolist()  # λ_s
        self._lambda_t = _log_snr(acp_prev).tolist()  # λ_t (+inf at the last step)

    def _first_order(self, x_t: Tensor, x0: Tensor, index: int) -> Tensor:
        # 1 - e^{-h} with e^{-h} = (σ_t α_s) / (α_t σ_s); written without λ so that σ_t = 0 is exact
        decay = math.exp(-(self._lambda_t[index] - self._lambda[index])) if index > 0 else 0.0
        return self._sigma_ratio[index] * x_t + self._alpha_t[index] * (1.0 - decay) * x0

    def step(self, x_t: Tensor, x0: Tensor, index: int, generator: torch.Generator | None) -> Tensor:
        """The first-order (DDIM) step; :meth:`sample` uses :meth:`stepper`'s multistep instead."""
        return self._first_order(x_t, x0, index)

    def stepper(self) -> Step:
        """A step function that keeps the previous ``x̂_0`` for the second-order update (one per ``sample`` call)."""
        previous: dict[int, Tensor] = {}

        def step(x_t: Tensor, x0: Tensor, index: int, generator: torch.Generator | None) -> Tensor:
            last = previous.pop(index + 1, None)
            previous.clear()
            previous[index] = x0
            if self.order == 1 or last is None or index == 0:
                return self._first_order(x_t, x0, index)
            h = self._lambda_t[index] - self._lambda[index]
            r = (self._lambda[index] - self._lambda[index + 1]) / h
            corrected = x0 + (x0 - last) * (0.5 / r)
            return self._first_order(x_t, corrected, index)

        return step
