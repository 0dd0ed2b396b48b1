import pytest
import torch

from motioncraft.diffusion.ddim import DDIMSampler
from motioncraft.diffusion.guidance import (
    DEFAULT_GUIDANCE_FORM,
    GUIDANCE_FORMS,
    ClassifierFreeGuidance,
    GuidanceTerm,
    LinearGuidanceSchedule,
    compositional_terms,
    condition_dropout,
    guidance_terms,
    motioncraft_guidance_schedule,
    nested_terms,
    tile_rows,
)
from motioncraft.errors import ConfigError

B, F, D = 3, 4, 5
TEXT = torch.arange(B * F * D, dtype=torch.float32).reshape(B, F, D) / 10
SPEECH = torch.linspace(-1, 1, B * F * D).reshape(B, F, D)
BOTH = 0.25  # interaction term when both conditions are on


class FakeModel:
    """x̂ = x_t + TEXT·text + SPEECH·speech + BOTH·text·speech, row by row; counts its calls."""

    def __init__(self):
        self.calls: list[int] = []

    def __call__(self, x_t, t, active):
        self.calls.append(x_t.shape[0])
        rows = x_t.shape[0]
        on = {
            name: active.get(name, torch.zeros(rows, dtype=torch.bool)).float()[:, None, None]
            for name in ("text", "speech")
        }
        return (
            x_t
            + on["text"] * tile_rows(TEXT, rows)
            + on["speech"] * tile_rows(SPEECH, rows)
            + BOTH * on["text"] * on["speech"]
        )


def evaluate(model, rows_active, x_t):
    """The model's output for one condition set, for comparison."""
    return model(x_t, torch.zeros(B, dtype=torch.long), {k: torch.full((B,), v) for k, v in rows_active.items()})


@pytest.fixture
def x_t():
    return torch.randn(B, F, D, generator=torch.Generator().manual_seed(0))


def test_weight_one_is_the_conditional_output(x_t):
    model = FakeModel()
    out = ClassifierFreeGuidance(model, {"text": 1.0})(x_t, torch.full((B,), 500))
    torch.testing.assert_close(out, evaluate(model, {"text": True}, x_t))


def test_weight_zero_is_the_unconditional_output(x_t):
    model = FakeModel()
    out = ClassifierFreeGuidance(model, {"text": 0.0})(x_t, torch.full((B,), 500))
    torch.testing.assert_close(out, evaluate(model, {"text": False}, x_t))


def test_ordinary_cfg_in_one_doubled_batch(x_t):
    model = FakeModel()
    cfg = ClassifierFreeGuidance(model, {"text": 2.5})
    out = cfg(x_t, torch.full((B,), 10))
    assert model.calls == [2 * B]
    uncond, cond = evaluate(model, {"text": False}, x_t), evaluate(model, {"text": True}, x_t)
    torch.testing.assert_close(out, uncond + 2.5 * (cond - uncond))


def test_max_batch_splits_the_passes(x_t):
    model = FakeModel()
    out = ClassifierFreeGuidance(model, {"text": 2.5}, max_batch=B)(x_t, torch.full((B,), 10))
    assert model.calls == [B, B]
    torch.testing.assert_close(out, ClassifierFreeGuidance(FakeModel(), {"text": 2.5})(x_t, torch.full((B,), 10)))


def test_timestep_schedule_weights_each_row(x_t):
    model = FakeModel()
    t = torch.tensor([0, 500, 1000])
    out = ClassifierFreeGuidance(model, {"text": motioncraft_guidance_schedule()})(x_t, t)
    w = torch.tensor([1.0, 4.25, 7.5])[:, None, None]
    torch.testing.assert_close(out, x_t + w * TEXT)


def test_linear_schedule_values():
    w = motioncraft_guidance_schedule()
    assert w == LinearGuidanceSchedule(1.0, 6.5, 1000)
    torch.testing.assert_close(w(torch.tensor([0, 200, 999])), torch.tensor([1.0, 2.3, 1 + 6.5 * 0.999]))


def test_the_schedule_spans_any_number_of_diffusion_steps():
    # 7fcffa7 fixed T = 1000 whatever the model's schedule
    w = motioncraft_guidance_schedule(100)
    assert w == LinearGuidanceSchedule(1.0, 6.5, 100)
    torch.testing.assert_close(w(torch.tensor([0, 50, 100])), torch.tensor([1.0, 4.25, 7.5]))
    for bad in (0, 2.5, True):
        with pytest.raises(ConfigError, match="positive number of diffusion steps"):
            motioncraft_guidance_schedule(bad)


def test_weights_are_float32_on_the_device_never_float64(float64_off_cpu):
    # 7fcffa7 made the weights in float64 on the model's device, which MPS does not have
    t = torch.zeros(B, dtype=torch.long, device="meta")
    x = torch.zeros(B, F, D, device="meta")
    with float64_off_cpu() as seen:
        assert motioncraft_guidance_schedule()(t).dtype == torch.float32
        out = ClassifierFreeGuidance(lambda x_t, t, active: x_t, {"text": motioncraft_guidance_schedule(), "a": 2.0})(
            x, t
        )
    assert out.dtype == torch.float32 and out.device.type == "meta"
    assert seen == []


