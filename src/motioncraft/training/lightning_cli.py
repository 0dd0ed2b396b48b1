"""``motioncraft fit|validate|test --recipe NAME [key=value ...]`` on top of LightningCLI.

The recipe is resolved by name (core or plugin recipes) or path and parsed once
(:func:`~motioncraft.recipes.load_recipe`); its ``modalities`` are checked, and every ``class_path`` in it and in
the overrides is checked against an allow-list of packages before anything is imported. The parsed recipe is then
the starting point of LightningCLI's parser, which runs in jsonargparse's ``omegaconf+`` mode: the overrides,
torchtune-style ``key=value`` or LightningCLI-style ``--key value``, are merged first and the ``${...}``
interpolations resolved afterwards, so ``trainer.default_root_dir=/x`` moves every ``${trainer.default_root_dir}/...``
path, and an unknown key or a wrong type is a one-line error naming the key. A recipe's ``RichProgressBar`` becomes
:class:`~motioncraft.training.progress.StepProgressBar` (``step 120/400`` instead of ``Epoch 3/-2``), and
Lightning's own deprecation warnings and tips are not shown (:func:`~motioncraft.training.progress.quiet_lightning`).
"""

from __future__ import annotations

import contextlib
import inspect
import re
import warnings
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

from motioncraft.errors import ConfigError

if TYPE_CHECKING:  # pragma: no cover
    from motioncraft.plugins.registry import Registry

#: top-level packages a recipe may instantiate classes from without --allow-any-class
ALLOWED_PACKAGES = ("motioncraft", "lightning", "pytorch_lightning", "torch", "torchmetrics")
#: recipe keys MotionCraft reads itself; they are not LightningCLI arguments
RECIPE_ONLY_KEYS = ("modalities", "description")
SUBCOMMANDS = ("fit", "validate", "test")
#: ``--ckpt_path`` values Lightning resolves itself (anything else names a checkpoint file)
LIGHTNING_CKPT_NAMES = ("last", "best", "hpc")

_OVERRIDE = re.compile(r"^(?P<key>[A-Za-z_][\w.\-]*)=(?P<value>.*)$", re.S)


def allowed_packages(registry: Registry | None = None) -> tuple[str, ...]:
    """The core allow-list plus the top-level modules of every working plugin of ``registry`` (default: installed)."""
    if registry is None:
        from motioncraft.plugins.registry import Registry

        registry = Registry.discover()
    plugin_modules = []
    for record in registry.records:
        if record.ok and record.spec is not None:
            plugin_modules.append(record.spec.encoder_ref.split(".", 1)[0].split(":", 1)[0])
    return ALLOWED_PACKAGES + tuple(dict.fromkeys(plugin_modules))


def class_paths(node: Any, where: str = "") -> Iterator[tuple[str, str]]:
    """``(dotted key, class path)`` for every ``class_path`` in a nested recipe."""
    if isinstance(node, dict):
        for key, value in node.items():
            here = f"{where}.{key}" if where else str(key)
            if key == "class_path" and isinstance(value, str):
                yield where or "<top>", value
            else:
                yield from class_paths(value, here)
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from class_paths(value, f"{where}[{i}]")


def check_class_paths(recipe: dict[str, Any], allowed: tuple[str, ...], *, source: str) -> None:
    for key, path in class_paths(recipe):
        if path.split(".", 1)[0] not in allowed:
            raise ConfigError(
                f"{key}: class_path {path!r} is outside the allowed packages ({', '.join(allowed)}); "
                "pass --allow-any-class if you trust this recipe",
                path=source,
            )


def translate_overrides(tokens: list[str]) -> list[str]:
    """``key=value`` → ``--key=value``; ``--key value`` and ``--key=value`` pass through."""
    out = []
    for token in tokens:
        match = _OVERRIDE.match(token)
        out.append(f"--{match['key']}={match['value']}" if match and not token.startswith("-") else token)
    return out


def condense_parser_error(message: str) -> str:
    """jsonargparse's multi-line union errors → the lines that name the key and the problem."""
    keep = []
    for line in str(message).splitlines():
        s = line.strip()
        if not s or s.startswith(("Subtypes:", "Errors:", "Given value", "- Expected a <class 'NoneType'>")):
            continue
        if s.startswith("Does not validate against any of the Union subtypes"):
            continue
        keep.append(s.lstrip("- "))
    return " | ".join(keep) or str(message)


