"""A NaN in a batch at a known step stops training with one clear line naming the step and the batch; the last
good checkpoint stays loadable with finite weights, and through the CLI the exit code is 2.

The NaN enters as a poisoned batch (a callback overwrites the batch's motion with NaN at step 3), which is how
bad data reaches the loss in practice; dataset builders themselves refuse NaN values.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import torch
import yaml

from motioncraft.checkpoints import load_lightning_checkpoint
from motioncraft.cli.train import run
from motioncraft.training import NonFiniteLossError

from .conftest import TINY_BACKBONE, TINY_TEXT

POISON_STEP = 3
POISON = '''
import lightning as L
import torch


class NanAt(L.Callback):
    """Replace the motion of the batch of global step ``step`` by NaN."""

    def __init__(self, step: int):
        self.step = step

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx):
        if trainer.global_step == self.step:
            batch["motion"].fill_(float("nan"))
'''
MESSAGE = re.compile(rf"non-finite training loss nan at global step {POISON_STEP} \(batch (\d+), ids \[.+\]\)")


@pytest.fixture
def poisoned_recipe(tmp_path: Path, tiny_dataset: Path, monkeypatch) -> tuple[Path, Path]:
    from motioncraft.recipes import find_recipe, read_yaml_mapping

    (tmp_path / "poison_callbacks.py").write_text(POISON)
    monkeypatch.syspath_prepend(str(tmp_path))
    recipe = read_yaml_mapping(find_recipe("t2m/tiny-synth"))
    recipe["model"]["init_args"].update({"backbone": dict(TINY_BACKBONE), **TINY_TEXT, "warmup_steps": 0})
    recipe["data"]["init_args"].update({"data_dir": str(tiny_dataset), "batch_size": 4})
    root = tmp_path / "run"
    recipe["trainer"].update(
        {
            "max_steps": 6,
            "default_root_dir": str(root),
            "val_check_interval": 2,
            "enable_progress_bar": False,
            "enable_model_summary": False,
            "logger": False,
        }
    )
    recipe["trainer"]["callbacks"] = [
        {
            "class_path": "lightning.pytorch.callbacks.ModelCheckpoint",
            "init_args": {
                "dirpath": str(root / "checkpoints"),
                "save_last": True,
                "every_n_train_steps": 2,
                "save_top_k": -1,
            },
        },
        {"class_path": "motioncraft.training.ExportModel"},
        {"class_path": "poison_callbacks.NanAt", "init_args": {"step": POISON_STEP}},
    ]
    path = tmp_path / "recipe.yaml"
    path.write_text(yaml.safe_dump(recipe))
    return path, root


def _assert_last_good_checkpoint(root: Path) -> None:
    checkpoints = root / "checkpoints"
    assert not [p.name for p in checkpoints.iterdir() if not p.name.endswith(".ckpt")]  # no half-written files
    last = load_lightning_checkpoint(checkpoints / "last.ckpt")
    assert last["global_step"] == POISON_STEP - 1
    weights = {k: v for k, v in last["state_dict"].items() if v.is_floating_point()}
    assert weights and all(torch.isfinite(v).all() for v in weights.values())
    for name, state in last["optimizer_states"][0]["state"].items():
        assert all(torch.isfinite(v).all() for v in state.values() if torch.is_tensor(v)), name
    assert not (root / "model").exists()  # fit did not end: no bundle exported from a failed run


def test_nan_loss_stops_with_one_line_naming_step_and_batch(poisoned_recipe):
    recipe, root = poisoned_recipe
    with pytest.raises(NonFiniteLossError) as info:
        run("fit", ["--recipe", str(recipe), "--allow-any-class"])
    message = str(info.value)
    assert "\n" not in message and MESSAGE.search(message), message
    assert int(MESSAGE.search(message).group(1)) == POISON_STEP % 2  # 2 batches per epoch: batch 1 of epoch 1
    _assert_last_good_checkpoint(root)


def test_nan_loss_through_the_cli_exits_2(poisoned_recipe, tmp_path):
    recipe, root = poisoned_recipe
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")]),
        "OMP_NUM_THREADS": "1",
    }
    env.pop("MOTIONCRAFT_DEBUG", None)
    result = subprocess.run(
        [sys.executable, "-m", "motioncraft.cli.main", "fit", "--recipe", str(recipe), "--allow-any-class"],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
        cwd=tmp_path,
    )
    assert result.returncode == 2, result.stderr[-3000:]
    assert "Traceback" not in result.stderr
    last_line = result.stderr.strip().splitlines()[-1]
    assert last_line.startswith("motioncraft: error: ") and MESSAGE.search(last_line), result.stderr[-2000:]
    _assert_last_good_checkpoint(root)
