import math

import pytest
import torch

from motioncraft.diffusion.schedule import GaussianDiffusion, space_timesteps, x0_loss
from motioncraft.errors import ConfigError


def test_linear_schedule_values():
    d = GaussianDiffusion()
    assert d.num_steps == 1000
    assert d.betas.dtype == torch.float64
    assert d.betas[0].item() == pytest.approx(1e-4, abs=1e-12)
    assert d.betas[-1].item() == pytest.approx(0.02, abs=1e-12)
    acp = d.alphas_cumprod
    assert bool((acp[1:] < acp[:-1]).all())
    assert 0 < acp[-1].item() < 1e-3 < acp[0].item() < 1
    assert torch.equal(d.timesteps, torch.arange(1000))


def test_cosine_schedule_is_monotone_and_bounded():
    d = GaussianDiffusion(100, schedule="cosine")
    assert bool((d.alphas_cumprod[1:] < d.alphas_cumprod[:-1]).all())
    assert bool((d.betas <= 0.999).all())


@pytest.mark.parametrize(
    "kwargs", [{"schedule": "quadratic"}, {"num_steps": 0}, {"beta_start": 0.1, "beta_end": 0.01}, {"beta_end": 1.0}]
)
def test_bad_schedule_arguments(kwargs):
    with pytest.raises(ConfigError):
        GaussianDiffusion(**kwargs)


def test_q_sample_statistics():
    d = GaussianDiffusion()
    g = torch.Generator().manual_seed(0)
    x0 = torch.full((20000, 1, 1), 2.0, dtype=torch.float64)
    for step in (0, 250, 999):
        xt = d.q_sample(x0, step, generator=g)
        acp = d.alphas_cumprod[step].item()
        assert xt.mean().item() == pytest.approx(math.sqrt(acp) * 2.0, abs=0.03)
        assert xt.var().item() == pytest.approx(1 - acp, rel=0.05, abs=1e-5)


def test_q_sample_per_sample_timesteps_and_noise_roundtrip():
    d = GaussianDiffusion()
    x0, noise = torch.randn(3, 4, 5), torch.randn(3, 4, 5)
    t = torch.tensor([0, 500, 999])
    xt = d.q_sample(x0, t, noise)
    for b in range(3):
        a = d.alphas_cumprod[t[b]].item()
        torch.testing.assert_close(xt[b], math.sqrt(a) * x0[b] + math.sqrt(1 - a) * noise[b])
    torch.testing.assert_close(d.predict_noise_from_x0(xt, t, x0), noise, atol=2e-4, rtol=1e-4)
    torch.testing.assert_close(d.predict_x0_from_noise(xt, t, noise), x0, atol=2e-3, rtol=1e-4)


def test_posterior_matches_gaussian_conditioning():
    d = GaussianDiffusion()
    x0, xt = torch.randn(2, 3, 4, dtype=torch.float64), torch.randn(2, 3, 4, dtype=torch.float64)
    t = torch.tensor([10, 700])
    mean, var, log_var = d.posterior_mean_variance(x0, xt, t)
    for b in range(2):
        i = int(t[b])
        beta, acp_prev = d.betas[i].item(), d.alphas_cumprod[i - 1].item()
        precision = 1 / (1 - acp_prev) + (1 - beta) / beta
        expected_var = 1 / precision
        expected_mean = expected_var * (
            math.sqrt(acp_prev) * x0[b] / (1 - acp_prev) + math.sqrt(1 - beta) * xt[b] / beta
        )
        torch.testing.assert_close(mean[b], expected_mean)
        assert var[b].item() == pytest.approx(expected_var, rel=1e-9)
        assert log_var[b].item() == pytest.approx(math.log(expected_var), rel=1e-9)
    # t = 0: the posterior is x0 itself, with a finite (clipped) log-variance
    mean0, var0, log_var0 = d.posterior_mean_variance(x0, xt, 0)
    torch.testing.assert_close(mean0, x0)
    assert var0.item() == 0 and math.isfinite(log_var0.item())


def test_gather_casts_to_the_tensor_dtype():
    d = GaussianDiffusion()
    x = torch.zeros(2, 3, 4, dtype=torch.float32)
    c = d.gather("sqrt_alphas_cumprod", torch.tensor([1, 2]), x)
    assert c.dtype == torch.float32 and c.shape == (2, 1, 1)


def test_space_timesteps():
    assert space_timesteps(1000, 50) == list(range(0, 1000, 20))
    trailing = space_timesteps(1000, 50, "trailing")
    assert len(trailing) == 50 and trailing[-1] == 999 and trailing == sorted(trailing)
    assert len(space_timesteps(1000, 300)) == 300
    with pytest.raises(ConfigError):
        space_timesteps(1000, 0)
    with pytest.raises(ConfigError):
        space_timesteps(1000, 10, "sideways")


