"""Recipes: named YAML configuration files shipped with the core and with modality plugins.

Core recipes live in the repository's top-level ``recipes/`` folder, shipped inside the wheel as
``motioncraft/_recipes``; an editable install reads ``<repo>/recipes`` (located from this file, never
from the working directory). A plugin ships its recipes in the folder its spec names
(:meth:`ModalitySpec.recipe_dir`). A recipe's name is its path relative to its root without ``.yaml``
(``t2m/tiny-synth``, ``eval/synth``, ``s2g``); two roots defining the same name is an error.

A recipe may declare ``modalities: [speech, ...]`` at top level; :func:`load_recipe` checks that
those plugins are installed and raises :class:`PluginError` naming the package to install.
YAML is read once, with safe loading (OmegaConf's loader), so a recipe can never execute code; its
``${...}`` interpolations are resolved by the command that runs it, after the overrides are merged.
"""

from __future__ import annotations

import contextlib
import difflib
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

from motioncraft.errors import ConfigError, PluginError

if TYPE_CHECKING:  # pragma: no cover
    from motioncraft.plugins.registry import Registry

SUFFIX = ".yaml"
CORE_SOURCE = "core"
_YAML_SUFFIXES = (".yaml", ".yml")


@dataclass(frozen=True)
class RecipeInfo:
    """A recipe found under one of the recipe roots."""

    name: str
    path: Path
    #: ``"core"`` or the plugin distribution that ships it
    source: str
    #: the first line of the file's leading comment block ("" when it has none)
    description: str


def core_recipe_root() -> Path | None:
    """The folder of the core recipes: ``motioncraft/_recipes`` in a wheel, ``<repo>/recipes`` in a checkout."""
    shipped = Path(str(files("motioncraft").joinpath("_recipes")))
    if shipped.is_dir():
        return shipped
    package_dir = Path(__file__).resolve().parent
    repo = package_dir.parents[1]  # <repo>/src/motioncraft -> <repo>
    if package_dir.parent.name == "src" and (repo / "pyproject.toml").is_file() and (repo / "recipes").is_dir():
        return repo / "recipes"
    return None


def recipe_roots(registry: Registry | None = None, *, core_root: Path | None = None) -> list[tuple[str, Path]]:
    """``(source, folder)`` for the core recipes and for every usable plugin that ships recipes."""
    if registry is None:
        from motioncraft.plugins.registry import Registry

        registry = Registry.discover()
    roots: list[tuple[str, Path]] = []
    core = core_recipe_root() if core_root is None else Path(core_root)
    if core is not None and core.is_dir():
        roots.append((CORE_SOURCE, core))
    for record in registry.records:
        if not record.ok or record.spec is None:
            continue
        try:
            folder = record.spec.recipe_dir()
        except Exception:  # a plugin whose recipe folder cannot be located; `plugins doctor` reports it
            continue
        if folder is not None and folder.is_dir():
            roots.append((record.distribution or f"plugin {record.name}", folder))
    return roots


def list_recipes(registry: Registry | None = None, *, core_root: Path | None = None) -> list[RecipeInfo]:
    """Every recipe of the core and of the installed plugins, sorted by name.

    Raises :class:`ConfigError` naming both sources when two roots define the same recipe name.
    """
    found: dict[str, RecipeInfo] = {}
    for source, root in recipe_roots(registry, core_root=core_root):
        for path in sorted(root.rglob(f"*{SUFFIX}")):
            rel = path.relative_to(root)
            if any(part.startswith((".", "_")) for part in rel.parts) or not path.is_file():
                continue  # hidden files (atomic-write temporaries), private folders
            name = rel.with_suffix("").as_posix()
            if name in found:
                other = found[name]
                raise ConfigError(
                    f"recipe {name!r} is defined twice: by {other.source} ({other.path}) and by {source} ({path})"
                )
            found[name] = RecipeInfo(name, path, source, _description(path))
    return [found[name] for name in sorted(found)]


