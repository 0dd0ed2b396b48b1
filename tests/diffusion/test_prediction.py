from __future__ import annotations

import pytest
import torch

from motioncraft.diffusion import GaussianDiffusion
from motioncraft.diffusion.prediction import Prediction
from motioncraft.errors import ConfigError


def test_x0_prediction_is_the_output_itself():
    out, x_t = torch.randn(2, 5, 3), torch.randn(2, 5, 3)
    assert Prediction()(out, x_t, torch.tensor([0, 999])) is out


@pytest.mark.parametrize("t", [0, 20, 500, 999])
def test_the_true_v_reads_out_as_the_true_x0(t):
    diffusion = GaussianDiffusion()
    g = torch.Generator().manual_seed(t)
    x0, noise = torch.randn(3, 8, 4, generator=g), torch.randn(3, 8, 4, generator=g)
    steps = torch.full((3,), t)
    x_t = diffusion.q_sample(x0, steps, noise)
    a, s = diffusion.sqrt_alphas_cumprod[t].float(), diffusion.sqrt_one_minus_alphas_cumprod[t].float()
    v = a * noise - s * x0
    # float32 values of order 1 through two products and a sum: a few ulps of 1
    torch.testing.assert_close(Prediction("v")(v, x_t, steps), x0, atol=1e-5, rtol=1e-5)


def test_a_zero_v_passes_x_t_through_at_low_noise_and_gives_zero_at_high_noise():
    x_t = torch.randn(2, 6, 4)
    prediction = Prediction("v")
    low = prediction(torch.zeros_like(x_t), x_t, torch.tensor([0, 0]))
    high = prediction(torch.zeros_like(x_t), x_t, torch.tensor([999, 999]))
    torch.testing.assert_close(low, x_t, rtol=1e-4, atol=0)  # √ᾱ_0 = √(1 − 1e-4)
    assert high.abs().max() < 0.01 * x_t.abs().max()
    # per-row timesteps are per row; a scalar timestep covers the batch
    mixed = prediction(torch.zeros_like(x_t), x_t, torch.tensor([0, 999]))
    torch.testing.assert_close(mixed, torch.stack([low[0], high[1]]))
    torch.testing.assert_close(prediction(torch.zeros_like(x_t), x_t, 0), low)


def test_the_schedule_decides_the_readout():
    x_t, v = torch.ones(1, 2, 2), torch.ones(1, 2, 2)
    short = Prediction("v", {"num_steps": 10})
    assert not torch.allclose(short(v, x_t, 9), Prediction("v")(v, x_t, 9))
    with pytest.raises(ValueError, match=r"0\.\.9"):
        short(v, x_t, torch.tensor([10]))


def test_an_unknown_type_or_schedule_key_is_a_config_error_naming_the_choices():
    with pytest.raises(ConfigError, match="'eps'.*x0, v"):
        Prediction("eps")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="schedule key steps; expected num_steps"):
        Prediction.from_dict({"type": "v", "schedule": {"steps": 10}})


def test_the_model_records_its_prediction_and_keeps_one_state_dict_layout():
    from motioncraft.models.config import BackboneConfig
    from motioncraft.models.text_to_motion import TextToMotionModel
    from motioncraft.testing.models import TINY_BACKBONE, TINY_TEXT

    config = BackboneConfig.named("tiny", **TINY_BACKBONE)
    plain = TextToMotionModel(config, dict(TINY_TEXT))
    v = TextToMotionModel(config, dict(TINY_TEXT), prediction=Prediction("v"))
    assert "prediction" not in plain.config()  # bundles of x0 models read as before
    assert v.config()["prediction"] == {"type": "v", "schedule": {}}
    rebuilt = TextToMotionModel.from_config(v.config())
    assert rebuilt.prediction.kind == "v"
    assert set(v.state_dict()) == set(plain.state_dict())
    rebuilt.load_state_dict(v.state_dict())

    # same weights, same output of the backbone: the readout is the only difference
    v.load_state_dict(plain.state_dict())
    plain.eval(), v.eval()
    x_t, t = torch.randn(2, 16, 322), torch.tensor([10, 900])
    with torch.no_grad():
        raw = plain(x_t, t, None)
        read = v(x_t, t, None)
    torch.testing.assert_close(read, Prediction("v")(raw, x_t, t))
