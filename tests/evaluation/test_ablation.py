"""The ablation harness: rows read from recipes, trained through ``fit``, scored, tabulated, resumed."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from motioncraft.errors import ConfigError
from motioncraft.evaluation.ablation import (
    DEFAULT_ROWS,
    AblationRow,
    available_rows,
    resolve_rows,
    run_ablation,
)
from motioncraft.evaluation.report import ABLATION_JSON, ABLATION_MD
from motioncraft.evaluation.runner import EvalSettings
from motioncraft.recipes import find_recipe, read_yaml_mapping

from .test_runner import TINY_BACKBONE, save_tiny_evaluator, write_eval_dataset

#: the paper's four design rows and the sizes, (static, dynamic, size)
PAPER_ROWS = {
    "full": (True, True, "tiny"),
    "static-off": (False, True, "tiny"),
    "dynamic-off": (True, False, "tiny"),
    "both-off": (False, False, "tiny"),
    "small": (True, True, "small"),
    "small-deep": (True, True, "small-deep"),
    "medium": (True, True, "medium"),
    "large": (True, True, "large"),
}


#: the model-space rows (canonical windows, root encoding, velocity loss weight, loss weights, prediction), all Tiny
#: with both graphs
SPACE_ROWS = {
    "space-paper": (False, "absolute", 0.0, {}, "x0"),
    "space-canonical": (True, "absolute", 0.0, {}, "x0"),
    "space-no-vel-loss": (True, "velocity", 0.0, {}, "x0"),
    "space-vel-loss-only": (False, "absolute", 1.0, {}, "x0"),
    "space-trans-weight": (True, "velocity", 1.0, {"trans": 10.0}, "x0"),
    "space-v-prediction": (True, "velocity", 1.0, {}, "v"),
}
DEFAULT_SPACE = (True, "velocity", 1.0, {}, "x0")


def test_the_shipped_rows_are_the_papers_and_the_model_space_rows():
    rows = available_rows()
    design = {name: (r.static_graph, r.dynamic_graph, r.size) for name, r in rows.items()}
    assert design == PAPER_ROWS | {name: (True, True, "tiny") for name in SPACE_ROWS}
    spaces = {name: tuple(r.model_space.values()) for name, r in rows.items()}
    assert spaces == {name: DEFAULT_SPACE for name in PAPER_ROWS} | SPACE_ROWS
    assert (rows["large"].num_layers, rows["large"].part_dim) == (16, 128)
    assert set(DEFAULT_ROWS) == {"full", "static-off", "dynamic-off", "both-off"}
    assert all(r.description.startswith(f"Ablation row {r.name}:") for r in rows.values())


@pytest.mark.parametrize("name", sorted(PAPER_ROWS | SPACE_ROWS))
def test_every_ablation_recipe_parses_and_instantiates(name, tmp_path):
    from motioncraft.training.lightning_cli import validate_recipe

    cli = validate_recipe(f"ablation/{name}", [f"trainer.default_root_dir={tmp_path}"])
    assert cli.trainer.checkpoint_callback.dirpath == str(tmp_path / "checkpoints")
    assert {logger.save_dir for logger in cli.trainer.loggers} == {str(tmp_path)}
    config = cli.model.model.backbone.config
    static, dynamic, _ = PAPER_ROWS.get(name, (True, True, "tiny"))
    assert (config.static_graph, config.dynamic_graph) == (static, dynamic)
    assert cli.trainer.max_steps == available_rows()[name].max_steps
    canonical, root, _, _, prediction = SPACE_ROWS.get(name, DEFAULT_SPACE)
    assert cli.model.model.representation.to_dict() == {"canonical": canonical, "root": root}
    assert cli.model.model.prediction.kind == prediction


def test_rows_resolve_from_names_files_and_all(tmp_path):
    assert [r.name for r in resolve_rows("full, both-off")] == ["full", "both-off"]
    assert len(resolve_rows("all")) == len(PAPER_ROWS) + len(SPACE_ROWS)
    assert [r.name for r in resolve_rows(None)] == list(DEFAULT_ROWS)
    mine = tmp_path / "mine.yaml"
    mine.write_text(find_recipe("ablation/full").read_text())
    assert resolve_rows([str(mine)])[0].name == "mine"
    with pytest.raises(ConfigError, match="unknown ablation row 'nope'"):
        resolve_rows("nope")
    with pytest.raises(ConfigError, match="distinct"):
        resolve_rows("full,full")
    bad = tmp_path / "bad.yaml"
    bad.write_text("model: {class_path: motioncraft.evaluation.training.EvaluatorModule}\ntrainer: {max_steps: 3}\n")
    with pytest.raises(ConfigError, match="TextToMotionTraining"):
        AblationRow.from_recipe("bad", bad)


def test_every_row_writes_under_its_root_dir():
    """Logs and checkpoints follow ``${trainer.default_root_dir}``, so overriding it moves the whole run."""
    for name in sorted(PAPER_ROWS | SPACE_ROWS):
        trainer = read_yaml_mapping(find_recipe(f"ablation/{name}"))["trainer"]
        paths = [logger["init_args"]["save_dir"] for logger in trainer["logger"]]
        paths += [c["init_args"]["dirpath"] for c in trainer["callbacks"] if "dirpath" in c.get("init_args", {})]
        assert paths and all(p.startswith("${trainer.default_root_dir}") for p in paths), name


def tiny_row_recipe(folder: Path, name: str) -> Path:
    """A shipped row with the backbone and text stack shrunk to seconds of CPU (its graph switches kept)."""
    recipe = read_yaml_mapping(find_recipe(f"ablation/{name}"))
    args = recipe["model"]["init_args"]
    args["backbone"] = {**TINY_BACKBONE, **args["backbone"]}
    args.update({"text_width": 32, "text_layers": 1, "text_heads": 2, "text_ff_dim": 64, "warmup_steps": 0})
    recipe["data"]["init_args"]["batch_size"] = 4
    recipe["trainer"].update({"enable_progress_bar": False, "val_check_interval": 1000, "num_sanity_val_steps": 0})
    recipe["trainer"]["callbacks"] = [
        c for c in recipe["trainer"]["callbacks"] if "RichProgressBar" not in c["class_path"]
    ]
    path = folder / f"{name}.yaml"
    folder.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(recipe, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def ablation_data(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("ablation")
    data = write_eval_dataset(root / "data", test=32, train=6)
    return {"root": root, "data": data, "evaluator": save_tiny_evaluator(root / "evaluator", data)}


def test_two_rows_train_score_tabulate_and_resume(ablation_data, tmp_path):
    rows = resolve_rows([str(tiny_row_recipe(tmp_path / "rows", n)) for n in ("full", "both-off")])
    out = tmp_path / "out"
    settings = EvalSettings(repeats=2, steps=1)
    logs: list[str] = []

    def run() -> dict:
        logs.clear()
        return run_ablation(
            rows,
            data=ablation_data["data"],
            evaluator=ablation_data["evaluator"],
            out_dir=out,
            settings=settings,
            max_steps=2,
            log=logs.append,
        )

    ablation = run()

    assert [r["name"] for r in ablation["rows"]] == ["full", "both-off"]
    full, off = ablation["rows"]
    assert (full["static_graph"], full["dynamic_graph"], off["static_graph"], off["dynamic_graph"]) == (
        True,
        True,
        False,
        False,
    )
    assert full["global_step"] == off["global_step"] == 2
    assert full["parameters"] > off["parameters"]  # the graphs have weights
    for row in ablation["rows"]:
        assert row["counts"]["top1"] == {"num_samples": 32, "num_dropped": 0}
        assert row["metrics"]["fid"]["n"] == 2 and row["metrics"]["fid"]["ci95"] is not None
        assert (out / row["name"] / "model" / "config.json").is_file()
        assert (out / row["name"] / "eval" / "results.md").is_file()
        assert not (Path.cwd() / "runs" / "ablation" / row["name"]).exists()  # nothing outside OUT
    # the recipe copy is the row's recipe as written; its logs followed trainer.default_root_dir into OUT/<row>
    copy = (out / "full" / "recipe.yaml").read_text()
    assert copy.endswith((tmp_path / "rows" / "full.yaml").read_text())
    assert "${trainer.default_root_dir}" in copy
    saved_config = (out / "full" / "logs" / "version_0" / "config.yaml").read_text()  # LightningCLI saves it there
    assert f"dirpath: {(out / 'full').resolve() / 'checkpoints'}" in saved_config and "${" not in saved_config
    assert ablation["ground_truth"]["fid"]["mean"] == pytest.approx(0.0, abs=1e-6)

    saved = json.loads((out / ABLATION_JSON).read_text())
    assert [r["name"] for r in saved["rows"]] == ["full", "both-off"]
    table = (out / ABLATION_MD).read_text()
    assert "## (a) Model design" in table and "| ✗ | ✗ | both-off |" in table and "| ✓ | ✓ | full |" in table
    assert "## (b) Scaling" not in table  # no row of another size

    # a second run reuses both models and both results
    again = run()
    assert sum("reusing the model" in line for line in logs) == 2 and sum("reusing" in line for line in logs) == 4
    assert again["rows"][0]["metrics"] == ablation["rows"][0]["metrics"]
    # results written before the guidance and cleanup fields existed count as what they ran with (neither)
    for name in ("full", "both-off"):
        path = out / name / "eval" / "results.json"
        written = json.loads(path.read_text())
        assert written["protocol"]["guidance"] is None and written["protocol"]["cleanup"] == []
        del written["protocol"]["guidance"], written["protocol"]["cleanup"]
        path.write_text(json.dumps(written))
    run()
    assert sum("reusing" in line for line in logs) == 4
    # another protocol re-scores without retraining
    logs.clear()
    run_ablation(
        rows[:1],
        data=ablation_data["data"],
        evaluator=ablation_data["evaluator"],
        out_dir=out,
        settings=EvalSettings(repeats=1, steps=1),
        max_steps=2,
        log=logs.append,
    )
    assert sum("reusing" in line for line in logs) == 1
    # overrides change what is trained: the row is retrained, and the table shows the trained size
    logs.clear()
    changed = run_ablation(
        rows[:1],
        data=ablation_data["data"],
        evaluator=ablation_data["evaluator"],
        out_dir=out,
        settings=EvalSettings(repeats=1, steps=1),
        max_steps=2,
        overrides=["model.backbone.num_layers=2"],
        log=logs.append,
    )
    assert not any("reusing the model" in line for line in logs)
    assert changed["rows"][0]["num_layers"] == 2 and full["num_layers"] == 1
    assert "# overrides: model.backbone.num_layers=2" in (out / "full" / "recipe.yaml").read_text()


def test_only_text_to_motion_rows_are_scored(ablation_data, tmp_path):
    with pytest.raises(ConfigError, match="text-to-motion"):
        run_ablation(
            resolve_rows("full"),
            data=ablation_data["data"],
            evaluator=ablation_data["evaluator"],
            out_dir=tmp_path,
            settings=EvalSettings(task="s2g"),
        )


def test_ablate_cli_lists_rows_and_needs_its_folders(capsys):
    from motioncraft.cli.ablate import main

    assert main(["--list"]) == 0
    listing = capsys.readouterr().out
    assert "static-off" in listing and "large        large (16, 128), static on, dynamic on" in listing
    with pytest.raises(ConfigError, match="--data, --evaluator, --out"):
        main([])
    with pytest.raises(ConfigError, match="overrides must be KEY=VALUE, got 'model.lr'"):
        main(["--data", "d", "--evaluator", "e", "--out", "o", "model.lr"])


@pytest.mark.slow
def test_ablate_cli_on_the_shipped_recipes(ablation_data, tmp_path, capsys):
    """The full path: shipped Tiny recipes (4 layers, MiniLM), 3 steps each, CLI output."""
    from motioncraft.cli.ablate import main

    out = tmp_path / "out"
    code = main(
        [
            "--data",
            str(ablation_data["data"]),
            "--evaluator",
            str(ablation_data["evaluator"]),
            "--out",
            str(out),
            "--rows",
            "full,both-off",
            "--max-steps",
            "3",
            "--repeats",
            "2",
            "--steps",
            "2",
            "--no-progress",
        ]
    )
    assert code == 0
    printed = capsys.readouterr().out
    assert "## (a) Model design" in printed and "| ✗ | ✗ | both-off |" in printed
    assert json.loads((out / ABLATION_JSON).read_text())["rows"][1]["name"] == "both-off"
