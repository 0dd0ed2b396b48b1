import pytest
import torch

from motioncraft.diffusion.ddim import DDIMSampler
from motioncraft.diffusion.ddpm import DDPMSampler
from motioncraft.diffusion.dpm_solver import DPM_SPACINGS, DPMSolverSampler, uniform_lambda_timesteps
from motioncraft.errors import ConfigError

MEAN, STD = 1.5, 0.5


def exact_ode_solution(sampler, x_T):
    """The probability-flow ODE's end point from ``x_T`` at the sampler's first step, for x0 ~ N(MEAN, STD²).

    The marginal at ``t`` is N(√ᾱ MEAN, ᾱ STD² + 1 - ᾱ) and the flow maps standardised values to standardised
    values, so the ODE is solved in closed form.
    """
    a = float(sampler.schedule.alphas_cumprod[-1])
    return MEAN + STD * (x_T - a**0.5 * MEAN) / (a * STD**2 + 1 - a) ** 0.5


@pytest.fixture
def x_T():
    return torch.randn(4000, 1, 1, generator=torch.Generator().manual_seed(0), dtype=torch.float64)


@pytest.mark.parametrize("steps", [10, 20])
def test_second_order_lands_much_closer_to_the_exact_ode_solution_than_ddim(diffusion, oracle, x_T, steps):
    ddim, dpm = DDIMSampler(diffusion, num_steps=steps), DPMSolverSampler(diffusion, num_steps=steps)
    ddim_error = (ddim.sample(oracle, x_T.shape, x_T=x_T) - exact_ode_solution(ddim, x_T)).abs().max()
    dpm_error = (dpm.sample(oracle, x_T.shape, x_T=x_T) - exact_ode_solution(dpm, x_T)).abs().max()
    assert dpm_error < ddim_error / 4


def test_it_converges_to_the_1000_step_ddim_solution(diffusion, oracle, x_T):
    reference = DDIMSampler(diffusion, num_steps=1000).sample(oracle, x_T.shape, x_T=x_T)
    errors = [
        (DPMSolverSampler(diffusion, num_steps=n).sample(oracle, x_T.shape, x_T=x_T) - reference).abs().max()
        for n in (5, 10, 20, 50)
    ]
    assert errors[0] > errors[1] > errors[2] > errors[3]
    assert errors[2] < 0.05


@pytest.mark.parametrize("spacing", ["leading", "trailing"])
def test_first_order_is_deterministic_ddim(diffusion, oracle, x_T, spacing):
    ddim = DDIMSampler(diffusion, num_steps=10, spacing=spacing).sample(oracle, x_T.shape, x_T=x_T)
    dpm = DPMSolverSampler(diffusion, num_steps=10, order=1, spacing=spacing).sample(oracle, x_T.shape, x_T=x_T)
    torch.testing.assert_close(dpm, ddim, rtol=0, atol=1e-12)


def test_first_step_is_first_order_and_later_steps_use_the_previous_prediction(diffusion, oracle):
    x_T = torch.randn(2, 3, 4, generator=torch.Generator().manual_seed(1))
    first, second = DPMSolverSampler(diffusion, 6, order=1), DPMSolverSampler(diffusion, 6)
    oracle.calls.clear()
    a = first.sample(oracle, x_T.shape, x_T=x_T)
    calls_first = list(oracle.calls)
    oracle.calls.clear()
    b = second.sample(oracle, x_T.shape, x_T=x_T)
    assert torch.equal(calls_first[0][0], oracle.calls[0][0]) and torch.equal(calls_first[1][0], oracle.calls[1][0])
    assert not torch.allclose(calls_first[2][0], oracle.calls[2][0])  # the 2nd step was second order
    assert not torch.allclose(a, b)


def test_a_sampler_keeps_no_state_between_calls(diffusion, oracle):
    sampler = DPMSolverSampler(diffusion, num_steps=8)
    a = sampler.sample(oracle, (2, 4, 6), generator=3)
    sampler.sample(oracle, (5, 1, 1), generator=9)  # a different call in between
    assert torch.equal(a, sampler.sample(oracle, (2, 4, 6), generator=3))