def prepare_recipe(
    name_or_path: str, *, allow_any_class: bool = False, registry: Registry | None = None
) -> tuple[str, dict[str, Any]]:
    """Resolve, load (one parse) and check a recipe; its path and the dict LightningCLI starts from.

    ``registry`` (default: the installed plugins, discovered now) provides the plugin recipes, the
    ``modalities`` check and the plugins' packages on the allow-list.
    """
    from motioncraft.recipes import find_recipe, load_recipe

    if registry is None:
        from motioncraft.plugins.registry import Registry

        registry = Registry.discover()
    path = find_recipe(name_or_path, registry)
    recipe = load_recipe(path, registry)
    for key in RECIPE_ONLY_KEYS:
        recipe.pop(key, None)
    _count_steps(recipe)
    if not allow_any_class:
        check_class_paths(recipe, allowed_packages(registry), source=str(path))
    return str(path), recipe


#: Lightning's rich progress bar counts epochs ("Epoch 3/-2" in a step-bounded run): recipes get ours
_PROGRESS_BARS = {"lightning.pytorch.callbacks.RichProgressBar": "motioncraft.training.progress.StepProgressBar"}


def _count_steps(recipe: dict[str, Any]) -> None:
    """Swap Lightning's ``RichProgressBar`` in ``trainer.callbacks`` for :class:`StepProgressBar` (same arguments)."""
    callbacks = (recipe.get("trainer") or {}).get("callbacks")
    for callback in callbacks if isinstance(callbacks, list) else []:
        if isinstance(callback, dict) and callback.get("class_path") in _PROGRESS_BARS:
            callback["class_path"] = _PROGRESS_BARS[callback["class_path"]]


def execute(
    subcommand: str,
    recipe_name: str,
    overrides: list[str],
    *,
    allow_any_class: bool = False,
    ckpt_path: str | None = None,
    print_config: bool = False,
    registry: Registry | None = None,
) -> int:
    """Run the trainer's ``subcommand`` (``fit``/``validate``/``test``) on a recipe with ``overrides`` merged on top.

    ``recipe_name``: a recipe name or a .yaml path; ``overrides``: ``key=value`` or ``--key value`` tokens;
    ``registry``: the command's plugin registry (default: discovered once here). The command-line front end is
    :mod:`motioncraft.cli.train`.
    """
    if registry is None:
        from motioncraft.plugins.registry import Registry

        registry = Registry.discover()
    path, recipe = prepare_recipe(recipe_name, allow_any_class=allow_any_class, registry=registry)
    overrides = translate_overrides(list(overrides))
    if not allow_any_class:
        allowed = allowed_packages(registry)
        for token in overrides:
            if "class_path" in token:
                value = token.split("=", 1)[1] if "=" in token else ""
                if value and value.split(".", 1)[0] not in allowed:
                    raise ConfigError(f"override {token!r} names a class outside the allowed packages")
    if print_config:
        overrides.append("--print_config")
    if ckpt_path is not None and ckpt_path not in LIGHTNING_CKPT_NAMES and not ckpt_path.startswith("registry"):
        from motioncraft.checkpoints import load_lightning_checkpoint

        # a missing, corrupt or pickle-carrying file is a one-line error here, not a crash inside Lightning
        load_lightning_checkpoint(ckpt_path, mmap=True)
    _make_cli(recipe, overrides, source=path, subcommand=subcommand, ckpt_path=ckpt_path, registry=registry)
    return 0


def validate_recipe(name_or_path: str, overrides: list[str] | None = None, *, registry: Registry | None = None) -> Any:
    """Parse a recipe and instantiate its model, data module and trainer without running anything.

    Returns the LightningCLI object; raises :class:`ConfigError` naming the offending key.
    """
    path, recipe = prepare_recipe(name_or_path, registry=registry)
    return _make_cli(recipe, translate_overrides(overrides or []), source=path, registry=registry)


