"""Plugin discovery: real installed plugins, fake distributions on sys.path, injected entry points."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import uuid
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import pytest

from motioncraft.errors import PluginError
from motioncraft.plugins.registry import (
    DISABLE_ENV,
    ENTRY_POINT_GROUP,
    PluginStatus,
    Registry,
    diagnose,
    get_modality,
    install_hint,
    list_plugins,
)
from motioncraft.plugins.spec import ModalitySpec

REPO = Path(__file__).resolve().parents[2]


def make_spec(name: str = "fake", **changes: Any) -> ModalitySpec:
    fields: dict[str, Any] = {
        "name": name,
        "api_version": 1,
        "version": "0.1",
        "description": "a fake modality",
        "feature_dim": 3,
        "feature_rate": 30.0,
        "extractor_ref": "json:dumps",
        "encoder_ref": "collections:OrderedDict",
    }
    fields.update(changes)
    return ModalitySpec(**fields)


@dataclass
class FakeDist:
    name: str
    version: str = "9.9"


@dataclass
class FakeEntryPoint:
    """Quacks like importlib.metadata.EntryPoint; ``target`` is returned by load() or raised."""

    name: str
    target: Any
    dist: FakeDist | None = None
    value: str = "fake.module:SPEC"

    def load(self) -> Any:
        if isinstance(self.target, BaseException):
            raise self.target
        return self.target


def discover(*eps: FakeEntryPoint, strict: bool = False) -> Registry:
    return Registry.discover(strict=strict, env={}, entry_points=lambda: list(eps))


def by_name_and_dist(registry: Registry) -> dict[tuple[str, str | None], Any]:
    return {(r.name, r.distribution): r for r in registry.records}


# -- the real installed plugins ----------------------------------------------------------------


def test_installed_speech_and_music_come_from_their_own_distributions() -> None:
    records = {r.name: r for r in list_plugins(env={})}
    assert records["speech"].distribution == "motioncraft-speech"
    assert records["music"].distribution == "motioncraft-music"
    for name in ("speech", "music"):
        assert records[name].status is PluginStatus.OK, records[name].error
        assert records[name].version == metadata.version(records[name].distribution)
        assert records[name].value == f"motioncraft_{name}.spec:SPEC"
        assert records[name].api_version == 2
    assert get_modality("music", env={}).feature_dim == 35
    assert get_modality("speech", env={}).branch.num_blocks == 2


def test_listing_plugins_imports_neither_torch_nor_the_heavy_plugin_modules() -> None:
    code = textwrap.dedent(
        """
        import json, sys
        from motioncraft.plugins.registry import get_modality, list_plugins
        names = sorted(r.name for r in list_plugins() if r.ok)
        get_modality("speech")
        heavy = [m for m in sys.modules if m.split(".")[0] in ("torch", "lightning", "librosa")
                 or (m.startswith("motioncraft_") and m.endswith((".features", ".encoder", ".dataset")))]
        print(json.dumps({"names": names, "heavy": heavy}))
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=_env())
    result = json.loads(out.stdout)
    assert {"speech", "music"} <= set(result["names"])
    assert result["heavy"] == []


def test_uninstalled_plugin_is_missing_and_named_for_pip() -> None:
    """Simulates `pip uninstall motioncraft-music` by hiding its entry point from discovery."""
    real = metadata.entry_points(group=ENTRY_POINT_GROUP)
    registry = Registry.discover(
        env={}, entry_points=lambda: [ep for ep in real if ep.dist.name != "motioncraft-music"]
    )
    assert "music" not in registry.names() and "speech" in registry.names()
    with pytest.raises(PluginError, match=r"modality 'music' is not installed; pip install motioncraft-music"):
        registry.get("music")


def test_unknown_modality_says_no_plugin_provides_it() -> None:
    registry = discover(FakeEntryPoint("fake", make_spec()))
    with pytest.raises(
        PluginError, match=r"no installed plugin provides modality 'gaze' \(installed modalities: fake\)"
    ):
        registry.get("gaze")
    assert install_hint("speech").endswith("pip install motioncraft-speech")


