import pytest
import torch

from motioncraft.diffusion.ddpm import DDPMSampler
from motioncraft.errors import ConfigError


def test_default_is_the_full_schedule(diffusion):
    assert DDPMSampler(diffusion).num_steps == 1000


def test_samples_follow_the_data_distribution(diffusion, oracle):
    x = DDPMSampler(diffusion).sample(oracle, (2000, 1, 1), generator=0)
    assert x.mean().item() == pytest.approx(1.5, abs=0.04)
    assert x.std().item() == pytest.approx(0.5, rel=0.06)
    assert len(oracle.calls) == 1000
    assert oracle.calls[0][1].tolist() == [999] * 2000 and oracle.calls[-1][1].tolist() == [0] * 2000


def test_perfect_x0_denoiser_returns_x0(diffusion):
    x0 = torch.randn(2, 8, 322)
    out = DDPMSampler(diffusion, num_steps=20).sample(lambda x, t: x0, x0.shape, generator=3)
    torch.testing.assert_close(out, x0)


def test_seed_reproducibility(diffusion, oracle):
    sampler = DDPMSampler(diffusion, num_steps=25)
    a = sampler.sample(oracle, (2, 4, 6), generator=7)
    b = sampler.sample(oracle, (2, 4, 6), generator=torch.Generator().manual_seed(7))
    c = sampler.sample(oracle, (2, 4, 6), generator=8)
    assert torch.equal(a, b)
    assert not torch.allclose(a, c)


def test_large_variance_option(diffusion, oracle):
    out = DDPMSampler(diffusion, num_steps=25, variance="large").sample(oracle, (2, 3, 4), generator=0)
    assert torch.isfinite(out).all()
    with pytest.raises(ConfigError):
        DDPMSampler(diffusion, variance="medium")


def test_respaced_ddpm_calls_the_model_with_training_timesteps(diffusion, oracle):
    DDPMSampler(diffusion, num_steps=10).sample(oracle, (1, 2, 3), generator=0)
    assert [int(t[0]) for _, t in oracle.calls] == list(range(900, -1, -100))
