"""``motioncraft eval``: end to end on a tiny untrained model and evaluator, through the CLI's error policy."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from motioncraft.checkpoints import save_model
from motioncraft.cli.main import main as motioncraft
from motioncraft.data.store import DatasetWriter, MotionStore
from motioncraft.evaluation.evaluator import TextMotionEvaluator, dataset_id, save_evaluator
from motioncraft.models.config import BackboneConfig
from motioncraft.models.text_to_motion import TextToMotionModel
from motioncraft.motion.layout import FRAME_DIM, SLICES

BACKBONE = {"num_layers": 1, "part_dim": 16, "ff_dim": 32, "num_heads": 2, "moe_placement": "none", "max_frames": 64}
TEXT = {"backend": {"name": "minilm"}, "width": 32, "num_layers": 1, "num_heads": 2, "dropout": 0.0, "ff_dim": 64}
EVALUATOR = {"latent_dim": 16, "ff_dim": 32, "num_layers": 1, "num_heads": 2, "dropout": 0.0}


def write_dataset(out: Path, test: int) -> Path:
    rng = np.random.default_rng(0)
    present = np.ones(FRAME_DIM, dtype=bool)
    present[SLICES["face_expr"].start : SLICES["face_shape"].stop] = False
    with DatasetWriter(out, name="cli-eval", licence="CC0-1.0") as writer:
        for i in range(test + 2):
            n = int(rng.integers(40, 50))
            t = np.linspace(0, 2 * np.pi, n)[:, None]
            motion = (0.2 * np.sin(t * (1 + i % 4) + np.arange(FRAME_DIM)[None] * 0.05)).astype(np.float32)
            motion[:, ~present] = 0
            split = "train" if i < 2 else "test"
            writer.add(f"s{i:03d}", motion=motion, present=present, split=split, captions=[f"a person moves {i}"])
    return out


def write_evaluator(out: Path, data: Path) -> Path:
    torch.manual_seed(0)
    evaluator = TextMotionEvaluator("minilm", **EVALUATOR)
    evaluator.trained_on = dataset_id(MotionStore.open(data))
    return save_evaluator(evaluator, out)


@pytest.fixture(scope="module")
def setup(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("cli-eval")
    torch.manual_seed(0)
    model = save_model(TextToMotionModel(BackboneConfig.named("tiny", **BACKBONE), TEXT).eval(), root / "model")
    data = write_dataset(root / "data", test=32)
    small = write_dataset(root / "small", test=8)
    return {
        "model": model,
        "data": data,
        "evaluator": write_evaluator(root / "evaluator", data),
        "small": small,
        "small_evaluator": write_evaluator(root / "small-evaluator", small),
    }


def eval_args(setup: dict[str, Path], out: Path, *extra: str, data: str = "data", evaluator: str = "evaluator"):
    return [
        "eval", "--model", str(setup["model"]), "--evaluator", str(setup[evaluator]), "--data", str(setup[data]),
        "--out", str(out), "--repeats", "2", "--steps", "1", "--no-progress", "--device", "cpu", *extra,
    ]  # fmt: skip


def test_eval_writes_results_and_prints_the_table(setup, tmp_path, capsys):
    out = tmp_path / "out"
    assert motioncraft(eval_args(setup, out, "--label", "Tiny")) == 0
    printed = capsys.readouterr().out
    assert "| Method | R Precision Top-1 ↑" in printed and "| Tiny |" in printed and "wrote " in printed
    results = json.loads((out / "results.json").read_text())
    assert [r["label"] for r in results["rows"]] == ["GT", "Tiny"]
    assert results["protocol"]["repeats"] == 2 and results["protocol"]["steps"] == 1
    assert results["rows"][1]["counts"]["top1"] == {"num_samples": 32, "num_dropped": 0}
    assert results["model"]["model"] == str(setup["model"])
    assert results["evaluator"]["checksum"] in (out / "results.md").read_text()


def test_existing_results_are_refused_before_any_work(setup, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.json").write_text("{}")
    assert motioncraft(eval_args(setup, out)) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("motioncraft: error:") and "--overwrite" in err and "\n" not in err
    assert (out / "results.json").read_text() == "{}"


def test_a_split_too_small_for_batches_of_32_is_one_line(setup, tmp_path, capsys):
    code = motioncraft(eval_args(setup, tmp_path / "out", data="small", evaluator="small_evaluator"))
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert "gives 8 usable clips" in err and "batches of 32" in err and "\n" not in err
    assert not (tmp_path / "out" / "results.json").exists()


def test_an_evaluator_of_another_dataset_is_the_loaders_error(setup, tmp_path, capsys):
    code = motioncraft(eval_args(setup, tmp_path / "out", evaluator="small_evaluator"))
    assert code == 2
    assert "use an evaluator trained on this dataset" in capsys.readouterr().err


def test_usage_errors_and_help(setup, tmp_path, capsys):
    assert motioncraft(["eval", "--model", str(setup["model"])]) == 2
    assert "required" in capsys.readouterr().err
    assert motioncraft(eval_args(setup, tmp_path / "out", "--task", "x2y")) == 2
    assert "unknown task 'x2y'" in capsys.readouterr().err
    assert motioncraft(eval_args(setup, tmp_path / "out", "--modality", "smell")) == 2
    assert "no installed plugin provides modality 'smell'" in capsys.readouterr().err
    assert motioncraft(eval_args(setup, tmp_path / "out", "--modality", "music")) == 2
    assert "no music control branch is loaded" in capsys.readouterr().err
    assert motioncraft(eval_args(setup, tmp_path / "out", "--repeats", "0")) == 2
    assert "repeats must be a positive integer" in capsys.readouterr().err
    assert motioncraft(eval_args(setup, tmp_path / "out", "--task", "s2g")) == 2
    assert "no speech control branch is loaded" in capsys.readouterr().err
    assert motioncraft(["eval", "--help"]) == 0
    printed = capsys.readouterr().out
    assert "s2g  --modality speech    Speech-to-Gesture: fid_h, fid_b, face_l2, beat_align, diversity" in printed
    assert "--modality NAME" in printed


def test_sanity_only_scores_t2m_without_an_evaluator(setup, tmp_path, capsys):
    base = ["eval", "--model", str(setup["model"]), "--repeats", "1", "--steps", "1", "--no-progress", "--device",
            "cpu"]  # fmt: skip
    assert motioncraft([*base, "--data", str(setup["data"]), "--out", str(tmp_path / "no")]) == 2
    err = capsys.readouterr().err  # t2m needs an evaluator, unless only the sanity metrics are asked for
    assert "need a text-motion evaluator" in err and "--sanity-only" in err
    base += ["--data", str(setup["small"])]  # 8 clips: too few for R-Precision, enough for the sanity metrics
    out = tmp_path / "out"
    assert motioncraft([*base, "--out", str(out), "--sanity-only"]) == 0
    printed = capsys.readouterr().out
    assert "| Method | Root travel (m) |" in printed and "R Precision" not in printed
    results = json.loads((out / "results.json").read_text())
    assert results["metrics"] == [] and results["protocol"]["sanity_only"] is True
    assert results["rows"][1]["counts"]["root_step"]["num_sequences"] == 8


def test_cleanup_scores_the_post_processed_motion_and_is_recorded(setup, tmp_path, capsys):
    base = ["eval", "--model", str(setup["model"]), "--repeats", "1", "--steps", "1", "--no-progress", "--device",
            "cpu", "--data", str(setup["small"]), "--sanity-only"]  # fmt: skip
    assert motioncraft([*base, "--out", str(tmp_path / "raw")]) == 0
    assert motioncraft([*base, "--cleanup", "floor", "--out", str(tmp_path / "floor")]) == 0
    raw, floor = (json.loads((tmp_path / n / "results.json").read_text()) for n in ("raw", "floor"))
    assert raw["protocol"]["cleanup"] == [] and floor["protocol"]["cleanup"] == ["floor"]
    assert "cleanup floor" in (tmp_path / "floor" / "results.md").read_text()
    metric = {n: r["rows"][1]["metrics"] for n, r in (("raw", raw), ("floor", floor))}
    # one vertical shift per motion: what moves along the ground or in time is the same, the floor contact is not
    for key in ("root_step", "body_angular_speed", "joint_jerk"):
        assert metric["floor"][key]["mean"] == pytest.approx(metric["raw"][key]["mean"], rel=1e-4)
    assert metric["floor"]["penetration_frames"]["mean"] != pytest.approx(metric["raw"]["penetration_frames"]["mean"])
    capsys.readouterr()
    assert motioncraft([*base, "--cleanup", "hands", "--out", str(tmp_path / "bad")]) == 2
    assert "invalid choice: 'hands'" in capsys.readouterr().err


def test_guidance_weights_the_generation_and_is_recorded(setup, tmp_path, capsys, monkeypatch):
    from motioncraft.generation.pipeline import MotionCraft

    asked = []
    generate_batch = MotionCraft.generate_batch

    def spy(self, *args, **kwargs):
        asked.append(kwargs.get("guidance"))
        return generate_batch(self, *args, **kwargs)

    monkeypatch.setattr(MotionCraft, "generate_batch", spy)
    base = ["eval", "--model", str(setup["model"]), "--repeats", "1", "--steps", "1", "--no-progress", "--device",
            "cpu", "--data", str(setup["small"]), "--sanity-only"]  # fmt: skip
    assert motioncraft([*base, "--out", str(tmp_path / "default")]) == 0
    assert asked and set(map(str, asked)) == {"None"}  # the model's own weights
    asked.clear()
    assert motioncraft([*base, "--guidance", "text=4", "--out", str(tmp_path / "four")]) == 0
    assert asked and all(g == {"text": 4.0} for g in asked)
    default, four = (json.loads((tmp_path / n / "results.json").read_text()) for n in ("default", "four"))
    assert default["protocol"]["guidance"] is None and four["protocol"]["guidance"] == {"text": 4.0}
    assert "guidance text=4" in (tmp_path / "four" / "results.md").read_text()
    assert "guidance" not in (tmp_path / "default" / "results.md").read_text().split("- protocol:")[1].split("\n")[0]
    capsys.readouterr()
    assert motioncraft([*base, "--guidance", "speech=2", "--out", str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err
    assert "unknown guidance condition(s) speech; this model has: text" in err and "Traceback" not in err
    assert not (tmp_path / "bad").exists()
    assert motioncraft([*base, "--guidance", "text", "--out", str(tmp_path / "bad")]) == 2
    assert "--guidance must look like name=number" in capsys.readouterr().err
