"""The conformance suite passes a correct fake modality and catches deliberately broken ones."""

from __future__ import annotations

import dataclasses
import sys
import types

import numpy as np
import pytest
import torch
from torch import nn
from torchmetrics import Metric

import motioncraft.models.control_branch as control_branch
from motioncraft.data.windows import FixedWindows
from motioncraft.plugins.spec import BranchDefaults, ModalitySpec
from motioncraft.testing import (
    ConformanceSuite,
    check_encoder,
    check_features,
    check_scoring,
    check_spec,
    check_training,
    check_zero_init,
    run_conformance,
)

MODULE = "fake_conformance_modality"
DIM = 3
SAMPLE_RATE = 300  # 10 samples per 30 fps frame
SIGNAL = np.random.default_rng(0).standard_normal((2 * SAMPLE_RATE, DIM)).astype(np.float32)


# -- a correct modality: per-frame means of a 3-channel signal, a per-frame linear encoder ------------------------
def extract(source, sample_rate=None):
    x = np.asarray(source, dtype=np.float64)
    step = int(sample_rate or SAMPLE_RATE) // 30
    frames = len(x) // step
    return x[: frames * step].reshape(frames, step, DIM).mean(axis=1).astype(np.float32)


class GoodEncoder(nn.Module):
    def __init__(self, feature_dim, out_dim, feature_rate, motion_fps=30.0):
        super().__init__()
        self.out_dim, self.feature_rate = out_dim, feature_rate
        self.linear = nn.Linear(feature_dim, out_dim)
        self.register_buffer("mean", torch.zeros(feature_dim))

    def set_feature_stats(self, mean, std):
        self.mean.copy_(torch.as_tensor(mean))

    def forward(self, features, mask=None, num_frames=None):
        valid = torch.ones(features.shape[:2]) if mask is None else mask.float()
        out = self.linear(features - self.mean) * valid[..., None]
        frames = features.shape[1] if num_frames is None else num_frames
        return nn.functional.pad(out[:, :frames], (0, 0, 0, max(0, frames - out.shape[1])))


class GoodWindows(FixedWindows):
    def __init__(self, store, split, window=32, stride=32, **kwargs):
        super().__init__(store, split, "fakemod", window, stride, **kwargs)


def good_beats(features, feature_rate):
    return np.flatnonzero(features[:, 0] > 1.0) / feature_rate


