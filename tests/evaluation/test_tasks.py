"""Task definitions come from the modality's spec: a modality the core has never heard of is scored with its own
windows, metrics, beat reader, dataset adapter and plugin metrics (``evaluation/tasks.py`` and ``scoring.py``)."""

from __future__ import annotations

import sys
import types
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from torchmetrics import Metric

from motioncraft.data.store import DatasetWriter
from motioncraft.data.windows import ModalityWindows
from motioncraft.errors import ConfigError
from motioncraft.evaluation.report import render_markdown
from motioncraft.evaluation.runner import EvalSettings, evaluate
from motioncraft.evaluation.tasks import TEXT_TO_MOTION, modality_task, resolve_task
from motioncraft.motion.layout import FRAME_DIM
from motioncraft.plugins.registry import Registry
from motioncraft.plugins.spec import ModalitySpec

MODULE = "fake_gaze_plugin"
CALLS: list[tuple[int, float]] = []


def gaze_beats(features, feature_rate):
    CALLS.append((features.shape[0], feature_rate))
    return np.flatnonzero(features[:, 0] > 0.8) / feature_rate


class GazeWindows(ModalityWindows):
    modality = "gaze"
    default_window = 24
    default_stride = 12


class GazeSpread(Metric):
    """Mean |gaze| over the windows: depends only on the condition, so GT and generated rows agree."""

    key = "gaze_spread"
    label = "Gaze spread"
    higher_is_better = False
    full_state_update = False

    def __init__(self):
        super().__init__()
        self.add_state("total", default=torch.zeros((), dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("num_samples", default=torch.zeros((), dtype=torch.long), dist_reduce_fx="sum")

    def update(self, motion, batch):
        assert motion.shape[-1] == FRAME_DIM and batch["rate"]["gaze"] == 30.0
        feats = batch["cond"]["gaze"][batch["cond_mask"]["gaze"]]
        self.total += feats.abs().double().mean() * motion.shape[0]
        self.num_samples += motion.shape[0]

    def compute(self):
        return {"gaze_spread": self.total / self.num_samples, "num_samples": self.num_samples}


SPEC = ModalitySpec(
    name="gaze",
    api_version=2,
    version="0.1",
    description="eye gaze",
    feature_dim=2,
    feature_rate=30.0,
    extractor_ref="json:dumps",
    encoder_ref="collections:OrderedDict",
    dataset_ref=f"{MODULE}:GazeWindows",
    window=24,
    stride=12,
    metrics=("fid_b", "beat_align", "diversity"),
    beats_ref=f"{MODULE}:gaze_beats",
    metric_refs=(f"{MODULE}:GazeSpread",),
)


@pytest.fixture(autouse=True)
def fake_plugin(monkeypatch):
    module = types.ModuleType(MODULE)
    module.gaze_beats, module.GazeWindows, module.GazeSpread = gaze_beats, GazeWindows, GazeSpread
    monkeypatch.setitem(sys.modules, MODULE, module)
    CALLS.clear()


@pytest.fixture(scope="module")
def gaze_data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    rng = np.random.default_rng(0)
    out = tmp_path_factory.mktemp("gaze") / "data"
    with DatasetWriter(out, name="gaze", licence="CC0-1.0", modalities={"gaze": 30.0}) as writer:
        for i in range(4):
            n = 48
            t = np.linspace(0, 2 * np.pi, n)[:, None]
            motion = (0.2 * np.sin(t * (1 + i) + np.arange(FRAME_DIM)[None] * 0.05)).astype(np.float32)
            gaze = rng.uniform(0, 1, (n, 2)).astype(np.float32)
            writer.add(
                f"g{i}", motion, np.ones(FRAME_DIM, bool), "test", [f"a person looks {i}"], features={"gaze": gaze}
            )
    return out


class Jitter:
    modalities = ("gaze",)

    def __call__(self, batch, seed):
        g = torch.Generator().manual_seed(seed)
        return [
            batch["motion"][i, :n] + 0.05 * torch.randn(n, FRAME_DIM, generator=g)
            for i, n in enumerate(batch["num_frames"].tolist())
        ]


def test_a_modality_task_is_built_from_its_spec():
    task = modality_task(SPEC)
    assert (task.name, task.title, task.modality) == ("gaze", "Gaze-to-Motion", "gaze")
    assert task.metrics == ("fid_b", "beat_align", "diversity", "gaze_spread")
    assert task.banks == ("body",) and not task.needs_evaluator
    assert (task.window, task.stride, task.beats, task.dataset) == (24, 12, gaze_beats, GazeWindows)
    assert task.info("gaze_spread").label == "Gaze spread" and task.info("fid_b").label == "FID_B"
    assert modality_task(replace(SPEC, metrics=("fid_h",), beats_ref=None, metric_refs=())).banks == ("hands",)


def test_tasks_resolve_by_modality_task_name_or_text():
    registry = Registry.from_specs([replace(SPEC, task="g2m", title="Gaze-to-Motion")])
    assert resolve_task("t2m", None, registry) is TEXT_TO_MOTION
    assert resolve_task("g2m", None, registry).modality == "gaze"
    assert resolve_task("gaze", None, registry).name == "g2m"
    assert resolve_task(None, "gaze", registry).name == "g2m"
    with pytest.raises(ConfigError, match="unknown task 'x2y'; expected one of t2m, g2m"):
        resolve_task("x2y", None, registry)


def test_an_unknown_modality_is_scored_with_its_spec(gaze_data):
    registry = Registry.from_specs([SPEC])
    results = evaluate(Jitter(), gaze_data, EvalSettings(modality="gaze", repeats=2, steps=1), registry=registry)
    assert (results["task"], results["title"]) == ("gaze", "Gaze-to-Motion")
    assert results["metrics"] == ["fid_b", "beat_align", "diversity", "gaze_spread"]
    # the adapter's windows: 3 per 48-frame sequence (24 frames every 12)
    assert results["num_samples"] == 12 and results["protocol"]["window"] == 24
    assert results["protocol"]["modality"] == "gaze"
    assert CALLS and all(call == (24, 30.0) for call in CALLS)  # the beat reader saw each window at its rate
    gt, model = results["rows"]
    assert gt["metrics"]["gaze_spread"]["mean"] == pytest.approx(model["metrics"]["gaze_spread"]["mean"])
    assert 0.4 < gt["metrics"]["gaze_spread"]["mean"] < 0.6 and gt["counts"]["gaze_spread"] == {"num_samples": 12}
    assert 0 < model["metrics"]["beat_align"]["mean"] <= 1 and model["metrics"]["fid_b"]["mean"] > 0
    assert results["metric_info"] == {"gaze_spread": {"label": "Gaze spread", "higher_is_better": False, "group": None}}
    assert "| Method | FID_B ↓ | Beat Align Score ↑ | Div ↑ | Gaze spread ↓ |" in render_markdown(results)


def test_text_only_works_for_any_modality(gaze_data):
    registry = Registry.from_specs([SPEC])
    settings = EvalSettings(modality="gaze", repeats=1, steps=1, text_only=True, max_samples=4)
    with pytest.raises(ConfigError, match="uses its gaze branch"):
        evaluate(Jitter(), gaze_data, settings, registry=registry)

    class TextOnly(Jitter):
        modalities = ()

    results = evaluate(TextOnly(), gaze_data, settings, registry=registry)
    assert results["num_samples"] == 4 and results["metrics"][-1] == "gaze_spread"
