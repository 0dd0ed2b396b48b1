"""Multistep consistency sampling: its grid, its steps, and exact samples from an exact consistency function."""

from __future__ import annotations

import pytest
import torch

from motioncraft.diffusion.consistency import ConsistencySampler, consistency_grid, consistency_timesteps
from motioncraft.diffusion.ddim import DDIMSampler
from motioncraft.diffusion.samplers import (
    DEFAULT_SAMPLER,
    DEFAULT_STEPS,
    make_sampler,
    sampler_options,
    sampling_defaults,
)
from motioncraft.diffusion.schedule import GaussianDiffusion
from motioncraft.errors import ConfigError


class GaussianConsistency:
    """The exact consistency function of the probability-flow ODE when x0 ~ N(mean, std²) per value.

    The ODE moves ``z = (x_t - √ᾱ·mean) / √(ᾱ·var + 1 - ᾱ)`` not at all, so its end is ``mean + std · z``.
    """

    def __init__(self, diffusion: GaussianDiffusion, mean: float, std: float):
        self.diffusion, self.mean, self.std = diffusion, mean, std
        self.timesteps: list[int] = []

    def __call__(self, x_t: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        self.timesteps.append(int(t[0]))
        acp = self.diffusion.gather("alphas_cumprod", t, x_t)
        z = (x_t - acp.sqrt() * self.mean) / (acp * self.std**2 + 1 - acp).sqrt()
        return self.mean + self.std * z


def test_the_steps_are_points_of_the_ddim50_grid_from_its_noisiest():
    grid = consistency_grid(1000)
    assert grid == list(range(0, 1000, 20))
    assert consistency_timesteps(1000, 4) == [240, 480, 740, 980]
    assert consistency_timesteps(1000, 1) == [980]
    assert consistency_timesteps(1000, 2) == [480, 980]
    assert consistency_timesteps(1000, 50) == grid
    for steps in range(1, 51):
        picked = consistency_timesteps(1000, steps)
        assert len(picked) == steps and set(picked) <= set(grid) and picked[-1] == 980


@pytest.mark.parametrize("steps", [0, 51, 2.0, True])
def test_a_step_count_off_the_grid_is_a_config_error(steps):
    with pytest.raises(ConfigError, match="consistency sampling takes 1 to 50 steps"):
        consistency_timesteps(1000, steps)


def test_the_network_sees_the_timesteps_and_each_renoised_input_matches_its_noise_level():
    diffusion = GaussianDiffusion()
    f = GaussianConsistency(diffusion, mean=1.5, std=0.5)
    sampler = make_sampler("consistency", diffusion, 4)
    assert isinstance(sampler, ConsistencySampler)
    out = sampler.sample(f, (20000, 1), generator=0)
    assert f.timesteps == [980, 740, 480, 240]
    # exact f and re-noising to the level the next call is told: the samples are exact draws of N(1.5, 0.5²)
    assert out.mean().item() == pytest.approx(1.5, abs=0.02)
    assert out.std().item() == pytest.approx(0.5, abs=0.02)


def test_one_step_is_the_consistency_function_of_the_initial_noise():
    diffusion = GaussianDiffusion()
    f = GaussianConsistency(diffusion, mean=-0.5, std=2.0)
    x_T = torch.randn(64, 3, generator=torch.Generator().manual_seed(1))
    out = ConsistencySampler(diffusion, num_steps=1).sample(f, x_T.shape, x_T=x_T)
    expected = GaussianConsistency(diffusion, mean=-0.5, std=2.0)(x_T, torch.full((64,), 980))
    torch.testing.assert_close(out, expected)


def test_a_renoised_step_draws_from_the_generator_so_a_seed_repeats():
    diffusion = GaussianDiffusion()
    f = GaussianConsistency(diffusion, mean=0.0, std=1.0)
    sampler = ConsistencySampler(diffusion, num_steps=3)
    a = sampler.sample(f, (8, 2), generator=5)
    b = sampler.sample(f, (8, 2), generator=5)
    c = sampler.sample(f, (8, 2), generator=6)
    assert torch.equal(a, b) and not torch.equal(a, c)


def test_a_distilled_bundle_names_its_sampler_and_others_get_ddim50():
    assert sampling_defaults({"distilled": {"sampler": "consistency", "steps": 4}}) == ("consistency", 4)
    assert sampling_defaults({}) == (DEFAULT_SAMPLER, DEFAULT_STEPS)
    assert sampling_defaults(None) == (DEFAULT_SAMPLER, DEFAULT_STEPS)
    # a record this version cannot use falls back rather than failing at generation time
    assert sampling_defaults({"distilled": {"sampler": "lcm-v9", "steps": 4}}) == (DEFAULT_SAMPLER, DEFAULT_STEPS)
    assert sampling_defaults({"distilled": {"sampler": "consistency", "steps": 0}}) == (DEFAULT_SAMPLER, DEFAULT_STEPS)


def test_without_fresh_noise_each_step_is_a_ddim_step_on_the_grid():
    diffusion = GaussianDiffusion()
    f = GaussianConsistency(diffusion, mean=0.7, std=1.3)
    x_T = torch.randn(256, 2, generator=torch.Generator().manual_seed(3))
    sampler = ConsistencySampler(diffusion, num_steps=4, fresh_noise=0.0)
    a = sampler.sample(f, x_T.shape, x_T=x_T, generator=1)
    assert torch.equal(a, sampler.sample(f, x_T.shape, x_T=x_T, generator=2))  # draws nothing
    ddim = DDIMSampler(diffusion, num_steps=4)
    ddim.schedule = sampler.schedule  # DDIM (η = 0) over 980, 740, 480, 240 instead of its own grid
    torch.testing.assert_close(a, ddim.sample(f, x_T.shape, x_T=x_T))


def test_partial_fresh_noise_lies_between_the_implied_noise_and_a_fresh_draw():
    diffusion = GaussianDiffusion()
    f = GaussianConsistency(diffusion, mean=0.0, std=1.0)
    x_T = torch.randn(4096, 2, generator=torch.Generator().manual_seed(4))
    out = {
        gamma: ConsistencySampler(diffusion, 3, fresh_noise=gamma).sample(f, x_T.shape, x_T=x_T, generator=9)
        for gamma in (0.0, 0.5, 1.0)
    }
    # the same draws scaled by γ: the γ = 0.5 samples sit between the deterministic and the fully fresh ones
    far, near = (out[1.0] - out[0.0]).abs().mean(), (out[0.5] - out[0.0]).abs().mean()
    assert 0.2 * far < near < 0.8 * far


@pytest.mark.parametrize("gamma", [-0.1, 1.5, float("nan")])
def test_fresh_noise_outside_0_1_is_a_config_error(gamma):
    with pytest.raises(ConfigError, match="fresh_noise is a fraction in"):
        ConsistencySampler(GaussianDiffusion(), 4, fresh_noise=gamma)


def test_a_distilled_bundle_may_record_its_fresh_noise():
    record = {"distilled": {"sampler": "consistency", "steps": 4, "fresh_noise": 0.3}}
    assert sampler_options(record) == {"fresh_noise": 0.3}
    assert sampler_options({"distilled": {"sampler": "consistency", "steps": 4}}) == {}  # older bundles: γ = 1
    assert sampler_options({"distilled": {"sampler": "consistency", "steps": 4, "fresh_noise": 2}}) == {}
    assert sampler_options({}) == {} and sampler_options(None) == {}
    sampler = make_sampler("consistency", GaussianDiffusion(), 4, **sampler_options(record))
    assert isinstance(sampler, ConsistencySampler) and sampler.fresh_noise == 0.3
    with pytest.raises(ConfigError, match="the ddim sampler has no option fresh_noise"):
        make_sampler("ddim", GaussianDiffusion(), 4, fresh_noise=0.3)


def test_steps_that_end_at_zero_span_the_whole_grid():
    assert consistency_timesteps(1000, 4, ends_at_zero=True) == [0, 320, 660, 980]
    assert consistency_timesteps(1000, 2, ends_at_zero=True) == [0, 980]
    assert consistency_timesteps(1000, 1, ends_at_zero=True) == [980]  # one step: the noisiest point only
    assert consistency_timesteps(1000, 50, ends_at_zero=True) == consistency_grid(1000)
    f = GaussianConsistency(GaussianDiffusion(), mean=0.0, std=1.0)
    ConsistencySampler(GaussianDiffusion(), 4, ends_at_zero=True).sample(f, (4, 1), generator=0)
    assert f.timesteps == [980, 660, 320, 0]
    record = {"distilled": {"sampler": "consistency", "steps": 4, "fresh_noise": 0.5, "ends_at_zero": True}}
    assert sampler_options(record) == {"fresh_noise": 0.5, "ends_at_zero": True}
    assert make_sampler("consistency", GaussianDiffusion(), 4, **sampler_options(record)).schedule.num_steps == 4
