"""The paper's ablation study (Tab. ablation) as a harness: train each row's recipe through ``fit``, score it on T2M.

A row is a recipe ``recipes/ablation/<row>.yaml`` (or any recipe file): the static/dynamic-graph switches and the
model size are read from its ``model.init_args`` (``size`` and ``backbone`` overrides), so adding a row is adding a
recipe. :func:`run_ablation` trains every row into ``OUT/<row>/`` with
``motioncraft fit --recipe OUT/<row>/recipe.yaml data.init_args.data_dir=... trainer.default_root_dir=OUT/<row>
trainer.max_steps=...`` (the copy is the row's recipe verbatim; its logs and checkpoints follow
``${trainer.default_root_dir}``, as in every shipped recipe), scores the
exported model with :func:`~motioncraft.evaluation.runner.evaluate` into ``OUT/<row>/eval/``, and rewrites
``OUT/ablation.json`` / ``ablation.md`` after every row. A row whose model already finished its steps and whose
results exist is reused, so an interrupted ablation resumes; ``overwrite`` retrains everything.
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

from motioncraft.errors import ConfigError
from motioncraft.evaluation.report import RESULTS_JSON, write_ablation, write_results
from motioncraft.evaluation.runner import EvalSettings, evaluate, library_versions

if TYPE_CHECKING:  # pragma: no cover
    from motioncraft.plugins.registry import Registry

__all__ = [
    "DEFAULT_ROWS",
    "ROW_PREFIX",
    "AblationRow",
    "available_rows",
    "resolve_rows",
    "run_ablation",
    "train_row",
]

#: recipes named ``ablation/<row>`` are the shipped rows
ROW_PREFIX = "ablation/"
#: the paper's upper half (model design), run when no rows are named
DEFAULT_ROWS = ("both-off", "dynamic-off", "static-off", "full")
#: the size the model-design rows use (the paper's main model)
REFERENCE_SIZE = "tiny"
FORMAT = "motioncraft.ablation-results"

Log = Callable[[str], None]
ProgressFactory = Callable[[str], Any]


@dataclass(frozen=True)
class AblationRow:
    """One row of the ablation table: its recipe and the switches and size read from it."""

    name: str
    recipe: Path
    description: str
    size: str
    num_layers: int
    part_dim: int
    static_graph: bool
    dynamic_graph: bool
    max_steps: int
    #: what the denoiser models and its loss (``TextToMotionTraining``'s arguments; the defaults when the recipe is silent)
    model_space: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def from_recipe(cls, name: str, path: str | Path) -> AblationRow:
        """Read a text-to-motion recipe; :class:`ConfigError` naming the file when it is not one."""
        from motioncraft.models.config import BackboneConfig
        from motioncraft.recipes import read_yaml_mapping

        path = Path(path)
        recipe = read_yaml_mapping(path)
        model = recipe.get("model") or {}
        args = model.get("init_args") or {}
        if not str(model.get("class_path", "")).endswith("TextToMotionTraining"):
            raise ConfigError("an ablation row must be a text-to-motion (TextToMotionTraining) recipe", path=path)
        size = str(args.get("size", REFERENCE_SIZE))
        config = BackboneConfig.named(size, **dict(args.get("backbone") or {}))
        steps = (recipe.get("trainer") or {}).get("max_steps")
        if not isinstance(steps, int) or steps < 1:
            raise ConfigError(f"trainer.max_steps must be a positive integer, got {steps!r}", path=path)
        return cls(
            name=name,
            recipe=path,
            description=_description(path),
            size=size,
            num_layers=config.num_layers,
            part_dim=config.part_dim,
            static_graph=config.static_graph,
            dynamic_graph=config.dynamic_graph,
            max_steps=steps,
            model_space=model_space_of(args),
        )


#: ``TextToMotionTraining`` arguments that choose the model space and the loss (the representation ablation's switches)
MODEL_SPACE_ARGS = ("canonical_windows", "root_encoding", "velocity_loss_weight", "loss_weights", "prediction")


def model_space_of(init_args: Mapping[str, Any]) -> dict[str, Any]:
    """The model-space switches of a ``TextToMotionTraining`` recipe's ``init_args``, defaults filled in."""
    import inspect

    from motioncraft.training.text_to_motion import TextToMotionTraining

    params = inspect.signature(TextToMotionTraining.__init__).parameters
    out = {k: init_args.get(k, params[k].default) for k in MODEL_SPACE_ARGS}
    out["loss_weights"] = dict(out["loss_weights"] or {})
    return out


def _description(path: Path) -> str:
    """The first line of the recipe's leading comment (as ``motioncraft recipes ls`` shows it)."""
    for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
        if line.strip():
            return line.strip().lstrip("#").strip() if line.strip().startswith("#") else ""
    return ""