def test_guidance_forms_by_name():
    weights = {"text": 2.0, "speech": 3.0}
    assert set(GUIDANCE_FORMS) == {"nested", "independent"} and DEFAULT_GUIDANCE_FORM in GUIDANCE_FORMS
    assert guidance_terms(weights, "nested") == nested_terms(weights)
    assert guidance_terms(weights, "independent") == compositional_terms(weights)
    with pytest.raises(ConfigError, match="unknown guidance form 'joint'"):
        guidance_terms(weights, "joint")


def test_compositional_multi_condition(x_t):
    model = FakeModel()
    cfg = ClassifierFreeGuidance(model, {"text": 2.0, "speech": lambda t: 0.5 + t / 1000})
    t = torch.tensor([0, 1000, 500])
    out = cfg(x_t, t)
    assert model.calls == [3 * B]  # ∅, {text}, {speech} in one call
    assert set(cfg.condition_sets) == {frozenset(), frozenset({"text"}), frozenset({"speech"})}
    un = evaluate(model, {"text": False, "speech": False}, x_t)
    te = evaluate(model, {"text": True, "speech": False}, x_t)
    sp = evaluate(model, {"text": False, "speech": True}, x_t)
    w_s = (0.5 + t / 1000)[:, None, None]
    torch.testing.assert_close(out, un + 2.0 * (te - un) + w_s * (sp - un))
    # no interaction term: the jointly-conditioned pass is never used by the compositional form
    torch.testing.assert_close(out, x_t + 2.0 * TEXT + w_s * SPEECH)


def test_nested_terms_use_the_joint_condition(x_t):
    model = FakeModel()
    out = ClassifierFreeGuidance(model, nested_terms({"text": 2.0, "speech": 3.0}))(
        x_t, torch.zeros(B, dtype=torch.long)
    )
    un = evaluate(model, {"text": False, "speech": False}, x_t)
    te = evaluate(model, {"text": True, "speech": False}, x_t)
    both = evaluate(model, {"text": True, "speech": True}, x_t)
    torch.testing.assert_close(out, un + 2.0 * (te - un) + 3.0 * (both - te))


def test_terms_helpers():
    assert compositional_terms({"a": 1.0}) == (GuidanceTerm(frozenset({"a"}), frozenset(), 1.0),)
    nested = nested_terms({"a": 1.0, "b": 2.0})
    assert nested[1] == GuidanceTerm(frozenset({"a", "b"}), frozenset({"a"}), 2.0)


def test_unmentioned_conditions_are_left_to_the_model(x_t):
    seen = []

    def model(x, t, active):
        seen.append(set(active))
        return x

    ClassifierFreeGuidance(model, {"text": 2.0})(x_t, torch.zeros(B, dtype=torch.long))
    assert seen == [{"text"}]


@pytest.mark.parametrize("weights", [{}, [1.0], {"text": "strong"}])
def test_bad_weights(weights):
    with pytest.raises(ConfigError):
        ClassifierFreeGuidance(FakeModel(), weights)


def test_bad_model_output_shape(x_t):
    with pytest.raises(ValueError, match="stacked input"):
        ClassifierFreeGuidance(lambda x, t, a: x[:B], {"text": 2.0})(x_t, torch.zeros(B, dtype=torch.long))


def test_guidance_is_a_denoiser_for_the_samplers():
    from motioncraft.diffusion.schedule import GaussianDiffusion

    target = torch.randn(B, F, D)

    def model(x, t, active):
        return tile_rows(target, x.shape[0]) * active["text"].float()[:, None, None]

    out = DDIMSampler(GaussianDiffusion(), num_steps=10).sample(ClassifierFreeGuidance(model, {"text": 2.0}), (B, F, D))
    torch.testing.assert_close(out, 2.0 * target)


def test_condition_dropout():
    keep = condition_dropout(20000, 0.1, generator=torch.Generator().manual_seed(0))
    assert keep.dtype == torch.bool and keep.shape == (20000,)
    assert (~keep).float().mean().item() == pytest.approx(0.1, abs=0.01)
    again = condition_dropout(20000, 0.1, generator=torch.Generator().manual_seed(0))
    assert torch.equal(keep, again)
    assert bool(condition_dropout(100, 0.0).all()) and not bool(condition_dropout(100, 1.0).any())
    for bad in (-0.1, 1.5):
        with pytest.raises(ConfigError):
            condition_dropout(4, bad)


def test_tile_rows():
    x = torch.tensor([[1.0], [2.0]])
    assert tile_rows(x, 6).flatten().tolist() == [1.0, 2.0, 1.0, 2.0, 1.0, 2.0]
    with pytest.raises(ValueError):
        tile_rows(x, 5)