class MeanSpeed(Metric):
    key = "mean_speed"
    higher_is_better = False
    full_state_update = False

    def __init__(self):
        super().__init__()
        self.add_state("total", default=torch.zeros((), dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("num_samples", default=torch.zeros((), dtype=torch.long), dist_reduce_fx="sum")

    def update(self, motion, batch):
        assert set(batch) >= {"motion", "frame_mask", "cond", "cond_mask", "rate"}
        self.total += motion.double().diff(dim=1).abs().mean()
        self.num_samples += 1

    def compute(self):
        return {"mean_speed": self.total / self.num_samples, "num_samples": self.num_samples}


# -- broken variants -------------------------------------------------------------------------------------------
def extract_wrong_dim(source, sample_rate=None):
    return np.concatenate([extract(source, sample_rate)] * 2, axis=1)


def extract_float64(source, sample_rate=None):
    return extract(source, sample_rate).astype(np.float64)


def extract_twice_the_rate(source, sample_rate=None):
    return np.repeat(extract(source, sample_rate), 2, axis=0)


def extract_random(source, sample_rate=None):
    return extract(source, sample_rate) + np.random.default_rng().random(1).astype(np.float32)


class IgnoresNumFrames(GoodEncoder):
    def forward(self, features, mask=None, num_frames=None):
        return super().forward(features, mask)


class NoFeatureStats(nn.Module):
    def __init__(self, feature_dim, out_dim, feature_rate, motion_fps=30.0):
        super().__init__()
        self.inner = GoodEncoder(feature_dim, out_dim, feature_rate, motion_fps)

    def forward(self, features, mask=None, num_frames=None):
        return self.inner(features, mask, num_frames)


class LeaksPadding(GoodEncoder):
    """Smooths over time before masking, so padded frames reach their valid neighbours."""

    def forward(self, features, mask=None, num_frames=None):
        smooth = nn.functional.avg_pool1d(features.transpose(1, 2), 3, 1, 1, count_include_pad=False).transpose(1, 2)
        return super().forward(smooth, mask, num_frames)


class MixesBatchRows(GoodEncoder):
    def forward(self, features, mask=None, num_frames=None):
        return super().forward(features - features.mean(dim=0, keepdim=True), mask, num_frames)


class UnusedParameter(GoodEncoder):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.unused = nn.Linear(2, 2)


class IgnoresInput(GoodEncoder):
    def forward(self, features, mask=None, num_frames=None):
        return super().forward(torch.zeros_like(features), mask, num_frames) + self.linear.bias * 0


class EmitsNaN(GoodEncoder):
    def forward(self, features, mask=None, num_frames=None):
        out = super().forward(features, mask, num_frames)
        return out + torch.where(torch.arange(out.shape[1]) == 0, float("nan"), 0.0)[None, :, None]


class Detached(GoodEncoder):
    def forward(self, features, mask=None, num_frames=None):
        return super().forward(features, mask, num_frames).detach()


class NoRateAttribute(GoodEncoder):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        del self.feature_rate


class NoMotionFps(GoodEncoder):
    def __init__(self, feature_dim, out_dim, feature_rate):
        super().__init__(feature_dim, out_dim, feature_rate)


def beats_in_frames(features, feature_rate):
    return np.flatnonzero(features[:, 0] > 1.0).astype(np.float64)


def beats_at_random(features, feature_rate):
    return np.sort(np.random.uniform(0, len(features) / feature_rate, 3))


class KeylessMetric(MeanSpeed):
    key = None


class NanMetric(MeanSpeed):
    def compute(self):
        return torch.tensor(float("nan"))


class ShortWindows(GoodWindows):
    def __getitem__(self, i):
        item = super().__getitem__(i)
        item["cond"]["fakemod"] = item["cond"]["fakemod"][:-1]
        return item


def _module() -> types.ModuleType:
    module = types.ModuleType(MODULE)
    for name, value in globals().items():
        if callable(value) and getattr(value, "__module__", None) == __name__:
            setattr(module, name, value)
    return module


GOOD = ModalitySpec(
    name="fakemod",
    api_version=1,
    version="0.0.1",
    description="fake modality for the conformance tests",
    feature_dim=DIM,
    feature_rate=30.0,
    extractor_ref=f"{MODULE}:extract",
    encoder_ref=f"{MODULE}:GoodEncoder",
    dataset_ref=f"{MODULE}:GoodWindows",
    branch=BranchDefaults(num_blocks=1, cond_dim=8),
)


def broken(**changes: object) -> ModalitySpec:
    return dataclasses.replace(GOOD, **changes)


@pytest.fixture(autouse=True)
def fake_module(monkeypatch):
    monkeypatch.setitem(sys.modules, MODULE, _module())


# -- the correct fake passes -------------------------------------------------------------------------------------
class TestGoodFakeConformance(ConformanceSuite):
    spec = GOOD
    sample_input = SIGNAL
    sample_rate = SAMPLE_RATE


def test_run_conformance_runs_every_check_and_leaves_global_rng_alone():
    torch.manual_seed(123)
    expected = torch.rand(3)
    torch.manual_seed(123)
    ran = run_conformance(GOOD, SIGNAL, sample_rate=SAMPLE_RATE, training=False)
    assert ran == ["check_spec", "check_features", "check_encoder", "check_zero_init", "check_scoring"]
    assert torch.equal(torch.rand(3), expected)


def test_training_returns_finite_losses_and_runs_without_a_dataset_adapter(tmp_path):
    losses = check_training(broken(dataset_ref=None), steps=3, workdir=tmp_path)
    assert len(losses) == 3 and all(np.isfinite(losses))
    assert (tmp_path / "data" / "manifest.json").is_file()


# -- broken fakes are caught, each with a message naming the problem ---------------------------------------------
@pytest.mark.parametrize(
    ("spec", "message"),
    [
        (broken(name="Fake"), "name 'Fake' must be"),
        (broken(encoder_ref=f"{MODULE}:Missing"), "encoder: .*Missing"),
        (broken(encoder_ref=f"{MODULE}:extract"), "is not a class"),
        (broken(encoder_ref=f"{MODULE}:NoMotionFps"), "NoMotionFps cannot be called as .*motion_fps"),
        (broken(dataset_ref=f"{MODULE}:extract"), "extract cannot be called as .*normalize"),
        (broken(input_suffixes=("wav",)), "input_suffixes"),
    ],
)
def test_check_spec_catches(spec, message):
    with pytest.raises(AssertionError, match=message):
        check_spec(spec)


@pytest.mark.parametrize(
    ("extractor", "message"),
    [
        ("extract_wrong_dim", r"returned shape \(60, 6\); the spec declares \(T, 3\)"),
        ("extract_float64", "dtype float64, expected float32"),
        ("extract_twice_the_rate", "gave 120 feature frames; .* about 60 .*is feature_rate right"),
        ("extract_random", "twice gave different features"),
    ],
)
def test_check_features_catches(extractor, message):
    with pytest.raises(AssertionError, match=message):
        check_features(broken(extractor_ref=f"{MODULE}:{extractor}"), SIGNAL, sample_rate=SAMPLE_RATE)


def test_check_features_needs_a_known_duration():
    with pytest.raises(ValueError, match="sample_rate"):
        check_features(GOOD, SIGNAL)
    assert check_features(GOOD, SIGNAL, duration=2.0).shape == (60, DIM)
    with pytest.raises(AssertionError, match="4 s of input gave 60 feature frames"):
        check_features(GOOD, SIGNAL, duration=4.0)


@pytest.mark.parametrize(
    ("encoder", "message"),
    [
        ("IgnoresNumFrames", r"returned \(2, 1, 16\) for 1 feature frames with num_frames=4, expected \(2, 4, 16\)"),
        ("NoFeatureStats", "no set_feature_stats"),
        ("NoRateAttribute", "must keep its feature_rate as an attribute"),
        ("LeaksPadding", "padding leaks"),
        ("MixesBatchRows", "depends on the other rows"),
        ("UnusedParameter", r"parameters \['unused.weight', 'unused.bias'\] get no gradient"),
        ("IgnoresInput", "does not depend on the features"),
        ("EmitsNaN", "NaN or infinite"),
    ],
)
def test_check_encoder_catches(encoder, message):
    with pytest.raises(AssertionError, match=message):
        check_encoder(broken(encoder_ref=f"{MODULE}:{encoder}"))


def test_check_zero_init_catches_a_projection_that_does_not_start_at_zero(monkeypatch):
    def nonzero_linear(in_dim, out_dim):
        layer = nn.Linear(in_dim, out_dim)
        nn.init.normal_(layer.weight, std=0.1)
        return layer

    monkeypatch.setattr(control_branch, "zero_linear", nonzero_linear)
    with pytest.raises(AssertionError, match="residual 0 is not exactly zero at initialisation"):
        check_zero_init(GOOD)


@pytest.mark.parametrize(
    ("encoder", "message"),
    [("EmitsNaN", "not exactly zero at initialisation"), ("IgnoresInput", "do not depend on the fakemod features")],
)
def test_check_zero_init_catches(encoder, message):
    with pytest.raises(AssertionError, match=message):
        check_zero_init(broken(encoder_ref=f"{MODULE}:{encoder}"))


def test_check_zero_init_accepts_a_given_backbone_and_leaves_it_unchanged():
    from motioncraft.models.backbone import MotionCraftBackbone
    from motioncraft.models.config import BackboneConfig

    backbone = MotionCraftBackbone(BackboneConfig(num_layers=1, part_dim=8, ff_dim=16, text_dim=16, max_frames=32))
    before = {k: v.clone() for k, v in backbone.state_dict().items()}
    check_zero_init(GOOD, backbone.train())
    assert backbone.training and all(torch.equal(v, backbone.state_dict()[k]) for k, v in before.items())


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (
            {"dataset_ref": f"{MODULE}:ShortWindows"},
            r"cond\['fakemod'\] \(32, 3\); got motion \(32, 322\), cond \(31, 3\)",
        ),
        ({"encoder_ref": f"{MODULE}:Detached"}, "Detached did not train in 3 steps"),
    ],
)
def test_check_training_catches(tmp_path, changes, message):
    with pytest.raises(AssertionError, match=message):
        check_training(broken(**changes), steps=3, workdir=tmp_path)