def test_same_seed_bit_identical_other_seed_different(diffusion, oracle):
    sampler = DPMSolverSampler(diffusion, num_steps=10)
    a = sampler.sample(oracle, (2, 4, 6), generator=11)
    assert torch.equal(a, sampler.sample(oracle, (2, 4, 6), generator=11))
    assert not torch.allclose(a, sampler.sample(oracle, (2, 4, 6), generator=12))


def test_follows_the_data_distribution(diffusion, oracle):
    x = DPMSolverSampler(diffusion, num_steps=10).sample(oracle, (4000, 1, 1), generator=1)
    assert x.mean().item() == pytest.approx(MEAN, abs=0.03)
    assert x.std().item() == pytest.approx(STD, rel=0.05)


def test_inpainting_holds_the_known_values(diffusion, oracle):
    known = torch.full((2, 10, 4), 100.0)
    mask = torch.zeros(2, 10, 4, dtype=torch.bool)
    mask[:, :3] = True
    out = DPMSolverSampler(diffusion, num_steps=10).sample(oracle, known.shape, generator=0, inpaint=(known, mask))
    assert torch.equal(out[mask], known[mask])
    assert out[~mask].abs().max() < 10
    for x_t, t in oracle.calls:  # the known region is fed to the network as q_sample(known, t)
        noise = (x_t - diffusion.gather("sqrt_alphas_cumprod", t, x_t) * known) / diffusion.gather(
            "sqrt_one_minus_alphas_cumprod", t, x_t
        )
        assert noise[mask].abs().max() < 6


def test_progress_and_model_kwargs(diffusion):
    calls, seen = [], []

    def denoiser(x_t, t, *, text=None):
        seen.append(text)
        return torch.zeros_like(x_t)

    DPMSolverSampler(diffusion, num_steps=4).sample(
        denoiser, (1, 2, 3), model_kwargs={"text": "hi"}, progress=lambda i, n: calls.append((i, n))
    )
    assert calls == [(i, 4) for i in range(1, 5)] and seen == ["hi"] * 4


def test_uniform_lambda_spacing(diffusion):
    steps = uniform_lambda_timesteps(diffusion, 10)
    assert len(steps) == 10 and steps[0] == 0 and steps[-1] == diffusion.num_steps - 1
    lam = 0.5 * (diffusion.alphas_cumprod.log() - (1 - diffusion.alphas_cumprod).log())[steps]
    gaps = (lam[:-1] - lam[1:]).tolist()
    assert max(gaps) < 1.3 * min(gaps)  # near-uniform in λ, far from uniform in t
    assert len(uniform_lambda_timesteps(diffusion, 1000)) == 1000
    visited = DPMSolverSampler(diffusion, num_steps=10).schedule.timesteps.tolist()
    assert visited == steps


def test_the_last_step_returns_the_prediction(diffusion):
    x0 = torch.randn(2, 3, 4)
    out = DPMSolverSampler(diffusion, num_steps=7).sample(lambda x, t: x0, x0.shape, generator=0)
    torch.testing.assert_close(out, x0)


def test_ddim_and_ddpm_still_take_one_step_each(diffusion, oracle):
    for sampler in (DDIMSampler(diffusion, num_steps=5), DDPMSampler(diffusion, num_steps=5)):
        assert sampler.stepper() == sampler.step


def test_bad_arguments(diffusion):
    assert "lambda" in DPM_SPACINGS
    with pytest.raises(ConfigError, match="order"):
        DPMSolverSampler(diffusion, order=3)
    with pytest.raises(ConfigError, match="spacing 'linear'"):
        DPMSolverSampler(diffusion, spacing="linear")
    with pytest.raises(ConfigError, match="sampling steps"):
        DPMSolverSampler(diffusion, num_steps=0)
