import pytest
import torch

from motioncraft.diffusion.ddim import DDIMSampler
from motioncraft.diffusion.ddpm import DDPMSampler
from motioncraft.diffusion.sampling import PinnedDenoiser, make_generator
from motioncraft.errors import ConfigError


def test_make_generator():
    assert make_generator(None) is None
    g = torch.Generator()
    assert make_generator(g) is g
    assert torch.equal(torch.randn(3, generator=make_generator(5)), torch.randn(3, generator=make_generator(5)))
    for bad in ("5", 1.5, True):
        with pytest.raises(ConfigError):
            make_generator(bad)


def test_progress_callback(diffusion, oracle):
    calls = []
    DDIMSampler(diffusion, num_steps=7).sample(oracle, (1, 2, 3), progress=lambda i, n: calls.append((i, n)))
    assert calls == [(i, 7) for i in range(1, 8)]


def test_model_kwargs_reach_the_denoiser(diffusion):
    got = []

    def denoiser(x_t, t, *, text=None):
        got.append(text)
        return torch.zeros_like(x_t)

    DDIMSampler(diffusion, num_steps=3).sample(denoiser, (1, 2, 3), model_kwargs={"text": "hi"})
    assert got == ["hi"] * 3


def test_wrong_denoiser_output_shape(diffusion):
    with pytest.raises(ValueError, match="denoiser returned shape"):
        DDIMSampler(diffusion, num_steps=3).sample(lambda x, t: x[:, :1], (1, 2, 3))


@pytest.mark.parametrize("make", [lambda d: DDIMSampler(d, num_steps=25), lambda d: DDPMSampler(d, num_steps=25)])
def test_inpainting_keeps_known_values_and_noises_them_per_step(diffusion, oracle, make):
    sampler = make(diffusion)
    known = torch.full((2, 10, 4), 100.0)
    mask = torch.zeros(2, 10, 4, dtype=torch.bool)
    mask[:, :3] = True  # first 3 frames known (outpainting a continuation)
    out = sampler.sample(oracle, known.shape, generator=0, inpaint=(known, mask))
    assert torch.equal(out[mask], known[mask])
    assert out[~mask].abs().max() < 10  # the rest is generated from the N(1.5, 0.5²) oracle
    for x_t, t in oracle.calls:
        scale = diffusion.gather("sqrt_alphas_cumprod", t, x_t)
        noise = (x_t - scale * known) / diffusion.gather("sqrt_one_minus_alphas_cumprod", t, x_t)
        assert noise[mask].abs().max() < 6  # known region is q_sample(known, t): unit-variance noise


def test_inpainting_is_seeded_and_accepts_a_broadcast_mask(diffusion, oracle):
    sampler = DDIMSampler(diffusion, num_steps=10)
    known = torch.randn(2, 6, 5)
    frame_mask = torch.tensor([True, True, False, False, False, False])[None, :, None]
    a = sampler.sample(oracle, known.shape, generator=4, inpaint=(known, frame_mask))
    b = sampler.sample(oracle, known.shape, generator=4, inpaint=(known, frame_mask))
    assert torch.equal(a, b)
    assert torch.equal(a[:, :2], known[:, :2])


@pytest.mark.parametrize(
    "inpaint",
    [
        (torch.zeros(1, 2, 4), torch.ones(1, 2, 3, dtype=torch.bool)),
        (torch.zeros(1, 2, 3), torch.ones(1, 2, 3)),
        (torch.zeros(1, 2, 3), torch.ones(1, 5, 3, dtype=torch.bool)),
        (torch.zeros(1, 2, 3),),
    ],
)
def test_bad_inpaint_arguments(diffusion, oracle, inpaint):
    with pytest.raises(ValueError, match="inpaint"):
        DDIMSampler(diffusion, num_steps=3).sample(oracle, (1, 2, 3), inpaint=inpaint)


def test_x_T_shape_is_checked(diffusion, oracle):
    with pytest.raises(ValueError, match="x_T"):
        DDIMSampler(diffusion, num_steps=3).sample(oracle, (1, 2, 3), x_T=torch.zeros(1, 2, 4))


def test_sampling_runs_without_autograd(diffusion):
    w = torch.ones((), requires_grad=True)
    out = DDIMSampler(diffusion, num_steps=3).sample(lambda x, t: x * w, (1, 2, 3), generator=0)
    assert not out.requires_grad


def test_pinned_values_hold_at_every_step_and_in_the_sample(diffusion, oracle):
    mask = torch.tensor([False, True, False])
    seen = []

    def denoiser(x_t, t):
        out = oracle(x_t, t)
        seen.append(out)
        return out

    pinned = PinnedDenoiser(denoiser, mask, value=0.0)
    calls = []
    sample = DDIMSampler(diffusion, num_steps=6).sample(
        lambda x_t, t: calls.append(pinned(x_t, t)) or calls[-1], (2, 4, 3), generator=0
    )
    assert len(calls) == 6 and all(not c[..., 1].any() and c[..., 0].abs().min() > 0 for c in calls)
    assert all(s[..., 1].abs().min() > 0 for s in seen)  # the wrapped denoiser's own prediction was not zero
    assert torch.equal(sample[..., 1], torch.zeros(2, 4))
    free = DDIMSampler(diffusion, num_steps=6).sample(oracle, (2, 4, 3), generator=0)
    torch.testing.assert_close(sample[..., ::2], free[..., ::2])  # values are independent here: the rest is as before
    with pytest.raises(ValueError, match="bool"):
        PinnedDenoiser(denoiser, mask.float())


def test_a_correction_edits_every_x0_and_its_last_return_is_the_sample(diffusion, oracle):
    seen = []

    def correct(x_t, x0, index):
        seen.append(index)
        return torch.full_like(x0, 0.25)

    x = DDIMSampler(diffusion, num_steps=5).sample(oracle, (1, 4, 3), generator=0, correct=correct)
    assert seen == [4, 3, 2, 1, 0]
    assert torch.allclose(x, torch.full_like(x, 0.25))
