from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
import yaml

from motioncraft.checkpoints import load_lightning_checkpoint, load_model
from motioncraft.cli.main import main as motioncraft
from motioncraft.cli.train import run
from motioncraft.errors import ConfigError
from motioncraft.recipes import list_recipes
from motioncraft.training.lightning_cli import (
    check_class_paths,
    condense_parser_error,
    translate_overrides,
    validate_recipe,
)

from .conftest import TINY_BACKBONE, TINY_TEXT


def test_overrides_accept_both_styles():
    assert translate_overrides(["trainer.max_steps=5", "--model.lr", "1e-3", "--data.batch_size=2"]) == [
        "--trainer.max_steps=5",
        "--model.lr",
        "1e-3",
        "--data.batch_size=2",
    ]


def test_class_paths_outside_the_allow_list_are_refused():
    recipe = {"model": {"class_path": "os.system", "init_args": {}}}
    with pytest.raises(ConfigError, match="os.system"):
        check_class_paths(recipe, ("motioncraft", "torch"), source="r.yaml")
    check_class_paths(
        {"model": {"class_path": "motioncraft.training.TextToMotionTraining"}}, ("motioncraft",), source="r"
    )


def test_parser_errors_condense_to_the_key_and_problem():
    message = (
        'Parser key "model":\n  Does not validate against any of the Union subtypes\n  Subtypes: [...]\n  Errors:\n'
        "    - Problem with given class_path 'motioncraft.training.TextToMotionTraining':\n        Option 'bogus' is not accepted\n"
        "    - Expected a <class 'NoneType'>\n  Given value type: <class 'dict'>"
    )
    line = condense_parser_error(message)
    assert "bogus" in line and "\n" not in line and "NoneType" not in line


SHIPPED = [info.name for info in list_recipes() if info.name.startswith("t2m/")]


def test_the_core_recipes_are_found():
    assert {"t2m/tiny-synth", "t2m/basic-humanml3d", "t2m/mix-mcbench", "t2m/mix-large"} <= set(SHIPPED)


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_t2m_recipe_parses_and_instantiates(name, tmp_path):
    overrides = [f"trainer.default_root_dir={tmp_path}"]
    if "synth" not in name:
        # paper-scale recipes name a GPU precision and the CLIP text tower, which cannot be downloaded here:
        # validate everything but those two against what this machine has
        overrides += ["trainer.precision=32-true", "model.text_backend=minilm"]
    cli = validate_recipe(name, overrides)
    # the overridden root moved every ${trainer.default_root_dir} path of the recipe
    assert cli.trainer.checkpoint_callback.dirpath == str(tmp_path / "checkpoints")
    assert {logger.save_dir for logger in cli.trainer.loggers} == {str(tmp_path)}
    assert cli.model.__class__.__name__ == "TextToMotionTraining"
    assert cli.datamodule.__class__.__name__ == "MotionDataModule"
    assert cli.trainer.max_steps > 0


def _write_recipe(tmp_path: Path, dataset: Path, **model_args) -> Path:
    from motioncraft.recipes import find_recipe, read_yaml_mapping

    recipe = read_yaml_mapping(find_recipe("t2m/tiny-synth"))
    recipe["model"]["init_args"].update({"backbone": dict(TINY_BACKBONE), **TINY_TEXT, "warmup_steps": 0, **model_args})
    root = tmp_path / "run"
    recipe["data"]["init_args"].update({"data_dir": str(dataset), "batch_size": 4})
    recipe["trainer"].update(
        {
            "max_steps": 4,
            "default_root_dir": str(root),
            "val_check_interval": 2,
            "log_every_n_steps": 1,
            "enable_progress_bar": False,
        }
    )
    recipe["trainer"]["logger"] = [
        {"class_path": "lightning.pytorch.loggers.CSVLogger", "init_args": {"save_dir": str(root)}}
    ]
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
    ]
    path = tmp_path / "recipe.yaml"
    path.write_text(yaml.safe_dump(recipe))
    return path


def test_unknown_key_and_wrong_type_name_the_key(tmp_path, tiny_dataset):
    recipe = _write_recipe(tmp_path, tiny_dataset)
    with pytest.raises(ConfigError, match="bogus"):
        run("fit", ["--recipe", str(recipe), "model.bogus=1"])
    with pytest.raises(ConfigError, match="lr"):
        run("fit", ["--recipe", str(recipe), "model.lr=fast"])
    with pytest.raises(ConfigError, match="max_stepz"):
        run("fit", ["--recipe", str(recipe), "trainer.max_stepz=3"])
    # a value of the right type that the constructor refuses is a user error too, not an internal one
    with pytest.raises(ConfigError, match="cond_dropout"):
        run("fit", ["--recipe", str(recipe), "model.cond_dropout=1.5"])