def test_respacing_keeps_marginals_and_maps_timesteps():
    d = GaussianDiffusion()
    keep = space_timesteps(1000, 50)
    r = d.respace(keep)
    assert r.num_steps == 50
    torch.testing.assert_close(r.alphas_cumprod, d.alphas_cumprod[keep])
    assert torch.equal(r.model_timesteps(torch.tensor([0, 49])), torch.tensor([0, 980]))
    x0, noise = torch.randn(2, 3, 4), torch.randn(2, 3, 4)
    torch.testing.assert_close(r.q_sample(x0, 10, noise), d.q_sample(x0, 200, noise))
    # respacing a respaced schedule composes the timestep maps
    rr = r.respace([0, 10, 49])
    assert torch.equal(rr.timesteps, torch.tensor([0, 200, 980]))
    torch.testing.assert_close(rr.alphas_cumprod, d.alphas_cumprod[[0, 200, 980]])
    with pytest.raises(ConfigError):
        d.respace([5, 1000])


def test_sample_timesteps_range_and_seed():
    d = GaussianDiffusion(10)
    a = d.sample_timesteps(500, generator=torch.Generator().manual_seed(1))
    b = d.sample_timesteps(500, generator=torch.Generator().manual_seed(1))
    assert torch.equal(a, b) and a.min() >= 0 and a.max() <= 9 and a.dtype == torch.long


# ------------------------------------------------------------------------------------------ loss
def test_x0_loss_without_masks_is_mse():
    pred, target = torch.randn(2, 5, 7), torch.randn(2, 5, 7)
    torch.testing.assert_close(x0_loss(pred, target), torch.nn.functional.mse_loss(pred, target))


def test_x0_loss_hand_example():
    pred = torch.zeros(1, 2, 3)
    target = torch.tensor([[[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]])
    dim_mask = torch.tensor([True, False, True])
    frame_mask = torch.tensor([[True, False]])
    assert x0_loss(pred, target, dim_mask, frame_mask).item() == pytest.approx((1 + 9) / 2)


def test_masked_values_change_neither_loss_nor_gradient():
    g = torch.Generator().manual_seed(0)
    target = torch.randn(2, 6, 322, generator=g)
    base = torch.randn(2, 6, 322, generator=g)
    dim_mask = torch.ones(322, dtype=torch.bool)
    dim_mask[159:309] = False  # no face, as in HumanML3D
    frame_mask = torch.tensor([[True] * 6, [True] * 4 + [False] * 2])
    valid = dim_mask[None, None, :] & frame_mask[..., None]

    def loss_and_grad(pred_values, target_values):
        pred = pred_values.clone().requires_grad_(True)
        loss = x0_loss(pred, target_values, dim_mask, frame_mask)
        loss.backward()
        return loss.detach(), pred.grad

    loss_a, grad_a = loss_and_grad(base, target)
    garbage = torch.where(valid, base, torch.full_like(base, float("nan")))
    target_garbage = torch.where(valid, target, torch.full_like(target, 1e30))
    loss_b, grad_b = loss_and_grad(garbage, target_garbage)
    assert torch.equal(loss_a, loss_b)
    assert torch.equal(grad_a, grad_b)
    assert bool((grad_a[~valid] == 0).all()) and bool((grad_a[valid] != 0).all())
    # the value is the mean over valid entries only
    expected = ((base - target)[valid] ** 2).mean()
    torch.testing.assert_close(loss_a, expected)
    # and changing a valid value does change it
    moved = base.clone()
    moved[0, 0, 0] += 1.0
    assert not torch.equal(loss_and_grad(moved, target)[0], loss_a)


def test_x0_loss_row_weights_make_a_weighted_mean_over_samples():
    pred = torch.zeros(2, 3, 4)
    target = torch.stack([torch.full((3, 4), 1.0), torch.full((3, 4), 3.0)])  # squared errors 1 and 9
    assert x0_loss(pred, target).item() == pytest.approx(5.0)
    assert x0_loss(pred, target, row_weights=torch.tensor([3.0, 1.0])).item() == pytest.approx((3 + 9) / 4)
    # with value weights too: each entry weighs their product
    weights = torch.tensor([2.0, 0.0, 0.0, 0.0])
    both = x0_loss(pred, target, weights=weights, row_weights=torch.tensor([3.0, 1.0]))
    assert both.item() == pytest.approx((6 * 1 + 2 * 9) / (6 + 2))
    with pytest.raises(ValueError, match="row_weights"):
        x0_loss(pred, target, row_weights=torch.ones(3))


def test_x0_loss_per_sample_dim_mask_and_all_masked():
    pred, target = torch.zeros(2, 3, 4), torch.ones(2, 3, 4)
    dim_mask = torch.tensor([[True, True, False, False], [False, False, False, False]])
    assert x0_loss(pred, target, dim_mask).item() == pytest.approx(1.0)
    none = x0_loss(pred.requires_grad_(True), target, torch.zeros(4, dtype=torch.bool))
    none.backward()
    assert none.item() == 0.0 and bool((pred.grad == 0).all())


@pytest.mark.parametrize(
    ("dim_mask", "frame_mask"),
    [(torch.ones(5, dtype=torch.bool), None), (None, torch.ones(2, 4, dtype=torch.bool))],
)
def test_x0_loss_rejects_wrong_mask_shapes(dim_mask, frame_mask):
    with pytest.raises(ValueError):
        x0_loss(torch.zeros(2, 3, 4), torch.zeros(2, 3, 4), dim_mask, frame_mask)
