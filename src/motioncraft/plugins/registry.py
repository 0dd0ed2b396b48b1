"""Discovery of modality plugins through the ``motioncraft.modalities`` entry-point group.

Each entry point (its name is the modality name) loads to a :class:`ModalitySpec` or to a zero-argument
callable returning one. Discovery never raises for a bad plugin: import failures, wrong objects,
invalid specs, API-version mismatches and duplicate names become :class:`PluginRecord` objects with a
status and a reason, so ``motioncraft plugins list`` keeps working when one plugin is broken. Pass
``strict=True`` to turn any of them into a :class:`~motioncraft.errors.PluginError`.

Only the spec modules are imported (plain data, no torch); :func:`diagnose` is the one function here
that imports a plugin's heavy modules.

Discovery reads the environment and the installed distributions at call time and keeps nothing in
module globals; hold a :class:`Registry` to avoid rescanning.
"""

from __future__ import annotations

import inspect
import os
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, replace
from enum import StrEnum
from importlib import metadata
from pathlib import Path
from types import MappingProxyType
from typing import Any, Protocol

from motioncraft.errors import PluginError
from motioncraft.plugins.spec import SUPPORTED_API_VERSIONS, ModalitySpec, resolve_ref

ENTRY_POINT_GROUP = "motioncraft.modalities"
#: set to 1 (or true/yes/on) to skip entry-point discovery entirely
DISABLE_ENV = "MOTIONCRAFT_DISABLE_PLUGIN_AUTOLOAD"
#: the distribution that provides each core modality; it wins a duplicate-name contest
KNOWN_MODALITIES: Mapping[str, str] = MappingProxyType(
    {"speech": "motioncraft-speech", "music": "motioncraft-music", "trajectory": "motioncraft-trajectory"}
)

_TRUE = frozenset({"1", "true", "yes", "on"})


class PluginStatus(StrEnum):
    OK = "ok"
    #: the entry point could not be imported or its factory raised
    BROKEN = "broken"
    #: the spec declares another plugin API version
    INCOMPATIBLE = "incompatible"
    #: another distribution already provides this modality name
    DUPLICATE = "duplicate"
    #: the entry point resolved to something that is not a valid ModalitySpec
    INVALID = "invalid"


class EntryPointLike(Protocol):
    """What discovery needs from an entry point (``importlib.metadata.EntryPoint`` satisfies it)."""

    name: str
    value: str

    def load(self) -> Any: ...


