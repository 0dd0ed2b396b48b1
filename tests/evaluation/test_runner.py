"""The MC-Bench evaluation runner on tiny in-memory setups: untrained model, untrained evaluator, 2 repeats."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from motioncraft.checkpoints import save_model
from motioncraft.data.store import DatasetWriter, MotionStore
from motioncraft.diffusion.guidance import DEFAULT_GUIDANCE_FORM, GUIDANCE_FORMS
from motioncraft.errors import ConfigError, PluginError
from motioncraft.evaluation.evaluator import DatasetId, TextMotionEvaluator, dataset_id, save_evaluator
from motioncraft.evaluation.report import RESULTS_JSON, RESULTS_MD, write_results
from motioncraft.evaluation.runner import EvalSettings, batch_seed, evaluate, summarize
from motioncraft.models.config import BackboneConfig
from motioncraft.models.text_to_motion import TextToMotionModel
from motioncraft.motion.layout import FRAME_DIM, SLICES
from motioncraft.plugins.registry import Registry

#: the brief's tiny sizes: a 1-layer backbone, a 1-layer evaluator, MiniLM text for both
TINY_BACKBONE = {
    "num_layers": 1,
    "part_dim": 16,
    "ff_dim": 32,
    "num_heads": 2,
    "moe_placement": "none",
    "max_frames": 64,
}
TINY_TEXT = {"backend": {"name": "minilm"}, "width": 32, "num_layers": 1, "num_heads": 2, "dropout": 0.0, "ff_dim": 64}
TINY_EVALUATOR = {"latent_dim": 16, "ff_dim": 32, "num_layers": 1, "num_heads": 2, "dropout": 0.0}
ACTIONS = ["walks forward", "jumps", "waves the left hand", "spins around", "kicks", "sits down", "runs", "bows"]
FACE = slice(SLICES["face_expr"].start, SLICES["face_shape"].stop)


def write_eval_dataset(
    out: Path,
    *,
    test: int = 64,
    train: int = 4,
    name: str = "tiny-eval",
    frames: tuple[int, int] = (40, 56),
    speech: bool = False,
    music: bool = False,
    face: bool = False,
    seed: int = 0,
) -> Path:
    """Smooth clips with distinct captions; optional speech (2-dim) / music (35-dim) features at 30 Hz."""
    rng = np.random.default_rng(seed)
    present = np.ones(FRAME_DIM, dtype=bool)
    if not face:
        present[FACE] = False
    modalities = {**({"speech": 30.0} if speech else {}), **({"music": 30.0} if music else {})}
    with DatasetWriter(out, name=name, licence="CC0-1.0", modalities=modalities) as writer:
        for i in range(train + test):
            n = int(rng.integers(*frames))
            t = np.linspace(0, 2 * np.pi, n)[:, None]
            motion = (0.2 * np.sin(t * (1 + i % 5) + np.arange(FRAME_DIM)[None] * 0.07 * (1 + i % 3))).astype(
                np.float32
            )
            motion[:, ~present] = 0
            features = {}
            if speech:
                onset = np.zeros(n, dtype=np.float32)
                onset[4::9] = 2.0 + (i % 3)
                features["speech"] = np.stack([np.sin(t[:, 0] * 3).astype(np.float32), onset], axis=1)
            if music:
                feats = rng.normal(size=(n, 35)).astype(np.float32) * 0.1
                feats[:, -1] = 0
                feats[5::15, -1] = 1.0
                features["music"] = feats
            caption = f"a person {ACTIONS[i % len(ACTIONS)]} {i // len(ACTIONS)} times"
            split = "train" if i < train else "test"
            writer.add(f"s{i:03d}", motion=motion, present=present, split=split, captions=[caption], features=features)
    return out


def tiny_model() -> TextToMotionModel:
    torch.manual_seed(0)
    return TextToMotionModel(BackboneConfig.named("tiny", **TINY_BACKBONE), TINY_TEXT).eval()


def save_tiny_model(out: Path) -> Path:
    return save_model(tiny_model(), out)


def save_tiny_evaluator(out: Path, dataset: Path | DatasetId) -> Path:
    torch.manual_seed(1)
    evaluator = TextMotionEvaluator("minilm", **TINY_EVALUATOR)
    if isinstance(dataset, Path):
        store = MotionStore.open(dataset)
        evaluator.set_statistics(torch.as_tensor(store.stats.mean), torch.as_tensor(store.stats.std))
        evaluator.trained_on = dataset_id(store)
    else:
        evaluator.trained_on = dataset
    return save_evaluator(evaluator, out)


@pytest.fixture(scope="module")
def setup(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("eval-setup")
    data = write_eval_dataset(root / "data")
    return {
        "data": data,
        "model": save_tiny_model(root / "model"),
        "evaluator": save_tiny_evaluator(root / "eval", data),
    }


@pytest.fixture(scope="module")
def pipeline(setup):
    from motioncraft.generation.pipeline import MotionCraft

    return MotionCraft.load(setup["model"], device="cpu")


class RecordingGenerator:
    """Wraps a generator and records the seeds it was called with."""

    def __init__(self, inner):
        self.inner, self.seeds = inner, []

    def __call__(self, batch, seed):
        self.seeds.append(seed)
        return self.inner(batch, seed)


class NoisyCopy:
    """A stand-in for a conditioned model: the ground truth plus seeded noise everywhere (face included)."""

    modalities = ("speech", "music")

    def __init__(self, scale: float = 0.05, copy_face: bool = False):
        self.scale, self.copy_face = scale, copy_face

    def __call__(self, batch, seed):
        g = torch.Generator().manual_seed(seed)
        out = []
        for i, n in enumerate(batch["num_frames"].tolist()):
            real = batch["motion"][i, :n]
            motion = real + self.scale * torch.randn(real.shape, generator=g)
            if self.copy_face:
                motion[:, SLICES["face_expr"]] = real[:, SLICES["face_expr"]]
            out.append(motion)
        return out


# ------------------------------------------------------------------------------------------------ T2M
def test_t2m_run_has_gt_row_intervals_and_counts(setup, pipeline, tmp_path):
    from motioncraft.evaluation.runner import PipelineGenerator

    generator = RecordingGenerator(PipelineGenerator(pipeline, steps=2))
    ticks = []
    settings = EvalSettings(task="t2m", repeats=2, steps=2, batch_size=32)
    results = evaluate(
        generator,
        setup["data"],
        settings,
        evaluator=setup["evaluator"],
        progress=lambda done, total: ticks.append((done, total)),
    )

    assert results["metrics"] == ["top1", "top2", "top3", "fid", "diversity", "mm_dist"]
    assert results["num_samples"] == 64 and results["skipped"] == {}
    # 2 batches of 32 per repeat, every batch its own seed, repeats differ
    assert generator.seeds == [batch_seed(0, 0), batch_seed(0, 1), batch_seed(1, 0), batch_seed(1, 1)]
    assert len(set(generator.seeds)) == 4
    assert ticks[-1] == (64 * 3, 64 * 3)

    gt, model = results["rows"]
    assert (gt["label"], gt["kind"], model["label"], model["kind"]) == ("GT", "real", "MotionCraft", "generated")
    assert gt["metrics"]["fid"]["mean"] == pytest.approx(0.0, abs=1e-6)  # a set against itself
    assert model["metrics"]["fid"]["mean"] > 0
    for row in (gt, model):
        for key in results["metrics"]:
            summary = row["metrics"][key]
            assert summary["n"] == 2 and len(summary["values"]) == 2
            assert summary["mean"] == pytest.approx(np.mean(summary["values"]))
            assert summary["ci95"] is not None and summary["ci95"] >= 0
        assert 0 <= row["metrics"]["top1"]["mean"] <= row["metrics"]["top2"]["mean"] <= row["metrics"]["top3"]["mean"]
        assert row["counts"]["top1"] == {"num_samples": 64, "num_dropped": 0}
        assert row["counts"]["fid"] == {"num_real": 64, "num_generated": 64}
        assert row["counts"]["diversity"] == {"num_samples": 64, "num_pairs": 64 * 63 // 2}
        assert row["counts"]["mm_dist"] == {"num_samples": 64}
    # generated motions of different seeds score differently
    assert model["metrics"]["mm_dist"]["values"][0] != model["metrics"]["mm_dist"]["values"][1]
    assert results["evaluator"]["checksum"] in results["evaluator"]["describe"]
    assert results["dataset"]["name"] == "tiny-eval" and results["dataset"]["split"] == "test"
    # 64 samples > 16 evaluator dims: no FID warning; the tiny clips stay in place: no travelling group
    assert results["notes"] == ["Travel ratio: undefined: no group of test clips travels 0.5 m or more"]

    json_path, md_path = write_results(results, tmp_path / "out")
    assert (json_path.name, md_path.name) == (RESULTS_JSON, RESULTS_MD)
    assert json.loads(json_path.read_text())["rows"][0]["label"] == "GT"
    text = md_path.read_text()
    assert "| GT |" in text and "| MotionCraft |" in text and results["evaluator"]["checksum"] in text
    assert "64 samples, 0 dropped" in text


def test_max_samples_and_small_splits_are_config_errors(setup, pipeline, tmp_path):
    with pytest.raises(ConfigError, match="batches of 32"):
        evaluate(
            pipeline, setup["data"], EvalSettings(repeats=1, steps=1, max_samples=20), evaluator=setup["evaluator"]
        )
    small = write_eval_dataset(tmp_path / "small", test=20)
    evaluator = save_tiny_evaluator(tmp_path / "eval", small)
    with pytest.raises(ConfigError, match=r"gives 20 usable clips.*batches of 32"):
        evaluate(pipeline, small, EvalSettings(repeats=1, steps=1), evaluator=evaluator)


def test_a_generators_own_guidance_is_recorded_and_checked_before_scoring(setup, pipeline):
    from motioncraft.evaluation.runner import PipelineGenerator

    settings = EvalSettings(repeats=1, steps=1, max_samples=4, sanity_only=True)
    results = evaluate(PipelineGenerator(pipeline, steps=1, guidance=3), setup["data"], settings)
    assert results["protocol"]["guidance"] == {"text": 3.0}  # what ran, a bare weight being text's
    with pytest.raises(ConfigError, match=r"unknown guidance condition\(s\) music; this model has: text"):
        evaluate(PipelineGenerator(pipeline, steps=1, guidance={"music": 2.0}), setup["data"], settings)


def test_clips_too_short_are_counted_and_can_make_the_split_too_small(pipeline, tmp_path):
    data = write_eval_dataset(tmp_path / "short", test=40, frames=(20, 50), seed=3)
    evaluator = save_tiny_evaluator(tmp_path / "eval", data)
    store = MotionStore.open(data)
    short = sum(s.num_frames < 40 for s in store.split("test"))
    assert short > 8
    with pytest.raises(ConfigError, match=f"left out: {short} shorter than min_frames"):
        evaluate(pipeline, data, EvalSettings(repeats=1, steps=1), evaluator=evaluator)


def test_an_evaluator_of_another_dataset_is_refused(setup, pipeline, tmp_path):
    other = save_tiny_evaluator(tmp_path / "other", DatasetId("humanml3d", "0123456789abcdef"))
    with pytest.raises(ConfigError, match="trained on 'humanml3d'"):
        evaluate(pipeline, setup["data"], EvalSettings(repeats=1, steps=1), evaluator=other)
    with pytest.raises(ConfigError, match="need a text-motion evaluator"):
        evaluate(pipeline, setup["data"], EvalSettings(repeats=1, steps=1))


def test_a_task_without_its_branch_or_features_is_a_clear_error(setup, pipeline):
    with pytest.raises(ConfigError, match="no speech control branch is loaded"):
        evaluate(pipeline, setup["data"], EvalSettings(task="s2g", repeats=1, steps=1))
    with pytest.raises(ConfigError, match="has no speech features"):
        evaluate(NoisyCopy(), setup["data"], EvalSettings(task="s2g", repeats=1, steps=1))


# ------------------------------------------------------------------------------------------------ S2G / M2D
@pytest.fixture(scope="module")
def speech_data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("speech")
    return write_eval_dataset(root / "data", test=6, speech=True, music=True, face=True, frames=(128, 140))


def test_s2g_scores_hands_body_face_beats_and_diversity(speech_data):
    settings = EvalSettings(task="s2g", repeats=2, steps=1)
    results = evaluate(NoisyCopy(), speech_data, settings)
    assert results["metrics"] == ["fid_h", "fid_b", "face_l2", "beat_align", "diversity"]
    assert results["num_samples"] == 12  # 6 clips of 128..139 frames, 2 windows of 64 each
    assert results["protocol"]["window"] == 64 and results["protocol"]["stride"] == 64
    assert results["evaluator"] is None
    gt, model = results["rows"]
    assert gt["metrics"]["face_l2"]["mean"] == 0.0 and gt["metrics"]["fid_b"]["mean"] == pytest.approx(0, abs=1e-6)
    assert model["metrics"]["face_l2"]["mean"] == pytest.approx(0.05**2, rel=0.2)  # the noise's variance
    assert model["metrics"]["fid_b"]["mean"] > 0 and model["metrics"]["fid_h"]["mean"] > 0
    for row in (gt, model):
        assert 0 < row["metrics"]["beat_align"]["mean"] <= 1
        assert row["counts"]["beat_align"] == {"num_sequences": 12, "num_skipped": 0}
        assert row["counts"]["fid_h"] == {"num_real": 12, "num_generated": 12}
        assert row["counts"]["face_l2"]["num_sequences"] == 12
    assert model["counts"]["diversity"] == {"num_samples": 12, "num_pairs": 66}
    assert any("fewer samples than dimensions" in n for n in results["notes"])  # 12 samples, 178-dim features


def test_a_face_copied_from_the_ground_truth_is_refused(speech_data):
    with pytest.raises(ConfigError, match="copied from the ground truth"):
        evaluate(NoisyCopy(copy_face=True), speech_data, EvalSettings(task="s2g", repeats=1, steps=1))


def test_m2d_uses_music_windows_and_beats(speech_data):
    results = evaluate(NoisyCopy(), speech_data, EvalSettings(task="m2d", repeats=1, steps=1, max_samples=5))
    assert results["metrics"] == ["fid_h", "fid_b", "diversity", "beat_align"]
    assert results["protocol"]["window"] == 120 and results["protocol"]["stride"] == 30
    assert results["num_samples"] == 5 and results["skipped"] == {"beyond_max_samples": 1}
    gt, model = results["rows"]
    assert model["metrics"]["fid_b"]["ci95"] is None and model["metrics"]["fid_b"]["n"] == 1  # one repeat
    assert gt["counts"]["beat_align"]["num_sequences"] == 5


def test_s2g_through_the_pipeline_with_a_speech_branch(speech_data):
    from motioncraft.generation.pipeline import MotionCraft
    from motioncraft.models.control_branch import ControlBranch
    from motioncraft.plugins.registry import Registry

    base = tiny_model()
    spec = Registry.discover().get("speech")
    branch = ControlBranch.for_modality(base.backbone, spec, cond_dim=8).eval()
    mc = MotionCraft(base, {"speech": branch})
    results = evaluate(mc, speech_data, EvalSettings(task="s2g", repeats=1, steps=1, max_samples=4))
    model = results["rows"][1]
    assert model["counts"]["fid_b"] == {"num_real": 4, "num_generated": 4}
    assert math.isfinite(model["metrics"]["fid_b"]["mean"]) and model["metrics"]["face_l2"]["mean"] > 0
    assert results["protocol"]["guidance_form"] == DEFAULT_GUIDANCE_FORM


def test_the_guidance_form_is_a_protocol_setting(speech_data):
    from motioncraft.generation.pipeline import MotionCraft
    from motioncraft.models.control_branch import ControlBranch
    from motioncraft.plugins.registry import Registry
    from motioncraft.testing.models import randomize

    base = tiny_model()
    branch = randomize(ControlBranch.for_modality(base.backbone, Registry.discover().get("speech"), cond_dim=8)).eval()
    mc = MotionCraft(base, {"speech": branch})
    rows = {}
    for form in GUIDANCE_FORMS:
        results = evaluate(
            mc, speech_data, EvalSettings(task="s2g", repeats=1, steps=1, max_samples=4, guidance_form=form)
        )
        assert results["protocol"]["guidance_form"] == form
        rows[form] = results["rows"][1]["metrics"]["fid_b"]["mean"]
    assert rows["nested"] != rows["independent"]
    with pytest.raises(ConfigError, match="guidance_form must be one of nested, independent"):
        EvalSettings(task="s2g", guidance_form="joint")


def test_text_only_scores_the_backbone_without_its_branch(speech_data):
    from motioncraft.generation.pipeline import MotionCraft
    from motioncraft.models.control_branch import ControlBranch
    from motioncraft.plugins.registry import Registry

    base = tiny_model()
    settings = EvalSettings(task="s2g", repeats=1, steps=1, max_samples=4, text_only=True, label="w/o branch")
    results = evaluate(MotionCraft(base, {}), speech_data, settings)
    model = results["rows"][1]
    assert model["label"] == "w/o branch" and results["protocol"]["text_only"] is True
    assert results["model"]["conditioning"] == "captions only, no speech branch"
    assert model["counts"]["fid_b"] == {"num_real": 4, "num_generated": 4}
    with pytest.raises(ConfigError, match="uses its speech branch"):
        branch = ControlBranch.for_modality(base.backbone, Registry.discover().get("speech"), cond_dim=8).eval()
        evaluate(MotionCraft(base, {"speech": branch}), speech_data, settings)
    with pytest.raises(ConfigError, match="not t2m"):
        evaluate(MotionCraft(base, {}), speech_data, EvalSettings(task="t2m", repeats=1, steps=1, text_only=True))


# ------------------------------------------------------------------------------------------------ aggregation
def test_summaries_are_student_t_intervals():
    s = summarize([1.0, 2.0, 3.0])
    assert (s["mean"], s["std"], s["n"]) == (2.0, 1.0, 3)
    assert s["ci95"] == pytest.approx(4.302652729911275 / math.sqrt(3))  # t_{0.975, 2} = 4.3027
    assert summarize([5.0]) == {"mean": 5.0, "std": None, "ci95": None, "n": 1, "values": [5.0]}
    assert summarize([1.0, None])["mean"] is None
    assert summarize([2.0, 2.0])["ci95"] == 0.0


def test_settings_are_validated():
    from motioncraft_music.spec import SPEC as MUSIC
    from motioncraft_speech.spec import SPEC as SPEECH

    registry = Registry.from_specs([SPEECH, MUSIC])
    with pytest.raises(ConfigError, match="unknown task 'x2y'; expected one of t2m, m2d, s2g"):
        EvalSettings(task="x2y").resolve(registry)
    with pytest.raises(PluginError, match="no installed plugin provides modality 'smell'"):
        EvalSettings(modality="smell").resolve(registry)
    with pytest.raises(ConfigError, match="task 'm2d' does not go with modality 'speech'"):
        EvalSettings(task="m2d", modality="speech").resolve(registry)
    # a task name is an alias of its modality
    assert EvalSettings(task="s2g").resolve(registry) == EvalSettings(modality="speech").resolve(registry)
    with pytest.raises(ConfigError, match="repeats"):
        EvalSettings(repeats=0)
    with pytest.raises(ConfigError, match="max_samples"):
        EvalSettings(max_samples=0)
    # guidance: weights by condition, recorded as floats in name order; none given is the model's own
    assert EvalSettings(guidance={"text": 3, "music": 2.5}).guidance == {"music": 2.5, "text": 3.0}
    assert EvalSettings(guidance={}).guidance is None
    for bad in ({"text": "high"}, {"text": True}, 2.5):
        with pytest.raises(ConfigError, match="guidance must map condition names to weights"):
            EvalSettings(guidance=bad)