def test_overrides_are_merged_before_interpolations_resolve(tmp_path, tiny_dataset, capsys):
    recipe = _write_recipe(tmp_path, tiny_dataset)
    root = tmp_path / "run"
    text = recipe.read_text().replace(f"save_dir: {root}", "save_dir: ${trainer.default_root_dir}")
    text = text.replace(f"dirpath: {root}/", "dirpath: ${trainer.default_root_dir}/")
    assert text.count("${trainer.default_root_dir}") == 2  # the logger's and the checkpoints' folders
    recipe.write_text(text)
    for form in (["trainer.default_root_dir=/x/run"], ["--trainer.default_root_dir", "/x/run"]):
        with pytest.raises(SystemExit) as done:
            run("fit", ["--recipe", str(recipe), *form, "--print-config"])
        assert done.value.code == 0
        printed = capsys.readouterr().out
        assert "dirpath: /x/run/checkpoints" in printed and "save_dir: /x/run" in printed and "${" not in printed
    # an override may itself interpolate: it is resolved against the merged configuration
    with pytest.raises(SystemExit):
        run("fit", ["--recipe", str(recipe), "trainer.default_root_dir=/y", "data.data_dir=${trainer.default_root_dir}/d",
                    "--print-config"])  # fmt: skip
    assert "data_dir: /y/d" in capsys.readouterr().out


def test_bad_keys_in_the_recipe_and_bad_interpolations_are_one_line_errors(tmp_path, tiny_dataset, capsys):
    recipe = _write_recipe(tmp_path, tiny_dataset)
    text = recipe.read_text()
    recipe.write_text(text.replace("max_steps: 4", "max_stepz: 4"))
    with pytest.raises(ConfigError, match="max_stepz") as err:
        run("fit", ["--recipe", str(recipe)])
    assert str(recipe) in str(err.value) and "\n" not in str(err.value)
    recipe.write_text(text.replace(f"dirpath: {tmp_path / 'run' / 'checkpoints'}", "dirpath: ${trainer.nowhere}/c"))
    with pytest.raises(ConfigError, match="trainer.nowhere") as err:
        run("fit", ["--recipe", str(recipe)])
    assert str(recipe) in str(err.value) and "\n" not in str(err.value)
    # through the CLI: one line on stderr, exit code 2
    assert motioncraft(["fit", "--recipe", str(recipe)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "trainer.nowhere" in lines[0]


def test_fit_writes_checkpoints_and_a_loadable_bundle_then_resumes(tmp_path, tiny_dataset):
    recipe = _write_recipe(tmp_path, tiny_dataset)
    root = tmp_path / "run"
    assert run("fit", ["--recipe", str(recipe)]) == 0
    last = root / "checkpoints" / "last.ckpt"
    checkpoint = load_lightning_checkpoint(last)
    assert checkpoint["global_step"] == 4

    bundle = root / "model"
    config = json.loads((bundle / "config.json").read_text())
    assert config["training"]["global_step"] == 4 and len(config["backbone_id"]) == 16
    model = load_model(bundle)
    assert torch.equal(model.mean, checkpoint["state_dict"]["model.mean"])  # statistics travel with the weights
    assert not torch.equal(model.std, torch.ones_like(model.std))

    # resume: continues from step 4 to the new max_steps instead of starting over
    assert run("fit", ["--recipe", str(recipe), "--ckpt_path", "last", "trainer.max_steps=6"]) == 0
    assert load_lightning_checkpoint(last)["global_step"] == 6


def test_resuming_into_another_size_is_a_config_error(tmp_path, tiny_dataset):
    recipe = _write_recipe(tmp_path, tiny_dataset)
    assert run("fit", ["--recipe", str(recipe)]) == 0
    bigger = json.dumps({**TINY_BACKBONE, "num_layers": 2})
    with pytest.raises(ConfigError, match="another model size or layout"):
        run("fit", ["--recipe", str(recipe), "--ckpt_path", "last", f"model.backbone={bigger}", "trainer.max_steps=6"])


def test_enable_progress_bar_false_drops_the_recipes_progress_bar(tmp_path):
    # Lightning refuses a progress-bar callback with enable_progress_bar=False; the override means "no bar"
    cli = validate_recipe("t2m/tiny-synth", ["trainer.enable_progress_bar=false", "model.text_backend=minilm",
                                             f"trainer.default_root_dir={tmp_path}"])  # fmt: skip
    assert cli.trainer.progress_bar_callback is None
    assert not [c for c in cli.trainer.callbacks if "ProgressBar" in type(c).__name__]