@dataclass(frozen=True)
class PluginRecord:
    """One discovered entry point and what became of it."""

    name: str
    distribution: str | None
    version: str | None
    value: str
    status: PluginStatus
    spec: ModalitySpec | None = None
    error: str | None = None

    @property
    def ok(self) -> bool:
        return self.status is PluginStatus.OK

    @property
    def api_version(self) -> int | None:
        return None if self.spec is None else self.spec.api_version

    @property
    def provider(self) -> str:
        """Who provides it, for messages: ``"dist 1.0"`` or the entry-point value."""
        if self.distribution is None:
            return self.value
        return f"{self.distribution} {self.version}" if self.version else self.distribution

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready summary (the spec itself is reduced to its API version and description)."""
        return {
            "name": self.name,
            "distribution": self.distribution,
            "version": self.version,
            "entry_point": self.value,
            "api_version": self.api_version,
            "status": str(self.status),
            "error": self.error,
            "description": None if self.spec is None else self.spec.description,
        }


@dataclass(frozen=True)
class Check:
    """One line of ``plugins doctor``: what was checked, whether it passed, and why."""

    label: str
    ok: bool
    detail: str


def autoload_disabled(env: Mapping[str, str] | None = None) -> bool:
    """Whether ``MOTIONCRAFT_DISABLE_PLUGIN_AUTOLOAD`` is set to a true value in ``env`` (default: os.environ)."""
    env = os.environ if env is None else env
    return env.get(DISABLE_ENV, "").strip().lower() in _TRUE


def install_hint(name: str) -> str:
    """What to tell a user who asked for modality ``name`` that no installed plugin provides."""
    package = KNOWN_MODALITIES.get(name)
    if package is not None:
        return f"modality {name!r} is not installed; pip install {package}"
    return f"no installed plugin provides modality {name!r}"


@dataclass(frozen=True)
class Registry:
    """An immutable snapshot of the discovered (or explicitly given) modality plugins."""

    records: tuple[PluginRecord, ...] = ()
    #: True when discovery was skipped because of ``MOTIONCRAFT_DISABLE_PLUGIN_AUTOLOAD``
    discovery_disabled: bool = False

    @classmethod
    def discover(
        cls,
        *,
        strict: bool = False,
        env: Mapping[str, str] | None = None,
        entry_points: Callable[[], Iterable[EntryPointLike]] | None = None,
    ) -> Registry:
        """Load every ``motioncraft.modalities`` entry point.

        ``env`` defaults to ``os.environ`` (read now); ``entry_points`` replaces the
        ``importlib.metadata`` lookup (tests, embedding). With ``strict`` any record that is not ``ok``
        raises :class:`PluginError` listing all of them.
        """
        if autoload_disabled(env):
            return cls(records=(), discovery_disabled=True)
        source = entry_points or (lambda: metadata.entry_points(group=ENTRY_POINT_GROUP))
        registry = cls(records=_mark_duplicates([_load(ep) for ep in source()]))
        if strict:
            registry.raise_for_problems()
        return registry

    @classmethod
    def from_specs(cls, specs: Iterable[ModalitySpec], *, strict: bool = False) -> Registry:
        """A registry of explicitly given specs, validated like discovered ones (no discovery)."""
        records = [_record(spec, name=getattr(spec, "name", "?"), value="<registered>") for spec in specs]
        registry = cls(records=_mark_duplicates(records))
        if strict:
            registry.raise_for_problems()
        return registry

    def problems(self) -> list[PluginRecord]:
        """Records whose status is not ``ok``."""
        return [r for r in self.records if not r.ok]

    def raise_for_problems(self) -> None:
        """Raise one :class:`PluginError` listing every record that is not ``ok``."""
        bad = self.problems()
        if bad:
            listed = "; ".join(f"{r.name} from {r.provider} is {r.status}: {r.error}" for r in bad)
            raise PluginError(f"{len(bad)} modality plugin(s) failed to load: {listed}")

    def specs(self) -> dict[str, ModalitySpec]:
        """Usable modalities by name."""
        return {r.name: r.spec for r in self.records if r.ok and r.spec is not None}

    def names(self) -> list[str]:
        return sorted(self.specs())

    def get(self, name: str) -> ModalitySpec:
        """The spec of modality ``name``; :class:`PluginError` saying what to install or fix otherwise."""
        spec = self.specs().get(name)
        if spec is not None:
            return spec
        failed = [r for r in self.records if r.name == name]
        if failed:
            r = failed[0]
            raise PluginError(
                f"modality {name!r} from {r.provider} is {r.status}: {r.error} (run 'motioncraft plugins doctor')"
            )
        if self.discovery_disabled:
            raise PluginError(f"modality {name!r} is not available: plugin autoload is disabled by {DISABLE_ENV}")
        installed = ", ".join(self.names()) or "none"
        raise PluginError(f"{install_hint(name)} (installed modalities: {installed})")


def list_plugins(*, strict: bool = False, env: Mapping[str, str] | None = None) -> list[PluginRecord]:
    """Every discovered modality plugin, including broken ones (see :meth:`Registry.discover`)."""
    return list(Registry.discover(strict=strict, env=env).records)


def get_modality(name: str, *, env: Mapping[str, str] | None = None) -> ModalitySpec:
    """The installed spec of modality ``name`` (``"speech"``, ``"music"``, ...) or a :class:`PluginError`."""
    return Registry.discover(env=env).get(name)


def diagnose(record: PluginRecord) -> list[Check]:
    """Check one plugin deeply: entry point, then import every ref of its spec and look for its recipes.

    Unlike discovery this imports the plugin's heavy modules (extractor, encoder, dataset adapter, beat reader,
    metrics).
    """
    if record.spec is None:
        return [Check("entry point", False, f"{record.value}: {record.error}")]
    spec = record.spec
    head = f"{record.value} -> ModalitySpec {spec.name!r} (API {spec.api_version})"
    checks = [Check("entry point", record.ok, head if record.ok else f"{head}: {record.error}")]
    checks.append(_check_ref("extractor", spec.extractor_ref, callable, "is not callable"))
    checks.append(_check_ref("encoder", spec.encoder_ref, inspect.isclass, "is not a class"))
    if spec.dataset_ref is not None:
        checks.append(_check_ref("dataset", spec.dataset_ref, callable, "is not callable"))
    if spec.beats_ref is not None:
        checks.append(_check_ref("beat reader", spec.beats_ref, callable, "is not callable"))
    for ref in spec.metric_refs:
        checks.append(_check_ref("metric", ref, _is_metric_class, "is not a torchmetrics.Metric class"))
    if spec.recipes is not None:
        checks.append(_check_recipes(spec))
    return checks


# -- internals ------------------------------------------------------------------------------


def _describe(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _load(ep: EntryPointLike) -> PluginRecord:
    dist = getattr(ep, "dist", None)
    fields = {
        "distribution": None if dist is None else dist.name,
        "version": None if dist is None else dist.version,
    }
    try:
        obj = ep.load()
        if not isinstance(obj, ModalitySpec) and callable(obj):
            obj = obj()
    except Exception as exc:  # a plugin may fail to import in any way; report it, never crash discovery
        return PluginRecord(ep.name, value=ep.value, status=PluginStatus.BROKEN, error=_describe(exc), **fields)
    return _record(obj, name=ep.name, value=ep.value, **fields)


def _record(
    obj: Any, *, name: str, value: str, distribution: str | None = None, version: str | None = None
) -> PluginRecord:
    base = PluginRecord(name, distribution, version, value, PluginStatus.OK)
    if not isinstance(obj, ModalitySpec):
        kind = type(obj).__name__
        return replace(base, status=PluginStatus.INVALID, error=f"resolved to a {kind}, expected a ModalitySpec")
    try:
        problems = obj.problems()
    except Exception as exc:  # a spec with wildly wrong field types
        problems = [f"spec cannot be validated ({_describe(exc)})"]
    if obj.name != name:
        problems.insert(0, f"entry point name {name!r} differs from the spec's name {obj.name!r}")
    if obj.api_version not in SUPPORTED_API_VERSIONS:
        return replace(base, spec=obj, status=PluginStatus.INCOMPATIBLE, error="; ".join(problems))
    if problems:
        return replace(base, spec=obj, status=PluginStatus.INVALID, error="; ".join(problems))
    return replace(base, spec=obj)


def _mark_duplicates(records: list[PluginRecord]) -> tuple[PluginRecord, ...]:
    """Keep one ``ok`` provider per name: the official distribution of a core modality, else the first found."""

    def precedence(i: int) -> tuple[bool, int]:
        r = records[i]
        return KNOWN_MODALITIES.get(r.name) != r.distribution, i

    out = list(records)
    provider: dict[str, PluginRecord] = {}
    for i in sorted(range(len(records)), key=precedence):
        r = records[i]
        if not r.ok:
            continue
        first = provider.setdefault(r.name, r)
        if first is not r:
            reason = f"modality {r.name!r} is already provided by {first.provider}"
            out[i] = replace(r, status=PluginStatus.DUPLICATE, error=reason)
    return tuple(out)


def _check_ref(label: str, ref: str, predicate: Callable[[Any], bool], failure: str) -> Check:
    try:
        obj = resolve_ref(ref)
    except Exception as exc:  # any import-time failure of the plugin's module is what doctor reports
        return Check(label, False, f"{ref}: {_describe(exc)}")
    if not predicate(obj):
        return Check(label, False, f"{ref} {failure} ({type(obj).__name__})")
    return Check(label, True, ref)


def _is_metric_class(obj: Any) -> bool:
    from torchmetrics import Metric

    return inspect.isclass(obj) and issubclass(obj, Metric)


def _check_recipes(spec: ModalitySpec) -> Check:
    try:
        folder = spec.recipe_dir()
    except Exception as exc:
        return Check("recipes", False, f"{spec.recipes}: {_describe(exc)}")
    if folder is None or not Path(folder).is_dir():
        return Check("recipes", False, f"{spec.recipes}: folder {folder} does not exist")
    count = sum(1 for p in Path(folder).rglob("*.yaml") if not p.name.startswith("."))
    return Check("recipes", True, f"{folder} ({count} recipe{'s' if count != 1 else ''})")
