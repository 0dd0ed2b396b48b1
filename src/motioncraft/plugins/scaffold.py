"""``motioncraft plugins new NAME``: write a ready-to-install modality plugin package.

The package ``motioncraft-NAME/`` (import name ``motioncraft_NAME``; ``_`` in NAME becomes ``-`` in the
distribution and folder names) holds a ``pyproject.toml`` declaring the ``motioncraft.modalities`` entry point,
a working example modality (a generic per-frame signal read from ``.npy``/``.csv`` or an array, a small Conv1d
encoder, a ``FixedWindows`` adapter, a stage-2 recipe) and a test file running :mod:`motioncraft.testing`.
It installs with ``pip install -e motioncraft-NAME`` and works without any change to the core.

The files come from the templates in ``motioncraft/plugins/templates`` (:class:`string.Template`
placeholders). The package is written into a temporary sibling folder and renamed into place, so an
interrupted run leaves no half-written package.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
import textwrap
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path
from string import Template
from types import MappingProxyType

from motioncraft.errors import ConfigError, OutputExistsError
from motioncraft.io.atomic import replace_dir
from motioncraft.plugins.registry import KNOWN_MODALITIES
from motioncraft.plugins.spec import PLUGIN_API_VERSION, ModalitySpec

#: output path (``{package}`` and ``{name}`` are filled in) -> template file under ``templates/``
FILES: MappingProxyType[str, str] = MappingProxyType(
    {
        "pyproject.toml": "pyproject.toml.tmpl",
        "README.md": "README.md.tmpl",
        "src/{package}/__init__.py": "package/__init__.py.tmpl",
        "src/{package}/spec.py": "package/spec.py.tmpl",
        "src/{package}/features.py": "package/features.py.tmpl",
        "src/{package}/encoder.py": "package/encoder.py.tmpl",
        "src/{package}/dataset.py": "package/dataset.py.tmpl",
        "src/{package}/beats.py": "package/beats.py.tmpl",
        "src/{package}/metrics.py": "package/metrics.py.tmpl",
        "src/{package}/recipes/README.md": "package/recipes/README.md.tmpl",
        "src/{package}/recipes/{name}-synth.yaml": "package/recipes/synth.yaml.tmpl",
        "tests/test_conformance.py": "tests/test_conformance.py.tmpl",
    }
)
#: names a new plugin may not take: the core's own modalities and the guidance name of the text
RESERVED: MappingProxyType[str, str] = MappingProxyType(
    {
        **{name: f"is provided by {dist}" for name, dist in KNOWN_MODALITIES.items()},
        "text": "is the text condition's name",
    }
)
DEFAULT_FEATURE_DIM = 4
DEFAULT_FEATURE_RATE = 30.0
#: the lowest core version the generated package asks for
CORE_REQUIREMENT = "0.1"


@dataclass(frozen=True)
class PluginLayout:
    """The names of a scaffolded plugin."""

    name: str
    feature_dim: int
    feature_rate: float
    description: str

    @property
    def distribution(self) -> str:
        return f"motioncraft-{self.name.replace('_', '-')}"

    @property
    def package(self) -> str:
        return f"motioncraft_{self.name}"

    @property
    def camel(self) -> str:
        return "".join(part.capitalize() for part in self.name.split("_") if part)

    def substitutions(self) -> dict[str, str]:
        return {
            "name": self.name,
            "package": self.package,
            "distribution": self.distribution,
            "camel": self.camel,
            "feature_dim": str(self.feature_dim),
            "feature_rate": repr(float(self.feature_rate)),
            "api_version": str(PLUGIN_API_VERSION),
            "core_version": CORE_REQUIREMENT,
            "description": self.description,
            "description_doc": _docstring_text(self.description),
            "description_py": _python_string(self.description),
            "description_toml": json.dumps(self.description),  # a JSON string is a valid TOML basic string
        }


def _python_string(text: str) -> str:
    """A double-quoted Python literal of ``text``; long ones as implicitly joined lines (spec.py's layout)."""
    pieces = textwrap.wrap(text, 90, drop_whitespace=False) if len(text) > 90 else [text]
    if len(pieces) == 1:
        return json.dumps(text)  # a JSON string is a valid Python string literal
    return "(\n" + "".join(f"        {json.dumps(piece)}\n" for piece in pieces) + "    )"


def _docstring_text(text: str) -> str:
    sentence = text if text.endswith(".") else f"{text}."
    return textwrap.fill(sentence.replace("\\", "\\\\").replace('"""', '\\"\\"\\"'), 100)


def plugin_layout(
    name: str,
    *,
    feature_dim: int = DEFAULT_FEATURE_DIM,
    feature_rate: float = DEFAULT_FEATURE_RATE,
    description: str | None = None,
) -> PluginLayout:
    """Validate the new modality's name and feature format (the spec's own rules); :class:`ConfigError` if bad."""
    if not isinstance(name, str):
        raise ConfigError(f"the modality name must be a string, got {type(name).__name__}")
    if name in RESERVED:
        raise ConfigError(f"modality name {name!r} {RESERVED[name]}; choose another name")
    text = (
        f"{name} control signal ({feature_dim} channels at {feature_rate:g} Hz)" if description is None else description
    )
    if not isinstance(text, str) or not text.strip() or "\n" in text or "\r" in text:
        raise ConfigError(f"the description must be one non-empty line, got {description!r}")
    probe = ModalitySpec(
        name=name,
        api_version=PLUGIN_API_VERSION,
        version="0.1.0",
        description=text,
        feature_dim=feature_dim,
        feature_rate=float(feature_rate) if isinstance(feature_rate, int | float) else feature_rate,
        extractor_ref="probe.features:extract_features",
        encoder_ref="probe.encoder:Encoder",
    )
    problems = probe.problems()
    if isinstance(feature_dim, bool):
        problems.append(f"feature_dim must be a positive integer, got {feature_dim!r}")
    if isinstance(feature_rate, bool) or (isinstance(feature_rate, int | float) and not math.isfinite(feature_rate)):
        problems.append(f"feature_rate must be a finite positive number, got {feature_rate!r}")
    if problems:
        raise ConfigError("cannot create the plugin: " + "; ".join(problems))
    return PluginLayout(name, int(feature_dim), float(feature_rate), text.strip())


def render(layout: PluginLayout) -> dict[str, str]:
    """The package's files as ``{relative path: text}``."""
    root = files("motioncraft.plugins").joinpath("templates")
    values = layout.substitutions()
    out = {}
    for target, source in FILES.items():
        template = Template(root.joinpath(source).read_text(encoding="utf-8"))
        out[target.format(package=layout.package, name=layout.name)] = template.substitute(values)
    return out


def create_plugin(
    name: str,
    parent: str | Path,
    *,
    feature_dim: int = DEFAULT_FEATURE_DIM,
    feature_rate: float = DEFAULT_FEATURE_RATE,
    description: str | None = None,
    overwrite: bool = False,
) -> Path:
    """Write the package ``motioncraft-NAME/`` inside ``parent`` and return its folder.

    An existing folder is refused unless ``overwrite``, and even then only when it is a package of the same
    distribution (its ``pyproject.toml`` names it) or empty: the new package replaces it only once complete.
    """
    layout = plugin_layout(name, feature_dim=feature_dim, feature_rate=feature_rate, description=description)
    parent = Path(parent)
    target = parent / layout.distribution
    _check_target(target, layout, overwrite)
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{layout.distribution}.", suffix=".partial", dir=parent))
    try:
        for rel, text in render(layout).items():
            path = tmp / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text, encoding="utf-8")
        os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp makes 0700 folders
        _move_into_place(tmp, target, layout, overwrite)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return target


def _check_target(target: Path, layout: PluginLayout, overwrite: bool) -> None:
    if not target.exists() and not target.is_symlink():
        return
    if not overwrite:
        raise OutputExistsError("already exists (pass --overwrite to replace it)", path=target)
    if not target.is_dir() or target.is_symlink() or not (_is_same_plugin(target, layout) or not any(target.iterdir())):
        raise OutputExistsError(
            f"exists and is not a {layout.distribution} package; refusing to replace it", path=target
        )


def _is_same_plugin(folder: Path, layout: PluginLayout) -> bool:
    import tomllib

    try:
        project = tomllib.loads((folder / "pyproject.toml").read_text(encoding="utf-8")).get("project", {})
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return False
    return isinstance(project, dict) and project.get("name") == layout.distribution


def _move_into_place(tmp: Path, target: Path, layout: PluginLayout, overwrite: bool) -> None:
    if target.exists():
        _check_target(target, layout, overwrite)  # it may have appeared while we were writing
    replace_dir(tmp, target)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