@pytest.mark.parametrize("value", ["1", "true", "YES", " on "])
def test_disable_autoload_gives_an_empty_list(value: str, monkeypatch: pytest.MonkeyPatch) -> None:
    assert list_plugins(env={DISABLE_ENV: value}) == []
    monkeypatch.setenv(DISABLE_ENV, value)  # read at call time, not cached at import
    assert list_plugins() == []
    with pytest.raises(PluginError, match=DISABLE_ENV):
        get_modality("speech")
    monkeypatch.setenv(DISABLE_ENV, "0")
    assert "speech" in {r.name for r in list_plugins()}


# -- statuses from injected entry points -------------------------------------------------------


def test_each_failure_is_reported_with_its_status_and_reason() -> None:
    def factory() -> ModalitySpec:
        return make_spec("made")

    def failing_factory() -> ModalitySpec:
        raise RuntimeError("no GPU found")

    registry = discover(
        FakeEntryPoint("ok", make_spec("ok"), FakeDist("fake-ok", "1.2")),
        FakeEntryPoint("made", factory),
        FakeEntryPoint("imp", ImportError("needs libfoo.so")),
        FakeEntryPoint("boom", failing_factory),
        FakeEntryPoint("obj", {"name": "obj"}),
        FakeEntryPoint("old", make_spec("old", api_version=99)),
        FakeEntryPoint("bad", make_spec("bad", feature_dim=0, encoder_ref="nocolon")),
        FakeEntryPoint("alias", make_spec("other")),
    )
    got = {r.name: r for r in registry.records}
    assert len(got) == 8  # nothing raised, nothing dropped
    assert (got["ok"].status, got["ok"].distribution, got["ok"].version) == (PluginStatus.OK, "fake-ok", "1.2")
    assert got["made"].status is PluginStatus.OK and got["made"].spec.name == "made"
    assert (got["imp"].status, got["imp"].error) == (PluginStatus.BROKEN, "ImportError: needs libfoo.so")
    assert (got["boom"].status, got["boom"].error) == (PluginStatus.BROKEN, "RuntimeError: no GPU found")
    assert got["obj"].status is PluginStatus.INVALID and "dict" in got["obj"].error
    assert got["old"].status is PluginStatus.INCOMPATIBLE and "99" in got["old"].error
    assert got["old"].api_version == 99
    assert got["bad"].status is PluginStatus.INVALID
    assert "feature_dim" in got["bad"].error and "encoder_ref" in got["bad"].error
    assert got["alias"].status is PluginStatus.INVALID and "'other'" in got["alias"].error
    assert registry.names() == ["made", "ok"]
    with pytest.raises(PluginError, match=r"modality 'imp' from fake.module:SPEC is broken: ImportError"):
        registry.get("imp")


def test_strict_raises_one_error_listing_every_problem() -> None:
    eps = (
        FakeEntryPoint("ok", make_spec("ok")),
        FakeEntryPoint("imp", ImportError("needs libfoo.so"), FakeDist("fake-imp")),
        FakeEntryPoint("old", make_spec("old", api_version=0), FakeDist("fake-old")),
    )
    assert len(discover(*eps).records) == 3
    with pytest.raises(PluginError) as err:
        discover(*eps, strict=True)
    message = str(err.value)
    assert "\n" not in message and message.startswith("2 modality plugin(s) failed to load")
    assert "imp from fake-imp 9.9 is broken" in message and "old from fake-old 9.9 is incompatible" in message
    assert discover(eps[0], strict=True).names() == ["ok"]