def find_recipe(name_or_path: str | Path, registry: Registry | None = None, *, core_root: Path | None = None) -> Path:
    """The file of a recipe given by name (``t2m/tiny-synth``) or as a path to an existing ``.yaml`` file."""
    text = str(name_or_path)
    candidate = Path(text).expanduser()
    if candidate.is_file():
        if candidate.suffix.lower() not in _YAML_SUFFIXES:
            raise ConfigError("is not a recipe: recipe files end in .yaml", path=candidate)
        return candidate.resolve()
    name = text.replace("\\", "/").removesuffix(SUFFIX).strip("/")
    recipes = {info.name: info for info in list_recipes(registry, core_root=core_root)}
    if name in recipes:  # a folder of the same name in the working directory (a run's root) does not shadow it
        return recipes[name].path
    if candidate.is_dir():
        raise ConfigError("is a folder, not a recipe file", path=candidate)
    hint = _did_you_mean(name, list(recipes))
    if candidate.suffix.lower() in _YAML_SUFFIXES:
        raise ConfigError(f"no such recipe file, and no recipe is named {name!r}{hint}", path=candidate)
    raise ConfigError(f"unknown recipe {name!r}{hint} (run 'motioncraft recipes ls' to list them)")


def load_recipe(
    name_or_path: str | Path, registry: Registry | None = None, *, core_root: Path | None = None
) -> dict[str, Any]:
    """The recipe as a plain dict (interpolations left unresolved), after checking its ``modalities``."""
    path = find_recipe(name_or_path, registry, core_root=core_root)
    data = read_yaml_mapping(path)
    modalities = data.get("modalities", [])
    if isinstance(modalities, str):
        modalities = [modalities]
    if not isinstance(modalities, list) or not all(isinstance(m, str) for m in modalities):
        raise ConfigError(f"'modalities' must be a list of modality names, got {modalities!r}", path=path)
    if modalities:
        if registry is None:
            from motioncraft.plugins.registry import Registry

            registry = Registry.discover()
        for modality in modalities:
            try:
                registry.get(modality)
            except PluginError as exc:
                raise PluginError(f"recipe needs {exc.reason}", path=path) from exc
    return data


def read_yaml_mapping(path: Path) -> dict[str, Any]:
    """Safely parse a YAML file whose top level must be a mapping; :class:`ConfigError` otherwise.

    This is the one parse of a recipe: ``${...}`` interpolations stay strings here and are resolved by
    ``motioncraft fit`` after the overrides are merged (:mod:`motioncraft.training.lightning_cli`).
    """
    import yaml

    try:  # OmegaConf's YAML loader has no public name; it moved to omegaconf._yaml in 2.4
        from omegaconf._yaml import get_yaml_loader
    except ImportError:  # pragma: no cover - omegaconf 2.3
        from omegaconf._utils import get_yaml_loader  # type: ignore[attr-defined,no-redef]  # 2.3's location

    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError("is not UTF-8 text", path=path) from exc
    except OSError as exc:
        raise ConfigError(f"cannot read recipe: {exc.strerror or exc}", path=path) from exc
    try:
        # OmegaConf's loader: PyYAML's safe loader (no tags that run code) that also refuses duplicate keys
        # and caps alias expansion
        data = yaml.load(text, Loader=get_yaml_loader())
    except yaml.YAMLError as exc:
        raise ConfigError(f"invalid YAML: {_yaml_reason(exc)}", path=path) from exc
    except RecursionError:  # PyYAML's composer recurses once per nesting level
        raise ConfigError("is nested too deeply to be a recipe", path=path) from None
    if data is None:
        raise ConfigError("is empty: a recipe must be a YAML mapping of settings", path=path)
    if not isinstance(data, dict):
        kind = "list" if isinstance(data, list) else "single value"
        raise ConfigError(f"a recipe must be a YAML mapping of settings, got a {kind}", path=path)
    return cast(dict[str, Any], data)


def _yaml_reason(exc: Exception) -> str:
    import yaml

    if isinstance(exc, yaml.MarkedYAMLError):
        mark = exc.problem_mark or exc.context_mark
        what = " ".join(part for part in (exc.context, exc.problem) if part)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        return f"{where}{what}"
    return " ".join(str(exc).split())


def _description(path: Path) -> str:
    with contextlib.suppress(OSError), path.open(encoding="utf-8", errors="replace") as fh:
        for line in fh:
            stripped = line.strip()
            if stripped:
                return stripped.lstrip("#").strip() if stripped.startswith("#") else ""
    return ""


def _did_you_mean(name: str, names: list[str]) -> str:
    same_leaf = [n for n in names if n.rsplit("/", 1)[-1] == name]
    close = list(dict.fromkeys(same_leaf + difflib.get_close_matches(name, names, n=3, cutoff=0.5)))[:3]
    return f"; did you mean {', '.join(repr(n) for n in close)}?" if close else ""
