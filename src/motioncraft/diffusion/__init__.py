"""Diffusion for an x0-predicting motion model: schedule and loss, DDPM/DDIM/DPM-Solver++ samplers, guidance.

Typical inference (the authors' setting: DDIM-50, η = 0, text guidance ``w(t) = 1 + 6.5 t/1000``)::

    diffusion = GaussianDiffusion()                       # 1000 linear steps, 1e-4 → 0.02
    guided = ClassifierFreeGuidance(model, {"text": motioncraft_guidance_schedule(diffusion.num_steps)})
    motion = DDIMSampler(diffusion, num_steps=50).sample(guided, (B, F, 322), generator=seed, device=dev)

``DPMSolverSampler`` (DPM-Solver++ 2M, :mod:`.dpm_solver`) reaches the same ODE solution in fewer steps;
:data:`SAMPLERS` names them all for ``generate(sampler=...)``.
"""

from __future__ import annotations

from motioncraft.diffusion.ddim import DDIMSampler
from motioncraft.diffusion.ddpm import DDPMSampler
from motioncraft.diffusion.dpm_solver import DPMSolverSampler
from motioncraft.diffusion.guidance import (
    DEFAULT_GUIDANCE_FORM,
    GUIDANCE_FORMS,
    ClassifierFreeGuidance,
    ConditionedModel,
    GuidanceTerm,
    LinearGuidanceSchedule,
    compositional_terms,
    condition_dropout,
    guidance_terms,
    motioncraft_guidance_schedule,
    nested_terms,
    tile_rows,
)
from motioncraft.diffusion.samplers import DEFAULT_SAMPLER, DEFAULT_STEPS, SAMPLERS, make_sampler
from motioncraft.diffusion.sampling import Denoiser, Inpaint, PinnedDenoiser, Progress, Sampler, make_generator
from motioncraft.diffusion.schedule import GaussianDiffusion, space_timesteps, x0_loss

__all__ = [
    "DEFAULT_SAMPLER",
    "DEFAULT_STEPS",
    "DEFAULT_GUIDANCE_FORM",
    "GUIDANCE_FORMS",
    "ClassifierFreeGuidance",
    "ConditionedModel",
    "DDIMSampler",
    "DDPMSampler",
    "DPMSolverSampler",
    "Denoiser",
    "GaussianDiffusion",
    "GuidanceTerm",
    "Inpaint",
    "LinearGuidanceSchedule",
    "PinnedDenoiser",
    "SAMPLERS",
    "Progress",
    "Sampler",
    "compositional_terms",
    "condition_dropout",
    "guidance_terms",
    "make_generator",
    "make_sampler",
    "motioncraft_guidance_schedule",
    "nested_terms",
    "space_timesteps",
    "tile_rows",
    "x0_loss",
]