def test_official_distribution_wins_a_duplicate_name_whatever_the_order() -> None:
    impostor = FakeEntryPoint("speech", make_spec("speech"), FakeDist("fake-speech", "0.2"))
    official = FakeEntryPoint("speech", make_spec("speech", feature_dim=2), FakeDist("motioncraft-speech", "0.1.0"))
    for order in ((impostor, official), (official, impostor)):
        records = by_name_and_dist(discover(*order))
        assert records["speech", "motioncraft-speech"].status is PluginStatus.OK
        dup = records["speech", "fake-speech"]
        assert dup.status is PluginStatus.DUPLICATE
        assert dup.error == "modality 'speech' is already provided by motioncraft-speech 0.1.0"
        assert discover(*order).get("speech").feature_dim == 2


def test_first_found_wins_for_other_names_and_broken_ones_do_not_count() -> None:
    broken = FakeEntryPoint("gaze", ImportError("x"), FakeDist("gaze-broken"))
    first = FakeEntryPoint("gaze", make_spec("gaze", feature_dim=4), FakeDist("gaze-a"))
    second = FakeEntryPoint("gaze", make_spec("gaze", feature_dim=5), FakeDist("gaze-b"))
    registry = discover(broken, first, second)
    records = by_name_and_dist(registry)
    assert records["gaze", "gaze-broken"].status is PluginStatus.BROKEN
    assert records["gaze", "gaze-a"].status is PluginStatus.OK
    assert (
        records["gaze", "gaze-b"].status is PluginStatus.DUPLICATE and "gaze-a 9.9" in records["gaze", "gaze-b"].error
    )
    assert registry.get("gaze").feature_dim == 4


def test_from_specs_validates_like_discovery() -> None:
    registry = Registry.from_specs([make_spec("aa"), make_spec("bb", api_version=3), make_spec("aa", feature_dim=9)])
    assert [str(r.status) for r in registry.records] == ["ok", "incompatible", "duplicate"]
    assert registry.get("aa").feature_dim == 3
    with pytest.raises(PluginError, match="incompatible"):
        Registry.from_specs([make_spec("bb", api_version=3)], strict=True)


def test_record_to_dict_is_json_ready() -> None:
    record = discover(FakeEntryPoint("ok", make_spec("ok"), FakeDist("fake-ok", "1.2"))).records[0]
    assert json.loads(json.dumps(record.to_dict())) == {
        "name": "ok",
        "distribution": "fake-ok",
        "version": "1.2",
        "entry_point": "fake.module:SPEC",
        "api_version": 1,
        "status": "ok",
        "error": None,
        "description": "a fake modality",
    }


# -- real dist-info folders on sys.path -------------------------------------------------------


def write_dist(root: Path, dist: str, entry_points: dict[str, str], modules: dict[str, str]) -> None:
    """A minimal installed distribution: ``<dist>-0.1.dist-info`` with METADATA and entry_points.txt."""
    info = root / f"{dist.replace('-', '_')}-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
    lines = "".join(f"{name} = {value}\n" for name, value in entry_points.items())
    (info / "entry_points.txt").write_text(f"[{ENTRY_POINT_GROUP}]\n{lines}")
    for module, source in modules.items():
        (root / f"{module}.py").write_text(textwrap.dedent(source))


