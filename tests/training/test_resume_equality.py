"""A run interrupted after 3 of 6 steps and resumed with ``--ckpt_path last`` ends with exactly the weights of
an uninterrupted 6-step run (same seed, CPU): data order, random crops, caption dropout, diffusion noise and
dropout masks are all functions of (seed, epoch, batch), not of the process's history.

Sequences have several captions, so the resumed run meets captions in another order than the uninterrupted
one: this holds because the text cache encodes each caption alone (:mod:`motioncraft.text.cache`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from safetensors.torch import load_file

from motioncraft.checkpoints import load_lightning_checkpoint
from motioncraft.cli.train import run
from motioncraft.data.store import DatasetWriter
from motioncraft.motion.layout import FRAME_DIM, SLICES
from motioncraft.training import TextToMotionTraining

from .conftest import TINY_BACKBONE, TINY_TEXT


class Crash(Exception):
    """Stands in for a kill: the process dies between two steps."""


def _dataset(out: Path, num: int = 10) -> Path:
    rng = np.random.default_rng(0)
    present = np.ones(FRAME_DIM, dtype=bool)
    present[SLICES["face_expr"].start : SLICES["face_shape"].stop] = False
    with DatasetWriter(out, name="resume", licence="CC0-1.0") as writer:
        for i in range(num):
            frames = int(rng.integers(48, 64))
            t = np.linspace(0, 2 * np.pi, frames)[:, None]
            motion = (0.3 * np.sin(t * (1 + i % 3) + np.arange(FRAME_DIM)[None] * 0.05)).astype(np.float32)
            motion[:, ~present] = 0
            split = "train" if i < num - 2 else "val"
            captions = [
                f"a person moves {word}" for word in ("slowly", "quickly", "forward", "in circles")[: 1 + i % 4]
            ]
            writer.add(f"s{i:02d}", motion=motion, present=present, split=split, captions=captions)
    return out


def _recipe(tmp_path: Path, name: str, dataset: Path, sampling: str = "items") -> tuple[Path, Path]:
    from motioncraft.recipes import find_recipe, read_yaml_mapping

    recipe = read_yaml_mapping(find_recipe("t2m/tiny-synth"))  # cond_dropout 0.1, dropout 0.1, grad clipping
    recipe["model"]["init_args"].update({"backbone": dict(TINY_BACKBONE), **TINY_TEXT, "warmup_steps": 1})
    recipe["data"]["init_args"].update(
        {"data_dir": str(dataset), "batch_size": 4, "min_frames": 40, "max_frames": 56, "sampling": sampling}
    )
    root = tmp_path / name
    recipe["trainer"].update(
        {
            "max_steps": 6,
            "default_root_dir": str(root),
            "val_check_interval": 2,
            "log_every_n_steps": 1,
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
                "every_n_train_steps": 3,
                "save_top_k": -1,
            },
        },
        {"class_path": "motioncraft.training.ExportModel"},
    ]
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(recipe))
    return path, root


@pytest.mark.parametrize("sampling", ["items", "frame"])  # frame: weighted draws (sequences of 48-63 frames)
def test_interrupted_and_resumed_fit_reaches_the_same_weights(tmp_path, monkeypatch, sampling):
    dataset = _dataset(tmp_path / "data")  # 8 train items in batches of 4: step 3 is mid-epoch
    straight, straight_root = _recipe(tmp_path, "straight", dataset, sampling)
    assert run("fit", ["--recipe", str(straight)]) == 0

    interrupted, root = _recipe(tmp_path, "interrupted", dataset, sampling)
    original = TextToMotionTraining.training_step

    def crash_at_step_3(self, batch, batch_idx):
        if self.global_step == 3:
            raise Crash
        return original(self, batch, batch_idx)

    monkeypatch.setattr(TextToMotionTraining, "training_step", crash_at_step_3)
    with pytest.raises(Crash):
        run("fit", ["--recipe", str(interrupted)])
    monkeypatch.undo()
    checkpoint = load_lightning_checkpoint(root / "checkpoints" / "last.ckpt")
    assert checkpoint["global_step"] == 3 and checkpoint["epoch"] == 1  # one batch into the second epoch
    assert not (root / "model").exists()

    assert run("fit", ["--recipe", str(interrupted), "--ckpt_path", "last"]) == 0
    expected = load_file(straight_root / "model" / "model.safetensors")
    resumed = load_file(root / "model" / "model.safetensors")
    assert expected.keys() == resumed.keys()
    different = [k for k in expected if not torch.equal(expected[k], resumed[k])]
    assert not different, f"{len(different)} of {len(expected)} tensors differ, e.g. {different[:3]}"
    at_step_3 = {k.removeprefix("model."): v for k, v in checkpoint["state_dict"].items()}
    trained = [k for k in expected if expected[k].is_floating_point() and not torch.equal(expected[k], at_step_3[k])]
    assert trained, "steps 4-6 changed nothing: the comparison would be vacuous"