def available_rows(registry: Registry | None = None) -> dict[str, AblationRow]:
    """The shipped rows (recipes ``ablation/<row>``), by row name; ``registry`` as for :func:`list_recipes`."""
    from motioncraft.recipes import list_recipes

    return {
        info.name[len(ROW_PREFIX) :]: AblationRow.from_recipe(info.name[len(ROW_PREFIX) :], info.path)
        for info in list_recipes(registry)
        if info.name.startswith(ROW_PREFIX)
    }


def resolve_rows(
    rows: str | Sequence[str | Path] | None = None, *, registry: Registry | None = None
) -> list[AblationRow]:
    """Rows from names (``full``, ``static-off``, ...), ``"all"``, recipe files, or a comma-separated string."""
    if rows is None:
        rows = list(DEFAULT_ROWS)
    elif isinstance(rows, str):
        rows = [r.strip() for r in rows.split(",") if r.strip()]
    shipped = available_rows(registry)
    if list(rows) == ["all"]:
        return list(shipped.values())
    out: list[AblationRow] = []
    for row in rows:
        path = Path(row)
        if path.suffix in (".yaml", ".yml") and path.is_file():
            out.append(AblationRow.from_recipe(path.stem, path))
        elif str(row) in shipped:
            out.append(shipped[str(row)])
        else:
            raise ConfigError(
                f"unknown ablation row {str(row)!r}; shipped rows: {', '.join(shipped)} (or a .yaml file)"
            )
    names = [r.name for r in out]
    if len(set(names)) != len(names):
        raise ConfigError(f"ablation rows must have distinct names, got {', '.join(names)}")
    if not out:
        raise ConfigError("no ablation rows given")
    return out


def _model_steps(model_dir: Path) -> int | None:
    config = model_dir / "config.json"
    if not config.is_file():
        return None
    try:
        return int(json.loads(config.read_text(encoding="utf-8"))["training"]["global_step"])
    except (ValueError, KeyError, TypeError):
        return None


def _read_text(path: Path) -> str | None:
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return None


def train_row(
    row: AblationRow,
    *,
    data: str | Path,
    run_dir: str | Path,
    max_steps: int | None = None,
    overrides: Sequence[str] = (),
    overwrite: bool = False,
    log: Log = print,
    registry: Registry | None = None,
) -> tuple[Path, bool]:
    """Train ``row`` into ``run_dir`` (its model bundle lands in ``run_dir/model``); ``(model folder, trained)``.

    A model that already finished ``max_steps`` (default: the recipe's) is kept unless ``overwrite``. The run's
    logs and checkpoints land under ``run_dir`` when the recipe places them under ``${trainer.default_root_dir}``.
    """
    from motioncraft.io.atomic import atomic_write_text
    from motioncraft.training.lightning_cli import execute

    run_dir = Path(run_dir).resolve()
    steps = int(max_steps or row.max_steps)
    model_dir = run_dir / "model"
    try:
        recipe_text = row.recipe.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read the row's recipe: {exc}", path=row.recipe) from None
    copy = run_dir / "recipe.yaml"
    header = f"# Ablation row {row.name!r} from {row.recipe}, trained with trainer.default_root_dir={run_dir}\n"
    # the overrides are part of what was trained: a model trained with others is not reused
    header += f"# overrides: {' '.join(overrides) if overrides else '(none)'}\n"
    text = header + recipe_text
    if not overwrite and _model_steps(model_dir) == steps and _read_text(copy) == text:
        log(f"{row.name}: reusing the model in {model_dir} ({steps} steps)")
        return model_dir, False
    atomic_write_text(copy, text)
    args = [
        f"data.init_args.data_dir={Path(data).resolve()}",
        f"trainer.default_root_dir={run_dir}",
        f"trainer.max_steps={steps}",
        *overrides,
    ]
    log(f"{row.name}: motioncraft fit --recipe {copy} {' '.join(args)}")
    execute("fit", str(copy), args, registry=registry)
    if _model_steps(model_dir) is None:
        raise ConfigError(
            f"training row {row.name!r} wrote no model bundle; its recipe needs the motioncraft.training.ExportModel "
            "callback",
            path=row.recipe,
        )
    return model_dir, True


