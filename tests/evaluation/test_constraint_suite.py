"""The constraint suite of ``motioncraft eval --constraints``: on a tiny untrained model and a small synthetic set,
every constraint the sampler meets exactly is met, and the report holds every figure."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from motioncraft.cli.main import main as motioncraft
from motioncraft.errors import ConfigError
from motioncraft.evaluation.constraint_suite import (
    FIGURES,
    ConstraintSuiteSettings,
    constraints_table,
    evaluate_constraints,
)
from motioncraft.generation.pipeline import MotionCraft

SETTINGS = ConstraintSuiteSettings(clips=3, frames=60, steps=2)


@pytest.fixture(scope="module")
def synth(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from motioncraft.data.synth import build_synth

    return build_synth(
        tmp_path_factory.mktemp("suite") / "synth", num_text=40, num_speech=0, num_music=0, seed=1, progress=False
    )


@pytest.fixture(scope="module")
def results(model_dir, synth) -> dict:
    return evaluate_constraints(MotionCraft.load(model_dir, device="cpu"), synth, SETTINGS)


def test_the_constraints_the_sampler_meets_exactly_are_met(results):
    s = results["summary"]
    assert s["clips"] == 3 and len(results["clips"]) == 3
    assert s["kf_error"]["worst"] < 1e-4  # world joints at the keyed frames (m)
    assert s["ib_error"]["worst"] < 1e-4
    assert s["edit_kept_max"]["worst"] <= 1e-5
    assert s["path_error"]["worst"] < 1e-4
    assert s["path_error_text_only"]["mean"] > s["path_error"]["mean"]
    # the wrist target is reached better with guidance than without it, even by an untrained model
    assert s["joint_error"]["mean"] < s["joint_error_unguided"]["mean"]


def test_every_figure_is_reported_per_clip_and_summarised(results):
    for _, _, key in FIGURES:
        assert len(results["per_clip"][key]) == 3
        assert results["summary"][key]["worst"] >= results["summary"][key]["mean"]
    for task in ("kf", "ib"):
        assert 0 <= results["summary"][f"{task}_seams_passing"] <= 3
        free = results["summary"][f"{task}_seams_passing_unconstrained"]
        assert set(free) == {"source", "text_only"} and all(0 <= v <= 3 for v in free.values())
    table = constraints_table(results)
    assert "| keyframes (0, F/2, F-1) | joint error at keyed frames (m) |" in table
    assert "where nothing is constrained" in table
    json.dumps(results)  # JSON-ready


def test_a_dataset_without_enough_long_text_clips_is_a_config_error(model_dir, synth):
    with pytest.raises(ConfigError, match="text clip.*of at least 900 frames"):
        evaluate_constraints(MotionCraft.load(model_dir, device="cpu"), synth, ConstraintSuiteSettings(frames=900))


def test_the_cli_writes_the_report_and_refuses_to_replace_it(model_dir, synth, tmp_path, capsys):
    out = tmp_path / "out"
    args = ["eval", "--constraints", "--model", str(model_dir), "--data", str(synth), "--out", str(out)]
    args += ["--max-samples", "2", "--steps", "1", "--constraint-frames", "60", "--no-progress", "--device", "cpu"]
    args += ["--sampler", "dpmpp"]
    assert motioncraft(args) == 0
    assert "| constraint | figure | mean | worst clip |" in capsys.readouterr().out
    written = json.loads((out / "constraints.json").read_text())
    assert written["settings"]["clips"] == 2 and written["settings"]["steps"] == 1
    assert written["settings"]["sampler"] == "dpmpp"
    assert (out / "constraints.md").read_text().startswith("# Constraints: 2 test clips of 60 frames")
    before = (out / "constraints.json").read_text()
    assert motioncraft(args) == 2  # no --overwrite
    err = capsys.readouterr().err.strip()
    assert "--overwrite" in err and "\n" not in err
    assert (out / "constraints.json").read_text() == before
    assert motioncraft([*args, "--max-samples", "1", "--overwrite"]) == 2
    assert "--max-samples >= 2" in capsys.readouterr().err
