"""The paper-scale recipes run: two steps each on small MC-Bench datasets built from source copies in the real
layouts (HumanML3D/AMASS, BEAT2, FineDance) by the real converters, on the CPU in the recipes' own bf16-mixed
precision, overriding only sizes and paths; ``t2m/mix-mcbench`` also under DDP with two gloo processes.

The CLIP text tower the recipes name cannot be downloaded here: a randomly initialised 2-layer CLIP text
model in a local folder stands in, passed as a path (``model.text_backend_options``). The stage-2 recipes
(``s2g``, ``m2d``) train on the model the ``t2m/mix-mcbench`` run exported, as in the README's pipeline.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from motioncraft.checkpoints import load_lightning_checkpoint
from motioncraft.cli.train import run
from motioncraft.data.converters import beat2, finedance, humanml3d
from motioncraft.testing.source_layouts import (
    KnownMotion,
    write_beat2_source,
    write_finedance_source,
    write_humanml3d_source,
)

KIT = "./pose_data/KIT/3/kick_high_left02_poses.npy"
CMU = "./pose_data/CMU/01/01_01_poses.npy"


def _tiny_clip(directory: Path) -> Path:
    """A randomly initialised 2-layer CLIP text tower and a character-level CLIP tokenizer, saved locally."""
    import torch
    from transformers import CLIPTextConfig, CLIPTextModel, CLIPTokenizer

    vocab = {"<|startoftext|>": 0, "<|endoftext|>": 1}
    for ch in "abcdefghijklmnopqrstuvwxyz":
        vocab[ch] = len(vocab)
        vocab[ch + "</w>"] = len(vocab)
    sources = directory / "vocab"
    sources.mkdir(parents=True)
    (sources / "vocab.json").write_text(json.dumps(vocab), encoding="utf-8")
    (sources / "merges.txt").write_text("#version: 0.2\n", encoding="utf-8")
    tokenizer = CLIPTokenizer(vocab=str(sources / "vocab.json"), merges=str(sources / "merges.txt"))
    model_dir = directory / "clip"
    tokenizer.save_pretrained(model_dir)
    config = CLIPTextConfig(
        vocab_size=len(vocab), hidden_size=32, intermediate_size=64, num_hidden_layers=2, num_attention_heads=2,
        max_position_embeddings=77, bos_token_id=0, eos_token_id=1, pad_token_id=1,
    )  # fmt: skip
    torch.manual_seed(0)
    CLIPTextModel(config).save_pretrained(model_dir)
    return model_dir


@pytest.fixture(scope="module")
def mcbench(tmp_path_factory) -> dict[str, Path]:
    """HumanML3D (6 clips of 2 AMASS files), BEAT2 (4 recordings), FineDance (4 songs, one a cross-genre test
    song) built by their converters, and the stand-in CLIP folder."""
    tmp = tmp_path_factory.mktemp("mcbench")
    texts = {f"00000{i}": f"a person does move number {i}.#a/DET#0.0#0.0\nsomeone moves.#x#nan#nan\n" for i in range(6)}
    rows = [f"{KIT},0,60,000000.npy", f"{KIT},20,100,000001.npy", f"{KIT},40,117,000002.npy",
            f"{CMU},0,80,000003.npy", f"{CMU},30,150,000004.npy", f"{CMU},10,70,000005.npy"]  # fmt: skip
    hml_src = write_humanml3d_source(
        tmp / "src-hml",
        rows,
        texts,
        {"train": ["000000", "000001", "000003", "000004"], "val": ["000002"], "test": ["000005"]},  # fmt: skip
        {
            "KIT/3/kick_high_left02_stageii.npz": (KnownMotion(1, face=False), 120.0, 720),
            "CMU/01/01_01_stageii.npz": (KnownMotion(2, face=False), 60.0, 480),
        },  # fmt: skip
    )
    beat2_src = write_beat2_source(
        tmp / "src-beat2",
        {f"2_scott_0_{i}_{i}": (KnownMotion(10 + i), 150, ("train", "train", "val", "test")[i]) for i in range(4)},
    )
    label = {"name": "Wildfire", "style1": "Popping", "style2": "Street"}
    smplh = {"face": False, "jaw": False, "betas": False}
    fd_src = write_finedance_source(
        tmp / "src-fd",
        {i: (KnownMotion(20 + n, **smplh), 150, label) for n, i in enumerate(("001", "002", "003", "063"))},
    )
    return {
        "humanml3d": humanml3d.build(tmp / "humanml3d", src=hml_src, progress=False),
        "beat2": beat2.build(tmp / "beat2", src=beat2_src, progress=False),
        "finedance": finedance.build(tmp / "finedance", src=fd_src, progress=False),
        "clip": _tiny_clip(tmp / "clip"),
    }


def _sizes(root: Path) -> list[str]:
    return [
        "trainer.max_steps=2", f"trainer.default_root_dir={root}", "trainer.accelerator=cpu",
        "trainer.val_check_interval=2", "trainer.log_every_n_steps=1", "data.batch_size=2", "data.num_workers=0",
    ]  # fmt: skip


def _clip(data: dict[str, Path]) -> str:
    return f"model.text_backend_options={{name_or_path: {data['clip']}}}"


def _mix(data: dict[str, Path]) -> str:
    return f"data.data_dir=[{data['humanml3d']},{data['beat2']},{data['finedance']}]"


def _steps(root: Path) -> int:
    return load_lightning_checkpoint(root / "checkpoints" / "last.ckpt")["global_step"]


@pytest.fixture(scope="module")
def mix_model(mcbench, tmp_path_factory) -> Path:
    """``t2m/mix-mcbench`` for two steps: the stage-1 model the stage-2 recipes start from."""
    root = tmp_path_factory.mktemp("runs") / "t2m-mix-mcbench"
    assert run("fit", ["--recipe", "t2m/mix-mcbench", *_sizes(root), "trainer.devices=1", _mix(mcbench),
                       _clip(mcbench)]) == 0  # fmt: skip
    assert (root / "model" / "model.safetensors").is_file()
    return root


def test_mix_mcbench_runs_two_steps(mix_model):
    assert _steps(mix_model) == 2


@pytest.mark.slow
def test_basic_humanml3d_runs_two_steps(mcbench, tmp_path):
    root = tmp_path / "t2m-basic"
    overrides = [*_sizes(root), "trainer.devices=1", f"data.data_dir=[{mcbench['humanml3d']}]", _clip(mcbench)]
    assert run("fit", ["--recipe", "t2m/basic-humanml3d", *overrides]) == 0
    assert _steps(root) == 2 and (root / "model" / "model.safetensors").is_file()


@pytest.mark.slow
@pytest.mark.parametrize("recipe, dataset", [("s2g", "beat2"), ("m2d", "finedance")])
def test_stage2_recipes_run_two_steps_on_the_mix_model(mcbench, mix_model, tmp_path, recipe, dataset):
    root = tmp_path / recipe
    overrides = [*_sizes(root), "trainer.devices=1", f"data.data_dir={mcbench[dataset]}",
                 f"model.backbone={mix_model / 'model'}"]  # fmt: skip
    assert run("fit", ["--recipe", recipe, *overrides]) == 0
    assert _steps(root) == 2 and (root / "branch").is_dir()


@pytest.mark.slow
def test_mcbench_evaluator_runs_two_steps(mcbench, tmp_path):
    root = tmp_path / "eval-mcbench"
    assert run("fit", ["--recipe", "eval/mcbench", *_sizes(root), f"data.data_dir={mcbench['humanml3d']}"]) == 0
    assert (root / "evaluator").is_dir()


@pytest.mark.slow
@pytest.mark.skipif(sys.platform == "win32", reason="gloo DDP via subprocess launcher")
def test_mix_mcbench_runs_under_ddp_with_two_cpu_processes(mcbench, tmp_path):
    root = tmp_path / "t2m-mix-ddp"
    cmd = [sys.executable, "-m", "motioncraft.cli.main", "fit", "--recipe", "t2m/mix-mcbench", *_sizes(root),
           "trainer.strategy=ddp", "trainer.devices=2", _mix(mcbench), _clip(mcbench)]  # fmt: skip
    env = {**os.environ, "PL_DISABLE_FORK": "1", "OMP_NUM_THREADS": "1"}
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=900, env=env)
    assert done.returncode == 0, done.stderr[-3000:]
    assert _steps(root) == 2 and (root / "model" / "model.safetensors").is_file()
