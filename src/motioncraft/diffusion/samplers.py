"""The reverse-process samplers by name, as ``generate(sampler=...)``, ``--sampler`` and ``eval`` spell them."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from types import MappingProxyType

from motioncraft.diffusion.ddim import DDIMSampler
from motioncraft.diffusion.ddpm import DDPMSampler
from motioncraft.diffusion.dpm_solver import DPMSolverSampler
from motioncraft.diffusion.sampling import Sampler
from motioncraft.diffusion.schedule import GaussianDiffusion
from motioncraft.errors import ConfigError

#: name → sampler class, each built as ``cls(diffusion, num_steps=steps)`` with its own defaults
#: (DDIM: η = 0, leading spacing; DDPM: small variance; DPM-Solver++: 2M, uniform-λ spacing)
SAMPLERS: Mapping[str, Callable[..., Sampler]] = MappingProxyType(
    {"ddim": DDIMSampler, "ddpm": DDPMSampler, "dpmpp": DPMSolverSampler}
)

#: ``generate``'s defaults (Python and CLI), chosen by measured quality: the fewest steps whose R-Precision
#: top-3 and FID on the synthetic benchmark lie within DDIM-50's interval (benchmarks/RESULTS.md, "Fewer
#: sampling steps"); ``motioncraft eval`` keeps the paper's DDIM-50 protocol
DEFAULT_SAMPLER = "dpmpp"
DEFAULT_STEPS = 10


def make_sampler(name: str, diffusion: GaussianDiffusion, steps: int) -> Sampler:
    """The sampler ``name`` of :data:`SAMPLERS` over ``steps`` steps of ``diffusion``."""
    if name not in SAMPLERS:
        raise ConfigError(f"unknown sampler {name!r}; expected one of {', '.join(SAMPLERS)}")
    if isinstance(steps, bool) or not isinstance(steps, int) or not 1 <= steps <= diffusion.num_steps:
        raise ConfigError(f"steps must be between 1 and {diffusion.num_steps}, got {steps!r}")
    return SAMPLERS[name](diffusion, num_steps=steps)
