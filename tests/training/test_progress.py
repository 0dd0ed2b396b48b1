"""What a training run prints: a step counter, no Lightning deprecation warnings, no cloud-logging tips."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from pathlib import Path
from types import SimpleNamespace

import pytest

from motioncraft.training.lightning_cli import prepare_recipe
from motioncraft.training.progress import StepProgressBar, quiet_lightning

from .conftest import write_dataset

pytest.importorskip("lightning")


def test_the_quick_start_fit_prints_steps_and_no_noise(tmp_path: Path) -> None:
    """The stage-1 training of ``motioncraft quickstart`` (same recipe, same entry point), tiny and short."""
    data = write_dataset(tmp_path / "data")
    tiny = ["model.backbone.num_layers=1", "model.backbone.part_dim=16", "model.text_width=32", "model.text_ff_dim=64"]
    args = [
        "--recipe",
        "t2m/quickstart-synth",
        f"data.data_dir={data}",
        "data.batch_size=4",
        "seed_everything=0",
        f"trainer.default_root_dir={tmp_path / 'run'}",
        "trainer.max_steps=4",
        "trainer.val_check_interval=2",
        "trainer.log_every_n_steps=1",
        *tiny,
    ]
    script = f"from motioncraft.cli.train import run\nraise SystemExit(run('fit', {args!r}))\n"
    result = subprocess.run(
        [sys.executable, "-W", "default", "-c", script],
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, "COLUMNS": "100"},
    )
    out = result.stdout + result.stderr
    assert result.returncode == 0, out
    assert "step" in out and "4/4" in out, out  # one bar for the run, counted in optimizer steps
    assert "Epoch" not in out and "/-2" not in out, out
    assert "litlogger" not in out and "Tip" not in out, out
    assert "deprecated" not in out.lower() and "Warning" not in out, out
    assert "v_num" not in out and "train/loss" in out, out


def test_recipes_get_the_step_bar_with_their_arguments() -> None:
    _, recipe = prepare_recipe("t2m/quickstart-synth")
    paths = [c["class_path"] for c in recipe["trainer"]["callbacks"]]
    assert "motioncraft.training.progress.StepProgressBar" in paths
    assert "lightning.pytorch.callbacks.RichProgressBar" not in paths


@pytest.mark.parametrize(
    ("max_steps", "max_epochs", "steps"), [(400, None, True), (400, -1, True), (-1, 3, False), (400, 3, False)]
)
def test_steps_are_counted_only_when_they_bound_the_run(max_steps, max_epochs, steps) -> None:
    bar = StepProgressBar()
    bar._trainer = SimpleNamespace(max_steps=max_steps, max_epochs=max_epochs, current_epoch=0)
    assert bar.counts_steps is steps
    if steps:
        assert bar.total_train_batches == max_steps and bar._get_train_description(0).strip() == "step"
    else:
        assert bar._get_train_description(2).startswith("Epoch 2/")


def test_quiet_lightning_keeps_other_warnings() -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with quiet_lightning():
            warnings.warn_explicit("old API", FutureWarning, "lightning/pytorch/x.py", 1, module="lightning.pytorch.x")
            warnings.warn("your setting looks wrong", UserWarning, stacklevel=1)
            warnings.warn_explicit("old API", FutureWarning, "mine.py", 1, module="mine")
    assert [str(w.message) for w in caught] == ["your setting looks wrong", "old API"]