def test_fake_distributions_on_sys_path(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    tag = uuid.uuid4().hex[:8]  # unique module names: sys.modules outlives tmp_path
    spec_src = """
        from motioncraft.plugins.spec import ModalitySpec
        SPEC = ModalitySpec(name={name!r}, api_version={api}, version="0.1", description="fake",
                            feature_dim=1, feature_rate=30.0, extractor_ref="json:dumps",
                            encoder_ref="collections:OrderedDict")
        """
    write_dist(
        tmp_path, "fake-broken", {"broken": f"fb_{tag}:SPEC"}, {f"fb_{tag}": "raise ImportError('needs libfoo')"}
    )
    write_dist(
        tmp_path, "fake-oldapi", {"oldapi": f"fo_{tag}:SPEC"}, {f"fo_{tag}": spec_src.format(name="oldapi", api=7)}
    )
    write_dist(tmp_path, "fake-dup", {"speech": f"fd_{tag}:SPEC"}, {f"fd_{tag}": spec_src.format(name="speech", api=1)})
    monkeypatch.syspath_prepend(str(tmp_path))
    records = by_name_and_dist(Registry.discover(env={}))
    assert records["broken", "fake-broken"].status is PluginStatus.BROKEN
    assert records["broken", "fake-broken"].error == "ImportError: needs libfoo"
    assert records["oldapi", "fake-oldapi"].status is PluginStatus.INCOMPATIBLE
    assert records["speech", "fake-dup"].status is PluginStatus.DUPLICATE
    assert records["speech", "motioncraft-speech"].status is PluginStatus.OK


# -- doctor -------------------------------------------------------------------------------------


def test_diagnose_resolves_every_ref_and_reports_each_failure() -> None:
    good = discover(FakeEntryPoint("good", make_spec("good", dataset_ref="json:loads", recipes="email:mime"))).records[
        0
    ]
    checks = {c.label: c for c in diagnose(good)}
    assert set(checks) == {"entry point", "extractor", "encoder", "dataset", "recipes"}
    assert all(c.ok for c in checks.values()), checks
    bad_spec = make_spec(
        "bad",
        extractor_ref="json:no_such_attr",
        encoder_ref="json:dumps",
        dataset_ref="no_such_mod_zz:X",
        recipes="email:nope",
    )
    checks = {c.label: c for c in diagnose(discover(FakeEntryPoint("bad", bad_spec)).records[0])}
    assert checks["entry point"].ok
    assert not checks["extractor"].ok and "AttributeError" in checks["extractor"].detail
    assert not checks["encoder"].ok and "is not a class" in checks["encoder"].detail
    assert not checks["dataset"].ok and "ModuleNotFoundError" in checks["dataset"].detail
    assert not checks["recipes"].ok and "does not exist" in checks["recipes"].detail
    broken = discover(FakeEntryPoint("imp", ImportError("needs libfoo.so"))).records[0]
    assert [(c.label, c.ok) for c in diagnose(broken)] == [("entry point", False)]


def test_diagnose_imports_the_beat_reader_and_the_plugin_metrics() -> None:
    spec = make_spec("beaty", beats_ref="json:loads", metric_refs=("torchmetrics:MeanMetric", "json:dumps"))
    checks = diagnose(discover(FakeEntryPoint("beaty", spec)).records[0])
    assert [(c.label, c.ok) for c in checks if c.label in ("beat reader", "metric")] == [
        ("beat reader", True),
        ("metric", True),
        ("metric", False),
    ]
    assert "json:dumps is not a torchmetrics.Metric class" in checks[-1].detail
    missing = make_spec("beaty", beats_ref="no_such_mod_zz:beats")
    (beats,) = [c for c in diagnose(discover(FakeEntryPoint("beaty", missing)).records[0]) if c.label == "beat reader"]
    assert not beats.ok and "ModuleNotFoundError" in beats.detail


# -- the real uninstall -------------------------------------------------------------------------


@pytest.mark.slow
def test_real_pip_uninstall_and_reinstall_of_the_music_plugin() -> None:
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    listing = [sys.executable, "-m", "motioncraft.cli.main", "plugins", "list", "--json"]
    try:
        subprocess.run([*pip, "uninstall", "-y", "motioncraft-music"], check=True, env=_env())
        names = {
            r["name"]
            for r in json.loads(subprocess.run(listing, capture_output=True, text=True, check=True, env=_env()).stdout)
        }
        assert "music" not in names and "speech" in names
        code = "from motioncraft.plugins.registry import get_modality; get_modality('music')"
        failed = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_env())
        assert failed.returncode != 0 and "pip install motioncraft-music" in failed.stderr
    finally:
        subprocess.run([*pip, "install", "--no-deps", "-e", str(REPO / "plugins" / "motioncraft-music")], check=True)
    names = {
        r["name"]
        for r in json.loads(subprocess.run(listing, capture_output=True, text=True, check=True, env=_env()).stdout)
    }
    assert "music" in names


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env.pop(DISABLE_ENV, None)
    return env
