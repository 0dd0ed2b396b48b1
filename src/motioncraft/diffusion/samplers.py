"""The reverse-process samplers by name, as ``generate(sampler=...)``, ``--sampler`` and ``eval`` spell them."""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any

from motioncraft.diffusion.consistency import ConsistencySampler
from motioncraft.diffusion.ddim import DDIMSampler
from motioncraft.diffusion.ddpm import DDPMSampler
from motioncraft.diffusion.dpm_solver import DPMSolverSampler
from motioncraft.diffusion.sampling import Sampler
from motioncraft.diffusion.schedule import GaussianDiffusion
from motioncraft.errors import ConfigError

#: name → sampler class, each built as ``cls(diffusion, num_steps=steps)`` with its own defaults
#: (DDIM: η = 0, leading spacing; DDPM: small variance; DPM-Solver++: 2M, uniform-λ spacing; consistency: multistep
#: consistency sampling on the distillation grid, for a distilled backbone)
SAMPLERS: Mapping[str, Callable[..., Sampler]] = MappingProxyType(
    {"ddim": DDIMSampler, "ddpm": DDPMSampler, "dpmpp": DPMSolverSampler, "consistency": ConsistencySampler}
)

#: ``generate``'s defaults (Python and CLI): the authors' DDIM-50. A shorter default must have R-Precision top-3
#: and FID within DDIM-50's interval on the synthetic benchmark; none measured so far does (benchmarks/RESULTS.md,
#: "Fewer sampling steps"). A distilled backbone records its own (``config.json``'s ``distilled``), which
#: :func:`sampling_defaults` returns instead
DEFAULT_SAMPLER = "ddim"
DEFAULT_STEPS = 50


def make_sampler(name: str, diffusion: GaussianDiffusion, steps: int, **options: Any) -> Sampler:
    """The sampler ``name`` of :data:`SAMPLERS` over ``steps`` steps of ``diffusion`` (``options``: its keywords)."""
    if name not in SAMPLERS:
        raise ConfigError(f"unknown sampler {name!r}; expected one of {', '.join(SAMPLERS)}")
    if isinstance(steps, bool) or not isinstance(steps, int) or not 1 <= steps <= diffusion.num_steps:
        raise ConfigError(f"steps must be between 1 and {diffusion.num_steps}, got {steps!r}")
    unknown = sorted(set(options) - set(inspect.signature(SAMPLERS[name]).parameters) - {"diffusion", "num_steps"})
    if unknown:
        raise ConfigError(f"the {name} sampler has no option {', '.join(unknown)}")
    return SAMPLERS[name](diffusion, num_steps=steps, **options)


def sampling_defaults(bundle_config: Mapping[str, object] | None) -> tuple[str, int]:
    """``(sampler, steps)`` a model generates with by default: what a distilled bundle records, else DDIM-50."""
    distilled = (bundle_config or {}).get("distilled")
    if isinstance(distilled, Mapping):
        sampler, steps = distilled.get("sampler"), distilled.get("steps")
        if isinstance(sampler, str) and sampler in SAMPLERS and isinstance(steps, int) and steps >= 1:
            return sampler, steps
    return DEFAULT_SAMPLER, DEFAULT_STEPS


def sampler_options(bundle_config: Mapping[str, object] | None) -> dict[str, Any]:
    """Keyword options of a distilled bundle's own sampler: its consistency ``fresh_noise`` and
    ``ends_at_zero``, where recorded (a value this version cannot use is left out)."""
    distilled = (bundle_config or {}).get("distilled")
    if not isinstance(distilled, Mapping) or sampling_defaults(bundle_config)[0] != "consistency":
        return {}
    options: dict[str, Any] = {}
    gamma = distilled.get("fresh_noise")
    if not isinstance(gamma, bool) and isinstance(gamma, int | float) and 0.0 <= gamma <= 1.0:
        options["fresh_noise"] = float(gamma)
    if isinstance(distilled.get("ends_at_zero"), bool):
        options["ends_at_zero"] = distilled["ends_at_zero"]
    return options