def test_run_conformance_reports_every_failure_at_once():
    spec = broken(extractor_ref=f"{MODULE}:extract_float64", encoder_ref=f"{MODULE}:MixesBatchRows")
    with pytest.raises(AssertionError) as info:
        run_conformance(spec, SIGNAL, sample_rate=SAMPLE_RATE, training=False)
    text = str(info.value)
    assert text.startswith("2 conformance check(s) failed")
    assert "check_features: modality 'fakemod': the extractor returned dtype float64" in text
    assert "check_encoder: modality 'fakemod'" in text and "depends on the other rows" in text


# -- scoring: beat reader and plugin metrics --------------------------------------------------------------------
SCORED = dataclasses.replace(
    GOOD, beats_ref=f"{MODULE}:good_beats", metrics=("fid_b", "beat_align"), metric_refs=(f"{MODULE}:MeanSpeed",)
)


def test_check_scoring_passes_a_beat_reader_and_a_plugin_metric(tmp_path):
    check_scoring(SCORED, workdir=tmp_path)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"beats_ref": f"{MODULE}:beats_in_frames"}, "beat times in seconds within"),
        ({"beats_ref": f"{MODULE}:beats_at_random"}, "other beats on a second call"),
        ({"metric_refs": (f"{MODULE}:KeylessMetric",)}, "needs a class attribute key"),
        ({"metric_refs": (f"{MODULE}:GoodEncoder",)}, "is not a torchmetrics.Metric class"),
        ({"metric_refs": (f"{MODULE}:NanMetric",)}, "must compute one finite figure"),
        ({"metric_refs": (f"{MODULE}:MeanSpeed", f"{MODULE}:MeanSpeed")}, "reuses the results key 'mean_speed'"),
    ],
)
def test_check_scoring_catches(tmp_path, changes, message):
    with pytest.raises(AssertionError, match=message):
        check_scoring(dataclasses.replace(SCORED, **changes), workdir=tmp_path)
