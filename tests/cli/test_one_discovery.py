"""Every command scans the ``motioncraft.modalities`` entry points once and passes that registry down."""

from __future__ import annotations

import traceback
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
import yaml

from motioncraft.cli.main import dispatch
from motioncraft.plugins.registry import ENTRY_POINT_GROUP

from ..training.conftest import TINY_BACKBONE, TINY_TEXT, write_dataset


@pytest.fixture
def scans(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """The call stack of every scan of the plugin entry-point group (other groups are not counted)."""
    calls: list[str] = []
    real = metadata.entry_points

    def counting(**kwargs):
        if kwargs.get("group") == ENTRY_POINT_GROUP:
            calls.append("".join(traceback.format_stack(limit=12)))
        return real(**kwargs)

    monkeypatch.setattr(metadata, "entry_points", counting)
    return calls


def tiny_recipe(tmp_path: Path) -> Path:
    from motioncraft.recipes import core_recipe_root, read_yaml_mapping

    recipe = read_yaml_mapping(core_recipe_root() / "t2m" / "tiny-synth.yaml")  # by path: no discovery here
    recipe["model"]["init_args"].update({"backbone": dict(TINY_BACKBONE), **TINY_TEXT, "warmup_steps": 0})
    recipe["data"]["init_args"].update({"data_dir": str(write_dataset(tmp_path / "data")), "batch_size": 4})
    trainer = recipe["trainer"]
    trainer.update({"max_steps": 1, "val_check_interval": 1, "enable_progress_bar": False})
    trainer["callbacks"] = [c for c in trainer["callbacks"] if "ProgressBar" not in c["class_path"]]
    path = tmp_path / "recipe.yaml"
    path.write_text(yaml.safe_dump(recipe, sort_keys=False))
    return path


def test_fit_scans_once(scans, tmp_path):
    assert (
        dispatch(["fit", "--recipe", str(tiny_recipe(tmp_path)), f"trainer.default_root_dir={tmp_path / 'run'}"]) == 0
    )
    assert (tmp_path / "run" / "model" / "config.json").is_file()
    assert len(scans) == 1, "\n".join(scans)


def test_fit_with_strict_plugins_reuses_the_checked_registry(scans, tmp_path):
    recipe = tiny_recipe(tmp_path)
    assert dispatch(["--strict-plugins", "fit", "--recipe", str(recipe), f"trainer.default_root_dir={tmp_path}"]) == 0
    assert len(scans) == 1, "\n".join(scans)


def test_generate_with_a_branch_scans_once(scans, model_dir, branch_dirs, tmp_path):
    t = np.arange(16000) / 16000
    wav = tmp_path / "talk.wav"
    sf.write(wav, (0.3 * np.sin(2 * np.pi * 220 * t)).astype(np.float32), 16000)
    args = ["generate", "--model", str(model_dir), "--branch", str(branch_dirs["speech"]), "--speech", str(wav),
            "--text", "a person talks", "--steps", "2", "--device", "cpu", "--no-progress", "--out", str(tmp_path / "o")]  # fmt: skip
    assert dispatch(args) == 0
    assert (tmp_path / "o" / "motion.json").is_file()
    assert len(scans) == 1, "\n".join(scans)


def test_eval_scans_once(scans, model_dir, tmp_path):
    data = write_dataset(tmp_path / "data", num=12)
    args = ["eval", "--model", str(model_dir), "--data", str(data), "--split", "train", "--sanity-only",
            "--repeats", "1", "--steps", "1", "--batch-size", "4", "--no-progress", "--device", "cpu",
            "--out", str(tmp_path / "eval")]  # fmt: skip
    assert dispatch(args) == 0
    assert (tmp_path / "eval" / "results.json").is_file()
    assert len(scans) == 1, "\n".join(scans)


def test_serve_scans_once(scans, model_dir, branch_dirs, tmp_path, monkeypatch):
    pytest.importorskip("gradio")
    import motioncraft.app.page as page

    served = []
    monkeypatch.setattr(page, "launch", lambda blocks, studio, **kw: served.append(studio.modalities))
    args = ["serve", "--model", str(model_dir), "--branch", str(branch_dirs["speech"]), "--device", "cpu",
            "--workdir", str(tmp_path / "app")]  # fmt: skip
    assert dispatch(args) == 0
    assert served == [["speech"]]  # the page was built, with the speech upload
    assert len(scans) == 1, "\n".join(scans)


@pytest.mark.parametrize(
    "argv",
    [["recipes", "ls"], ["recipes", "show", "t2m/tiny-synth"], ["plugins", "list"], ["plugins", "doctor"]],
)
def test_listing_commands_scan_once(scans, argv, capsys):
    assert dispatch(argv) == 0
    assert len(scans) == 1, "\n".join(scans)


def speech_dataset(out: Path) -> Path:
    """Six train / one val / one test sequences with 2-channel speech features at 30 Hz."""
    from motioncraft.data.store import DatasetWriter
    from motioncraft.motion.layout import FRAME_DIM

    rng = np.random.default_rng(0)
    present = np.ones(FRAME_DIM, dtype=bool)
    with DatasetWriter(out, name="tiny-speech", licence="CC0-1.0", modalities={"speech": 30.0}) as writer:
        for i in range(8):
            motion = (0.3 * rng.standard_normal((40, FRAME_DIM))).astype(np.float32)
            speech = rng.random((40, 2)).astype(np.float32)
            split = "train" if i < 6 else ("val" if i == 6 else "test")
            writer.add(f"s{i}", motion, present, split, [f"a person talks {i}"], features={"speech": speech})
    return out


def test_a_stage2_fit_scans_once_its_control_module_gets_the_commands_registry(scans, tmp_path, model_dir):
    from importlib.resources import files

    from motioncraft.recipes import read_yaml_mapping

    recipe = read_yaml_mapping(Path(str(files("motioncraft_speech").joinpath("recipes", "s2g-synth.yaml"))))
    recipe["model"]["init_args"].update({"backbone": str(model_dir), "encoder": {"hidden_dim": 16, "num_layers": 1},
                                         "warmup_steps": 0})  # fmt: skip
    recipe["data"]["init_args"].update({"data_dir": str(speech_dataset(tmp_path / "data")), "batch_size": 2,
                                        "window": 32, "stride": 32})  # fmt: skip
    trainer = recipe["trainer"]
    trainer.update({"max_steps": 1, "val_check_interval": 1, "enable_progress_bar": False})
    trainer["callbacks"] = [c for c in trainer["callbacks"] if "ProgressBar" not in c["class_path"]]
    path = tmp_path / "s2g.yaml"
    path.write_text(yaml.safe_dump(recipe, sort_keys=False))
    assert dispatch(["fit", "--recipe", str(path), f"trainer.default_root_dir={tmp_path / 'run'}"]) == 0
    assert (tmp_path / "run" / "branch" / "branch.json").is_file()
    assert len(scans) == 1, "\n".join(scans)
