"""DDP on CPU: two gloo processes train, write one checkpoint that loads, and resume from it."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from motioncraft.checkpoints import load_lightning_checkpoint, load_model

from .test_lightning_cli import _write_recipe

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="gloo DDP via subprocess launcher")


def _fit(recipe: Path, *extra: str) -> subprocess.CompletedProcess:
    cmd = [
        sys.executable,
        "-m",
        "motioncraft.cli.main",
        "fit",
        "--recipe",
        str(recipe),
        "trainer.strategy=ddp",
        "trainer.devices=2",
        "trainer.accelerator=cpu",
        *extra,
    ]
    env = {**os.environ, "PL_DISABLE_FORK": "1", "OMP_NUM_THREADS": "1"}
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)


def test_ddp_two_cpu_processes_train_checkpoint_and_resume(tmp_path, tiny_dataset):
    recipe = _write_recipe(tmp_path, tiny_dataset)
    first = _fit(recipe)
    assert first.returncode == 0, first.stderr[-2000:]
    checkpoints = tmp_path / "run" / "checkpoints"
    assert (checkpoints / "last.ckpt").is_file()
    assert load_lightning_checkpoint(checkpoints / "last.ckpt")["global_step"] == 4
    load_model(tmp_path / "run" / "model")  # the exported bundle (written by rank 0 only) loads

    second = _fit(recipe, "--ckpt_path", "last", "trainer.max_steps=6")
    assert second.returncode == 0, second.stderr[-2000:]
    assert load_lightning_checkpoint(checkpoints / "last.ckpt")["global_step"] == 6
