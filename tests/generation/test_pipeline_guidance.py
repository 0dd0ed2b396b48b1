"""The pipeline's guidance: the text schedule follows the model's step count; text+control forms."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import motioncraft
from motioncraft.checkpoints import load_model, save_model
from motioncraft.diffusion.guidance import DEFAULT_GUIDANCE_FORM, GUIDANCE_FORMS, LinearGuidanceSchedule
from motioncraft.errors import ConfigError


def test_the_default_text_schedule_spans_the_models_own_diffusion_steps(model_dir, tmp_path):
    # on 7fcffa7 a 100-step model got w(t) = 1 + 6.5 t / 1000: at most 1.64 instead of 7.5
    short = save_model(
        load_model(model_dir),
        tmp_path / "model",
        extra={"diffusion": {"num_steps": 100, "beta_start": 1e-3, "beta_end": 0.05}},
    )
    pipe = motioncraft.load(short, device="cpu")
    schedule = pipe._guidance(None, ["text"])["text"]
    assert schedule == LinearGuidanceSchedule(1.0, 6.5, 100)
    torch.testing.assert_close(schedule(torch.tensor([0, 50, 100])), torch.tensor([1.0, 4.25, 7.5]))
    assert motioncraft.load(model_dir, device="cpu")._guidance(None, ["text"])["text"].num_steps == 1000


@pytest.fixture(scope="module")
def speech_pipe(model_dir, branch_dirs):
    return motioncraft.load(model_dir, branches=[branch_dirs["speech"]], device="cpu")


def _speech(seconds: float = 1.0, sr: int = 16000):
    t = np.arange(int(seconds * sr)) / sr
    return (0.3 * np.sin(2 * np.pi * 180 * t) * (0.5 + 0.5 * np.sin(2 * np.pi * 4 * t))).astype(np.float32), sr


def _condition_sets(pipe, monkeypatch, **options) -> set[frozenset[str]]:
    """The condition sets the denoiser is evaluated under during one generation."""
    seen: set[frozenset[str]] = set()
    guided = pipe.controlled.guided

    def spy(*args, **kwargs):
        adapter = guided(*args, **kwargs)

        def record(x_t, t, active):
            for row in range(x_t.shape[0]):
                seen.add(frozenset(name for name, on in active.items() if bool(on[row])))
            return adapter(x_t, t, active)

        return record

    monkeypatch.setattr(pipe.controlled, "guided", spy)
    pipe.generate("a person talks", speech=_speech(), steps=2, seed=0, **options)
    return seen


def test_nested_guidance_evaluates_text_and_control_together(speech_pipe, monkeypatch):
    seen = _condition_sets(speech_pipe, monkeypatch, guidance_form="nested")
    assert seen == {frozenset(), frozenset({"text"}), frozenset({"text", "speech"})}


def test_independent_guidance_evaluates_each_condition_alone(speech_pipe, monkeypatch):
    seen = _condition_sets(speech_pipe, monkeypatch, guidance_form="independent")
    assert seen == {frozenset(), frozenset({"text"}), frozenset({"speech"})}


def test_the_default_form_is_the_measured_one_and_recorded(speech_pipe, monkeypatch):
    assert DEFAULT_GUIDANCE_FORM in GUIDANCE_FORMS
    default = speech_pipe.generate("a person talks", speech=_speech(), steps=2, seed=0)
    chosen = speech_pipe.generate(
        "a person talks", speech=_speech(), steps=2, seed=0, guidance_form=DEFAULT_GUIDANCE_FORM
    )
    other = next(f for f in GUIDANCE_FORMS if f != DEFAULT_GUIDANCE_FORM)
    different = speech_pipe.generate("a person talks", speech=_speech(), steps=2, seed=0, guidance_form=other)
    assert torch.equal(default.data, chosen.data) and not torch.equal(default.data, different.data)
    assert default.meta["guidance_form"] == DEFAULT_GUIDANCE_FORM and different.meta["guidance_form"] == other


def test_an_unknown_form_is_refused(speech_pipe):
    with pytest.raises(ConfigError, match="unknown guidance form 'joint'; expected one of nested, independent"):
        speech_pipe.generate("a person talks", speech=_speech(), steps=1, guidance_form="joint")