def _make_cli(
    recipe: dict[str, Any],
    overrides: list[str],
    *,
    source: str,
    subcommand: str | None = None,
    ckpt_path: str | None = None,
    registry: Registry | None = None,
) -> Any:
    """LightningCLI on the parsed ``recipe`` with ``overrides`` merged on top; runs ``subcommand`` when given.

    LightningCLI is built without subcommands (``run=False``) and the trainer's method is called here: in a
    subcommand parser ``${trainer.default_root_dir}`` would have to be spelled ``${fit.trainer.default_root_dir}``.
    :class:`~motioncraft.training.ControlTraining` and :class:`~motioncraft.data.datamodule.MotionDataModule` get
    ``registry`` (the command's one discovery) through their hidden ``_registry`` argument, which recipes cannot set.
    """
    from jsonargparse import ArgumentError
    from lightning.pytorch import LightningDataModule, LightningModule
    from lightning.pytorch.cli import LightningCLI
    from omegaconf.errors import OmegaConfBaseException

    from motioncraft.training.progress import quiet_lightning

    class RecipeCLI(LightningCLI):
        def parse_arguments(self, parser: Any, args: Any) -> None:
            # The recipe, parsed once already, becomes the namespace the overrides are parsed onto. It is taken in
            # plain mode, its ${...} left as they are (so they may stand in string values, such as paths, only); the
            # omegaconf+ parse of the overrides then resolves them over the merged configuration.
            parser.parser_mode = "yaml"
            recipe_config = parser.parse_object(recipe)
            parser.parser_mode = "omegaconf+"
            self.config = parser.parse_args(args, namespace=recipe_config)

        def before_instantiate_classes(self) -> None:
            trainer = self.config["trainer"]
            if trainer.get("enable_progress_bar") is False and trainer.get("callbacks"):
                # a recipe's progress bar next to enable_progress_bar=false is not a contradiction: drop the bar
                trainer["callbacks"] = [
                    c for c in trainer["callbacks"] if "ProgressBar" not in str(c.get("class_path"))
                ]
            if registry is None:
                return
            from motioncraft.data.datamodule import MotionDataModule
            from motioncraft.training.control import ControlTraining

            def with_registry(class_type: type, *args: Any, **kwargs: Any) -> Any:
                # a subclass whose own __init__ does not take _registry discovers the plugins itself
                if "_registry" in inspect.signature(class_type).parameters:
                    kwargs["_registry"] = registry
                return class_type(*args, **kwargs)

            with warnings.catch_warnings():  # jsonargparse 4.49+ flags add_instantiator, which Lightning uses too
                warnings.simplefilter("ignore", DeprecationWarning)
                for needs_plugins in (ControlTraining, MotionDataModule):
                    self.parser.add_instantiator(with_registry, needs_plugins, subclasses=True, prepend=True)

    with _argv_for_lightning(), quiet_lightning():
        try:
            cli = RecipeCLI(
                LightningModule,
                LightningDataModule,
                subclass_mode_model=True,
                subclass_mode_data=True,
                args=overrides,
                run=False,
                parser_kwargs={"exit_on_error": False},
                save_config_kwargs={"overwrite": True},
                auto_configure_optimizers=False,
            )
            if subcommand is not None:
                getattr(cli.trainer, subcommand)(cli.model, datamodule=cli.datamodule, ckpt_path=ckpt_path)
        except ArgumentError as exc:
            raise ConfigError(condense_parser_error(str(exc)), path=source) from None
        except OmegaConfBaseException as exc:  # an interpolation naming a key the configuration does not have
            raise ConfigError(f"cannot resolve an interpolation: {' '.join(str(exc).split())}", path=source) from None
        except ValueError as exc:
            # jsonargparse wraps a constructor's ConfigError (bad value in the recipe) into a ValueError
            if "Does not validate against any of the Union subtypes" not in str(exc) and "class_path" not in str(exc):
                raise
            raise ConfigError(condense_parser_error(str(exc)), path=source) from None
    return cli


@contextlib.contextmanager
def _argv_for_lightning() -> Iterator[None]:
    # LightningCLI warns when both `args` and sys.argv carry arguments; ours are all in `args`. sys.argv itself
    # must stay intact: Lightning's DDP launcher re-runs it to start the other ranks.
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*args parameter is intended to run from within Python.*")
        yield