def run_ablation(
    rows: Sequence[AblationRow],
    *,
    data: str | Path,
    evaluator: str | Path,
    out_dir: str | Path,
    settings: EvalSettings | None = None,
    max_steps: int | None = None,
    overrides: Sequence[str] = (),
    overwrite: bool = False,
    device: str | None = None,
    log: Log = print,
    progress: ProgressFactory | None = None,
    registry: Registry | None = None,
) -> dict[str, Any]:
    """Train and score every row (T2M); returns the ablation results (also written to ``out_dir``).

    ``progress(description)`` (optional) returns a context manager yielding a ``(done, total)`` callback, as
    :func:`motioncraft.cli.eval.progress_bar` does. ``registry`` is the plugin registry every row's ``fit`` and
    model loading use (default: discovered once here).
    """
    if registry is None:
        from motioncraft.plugins.registry import Registry

        registry = Registry.discover()
    from motioncraft.generation.pipeline import MotionCraft

    settings = settings or EvalSettings()
    if settings.task != "t2m":
        raise ConfigError(f"the ablation harness scores text-to-motion rows, not {settings.task}")
    out_dir = Path(out_dir)
    records: list[dict[str, Any]] = []
    first: dict[str, Any] | None = None
    ablation: dict[str, Any] = {}
    for row in rows:
        run_dir = out_dir / row.name
        model_dir, trained = train_row(
            row,
            data=data,
            run_dir=run_dir,
            max_steps=max_steps,
            overrides=overrides,
            overwrite=overwrite,
            log=log,
            registry=registry,
        )
        pipeline = MotionCraft.load(model_dir, device=device, registry=registry)
        results_path = run_dir / "eval" / RESULTS_JSON
        sampler, steps = pipeline.resolve_sampling(settings.sampler, settings.steps)
        row_settings = replace(settings, label=row.name, sampler=sampler, steps=steps)  # as results record them
        results = None if trained or overwrite else _reusable(results_path, row_settings, data, evaluator)
        if results is not None:
            log(f"{row.name}: reusing {results_path}")
        else:
            bar = (
                contextlib.nullcontext()
                if progress is None
                else progress(f"{row.name}: GT + {settings.repeats} repeats")
            )
            with bar as tick:
                results = evaluate(pipeline, data, row_settings, evaluator=evaluator, progress=tick, device=device)
            write_results(results, run_dir / "eval", overwrite=True)
        first = first or results
        records.append(_record(row, pipeline, model_dir, results, results_path))
        ablation = _ablation(first, records)
        write_ablation(ablation, out_dir)
    return ablation


#: protocol fields that results written before them lack, with the value those results ran with
_UNRECORDED: dict[str, Any] = {"cleanup": [], "guidance": None}


def _reusable(path: Path, settings: EvalSettings, data: str | Path, evaluator: str | Path) -> dict[str, Any] | None:
    """Earlier results of a row when they used the same protocol, dataset and evaluator, else None."""
    from motioncraft.evaluation.evaluator import dataset_id, read_evaluator_config

    if not path.is_file():
        return None
    try:
        results = json.loads(path.read_text(encoding="utf-8"))
        protocol, dataset = results["protocol"], results["dataset"]
        checksum = (results.get("evaluator") or {}).get("checksum")
    except (ValueError, KeyError, TypeError):
        return None
    wanted = json.loads(json.dumps({k: v for k, v in asdict(settings).items() if k != "label"}))  # tuples as lists
    same_protocol = all(protocol.get(k, _UNRECORDED.get(k)) == v for k, v in wanted.items())
    same_data = dataset.get("fingerprint") == dataset_id(data).fingerprint and dataset.get("split") == settings.split
    same_evaluator = checksum == read_evaluator_config(evaluator)[1].get("checksum")
    return results if same_protocol and same_data and same_evaluator else None


def _record(
    row: AblationRow, pipeline: Any, model_dir: Path, results: Mapping[str, Any], results_path: Path
) -> dict[str, Any]:
    generated = next(r for r in results["rows"] if r["kind"] == "generated")
    config = pipeline.model.backbone.config  # what was trained, overrides included
    return {
        "name": row.name,
        "recipe": str(row.recipe),
        "description": row.description,
        "size": row.size,
        "num_layers": config.num_layers,
        "part_dim": config.part_dim,
        "static_graph": config.static_graph,
        "dynamic_graph": config.dynamic_graph,
        "model_space": dict(row.model_space),
        #: every parameter, the frozen text tower included (as the paper counts)
        "parameters": int(sum(p.numel() for p in pipeline.model.parameters())),
        "global_step": _model_steps(model_dir),
        "model": str(model_dir),
        "results": str(results_path),
        "metrics": generated["metrics"],
        "counts": generated["counts"],
    }


def _ablation(first: Mapping[str, Any], records: list[dict[str, Any]]) -> dict[str, Any]:
    gt = next((r for r in first["rows"] if r["kind"] == "real"), None)
    return {
        "format": FORMAT,
        "format_version": 1,
        "task": first["task"],
        "title": first["title"],
        "metrics": list(first["metrics"]),
        "dataset": first["dataset"],
        "evaluator": first["evaluator"],
        "protocol": first["protocol"],
        "reference_size": REFERENCE_SIZE,
        "ground_truth": None if gt is None else gt["metrics"],
        "rows": records,
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "versions": library_versions(),
    }
