import pytest
import torch

from motioncraft.diffusion.ddim import DDIMSampler
from motioncraft.errors import ConfigError


def test_authors_setting_visits_50_respaced_steps(diffusion, oracle):
    sampler = DDIMSampler(diffusion)
    assert sampler.num_steps == 50 and sampler.eta == 0.0
    sampler.sample(oracle, (1, 2, 3), generator=0)
    assert [int(t[0]) for _, t in oracle.calls] == list(range(980, -1, -20))


def test_perfect_x0_oracle_recovers_x0(diffusion):
    x0 = torch.randn(2, 16, 322)
    seen = []

    def oracle(x_t, t):
        seen.append(x_t)
        return x0

    out = DDIMSampler(diffusion, num_steps=50).sample(oracle, x0.shape, generator=0)
    torch.testing.assert_close(out, x0)
    # deterministic DDIM moves x_t steadily towards x0
    errors = [(x - x0).norm().item() for x in seen]
    assert errors[-1] < 0.2 * errors[0]


def test_eta_zero_is_deterministic_given_x_T(diffusion, oracle):
    x_T = torch.randn(3, 4, 5)
    sampler = DDIMSampler(diffusion, num_steps=20)
    assert torch.equal(sampler.sample(oracle, x_T.shape, x_T=x_T), sampler.sample(oracle, x_T.shape, x_T=x_T))


def test_deterministic_ddim_follows_the_data_distribution(diffusion, oracle):
    x = DDIMSampler(diffusion, num_steps=50).sample(oracle, (2000, 1, 1), generator=1)
    assert x.mean().item() == pytest.approx(1.5, abs=0.04)
    assert x.std().item() == pytest.approx(0.5, rel=0.06)


def test_eta_one_is_ancestral_ddpm_on_the_same_steps(diffusion, oracle):
    from motioncraft.diffusion.ddpm import DDPMSampler

    ddim = DDIMSampler(diffusion, num_steps=30, eta=1.0).sample(oracle, (3, 4, 5), generator=2)
    ddpm = DDPMSampler(diffusion, num_steps=30).sample(oracle, (3, 4, 5), generator=2)
    torch.testing.assert_close(ddim, ddpm, atol=1e-4, rtol=1e-4)


@pytest.mark.parametrize("eta", [0.0, 0.5])
def test_seed_reproducibility(diffusion, oracle, eta):
    sampler = DDIMSampler(diffusion, num_steps=10, eta=eta)
    a = sampler.sample(oracle, (2, 4, 6), generator=11)
    b = sampler.sample(oracle, (2, 4, 6), generator=11)
    c = sampler.sample(oracle, (2, 4, 6), generator=12)
    assert torch.equal(a, b)
    assert not torch.allclose(a, c)


def test_bad_arguments(diffusion):
    with pytest.raises(ConfigError):
        DDIMSampler(diffusion, eta=-0.1)
    with pytest.raises(ConfigError):
        DDIMSampler(diffusion, num_steps=2000)
