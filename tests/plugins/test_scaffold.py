"""``motioncraft plugins new``: the generated package validates, renders, installs, is discovered, passes the
conformance suite, trains a branch, generates and is scored by ``motioncraft eval``, without any change to the
core."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import tomllib
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

from motioncraft.cli.errors import run_guarded
from motioncraft.cli.plugins import main as plugins_main
from motioncraft.data.store import DatasetWriter, MotionStore
from motioncraft.errors import ConfigError, OutputExistsError
from motioncraft.motion.layout import FRAME_DIM, SLICES
from motioncraft.plugins import scaffold
from motioncraft.plugins.registry import ENTRY_POINT_GROUP, Registry, diagnose
from motioncraft.plugins.scaffold import create_plugin, plugin_layout, render
from motioncraft.recipes import list_recipes, load_recipe
from motioncraft.testing import run_conformance

NAME = "grip_force"
DIST = "motioncraft-grip-force"
PACKAGE = "motioncraft_grip_force"
RATE = 60.0
DIM = 3


def source_dataset(out: Path) -> Path:
    """4 train and 1 val sequences of 40-60 frames without condition features (like a text-only dataset)."""
    rng = np.random.default_rng(0)
    present = np.ones(FRAME_DIM, dtype=bool)
    present[SLICES["face_shape"]] = False
    with DatasetWriter(out, name="tiny", licence="CC0-1.0") as writer:
        for i in range(5):
            motion = (0.3 * rng.standard_normal((int(rng.integers(40, 60)), FRAME_DIM))).astype(np.float32)
            writer.add(f"s{i}", motion, present, "train" if i < 4 else "val", [f"a person moves, take {i}"])
    return out


def entry_point(package_dir: Path) -> metadata.EntryPoint:
    """The entry point the generated pyproject.toml declares, as importlib.metadata would load it."""
    project = tomllib.loads((package_dir / "pyproject.toml").read_text())["project"]
    ((name, value),) = project["entry-points"][ENTRY_POINT_GROUP].items()
    return metadata.EntryPoint(name=name, value=value, group=ENTRY_POINT_GROUP)


@pytest.fixture
def on_path(tmp_path, monkeypatch):
    """A scaffolded package importable from its ``src`` (no install); its modules are forgotten afterwards."""
    folder = create_plugin(NAME, tmp_path, feature_dim=DIM, feature_rate=RATE)
    monkeypatch.syspath_prepend(str(folder / "src"))
    yield folder
    for module in [m for m in sys.modules if m == PACKAGE or m.startswith(f"{PACKAGE}.")]:
        del sys.modules[module]


# -- validation and rendering ---------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"name": "Grip"}, "name 'Grip' must be 2-32 lowercase"),
        ({"name": "x"}, "name 'x' must be"),
        ({"name": "speech"}, "provided by motioncraft-speech"),
        ({"name": "text"}, "text condition"),
        ({"name": "ok", "feature_dim": 0}, "feature_dim must be a positive integer"),
        ({"name": "ok", "feature_dim": True}, "feature_dim must be a positive integer"),
        ({"name": "ok", "feature_rate": -2.0}, "feature_rate must be a positive number"),
        ({"name": "ok", "feature_rate": float("inf")}, "feature_rate must be a finite"),
        ({"name": "ok", "description": "two\nlines"}, "one non-empty line"),
    ],
)
def test_bad_names_and_formats_are_refused(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        plugin_layout(**kwargs)


@pytest.mark.parametrize(
    ("name", "dim", "rate", "description"),
    [("ab", 1, 7.5, None), (NAME, DIM, RATE, 'grip "force" \\ in newtons'), ("a" * 32, 40, 100.0, "x " * 80)],
)
def test_every_rendered_file_is_complete_and_valid(name, dim, rate, description):
    layout = plugin_layout(name, feature_dim=dim, feature_rate=rate, description=description)
    files = render(layout)
    package = f"motioncraft_{name}"
    assert set(files) == {
        "pyproject.toml",
        "README.md",
        *(f"src/{package}/{m}.py" for m in ("__init__", "spec", "features", "encoder", "dataset", "beats", "metrics")),
        f"src/{package}/recipes/README.md",
        f"src/{package}/recipes/{name}-synth.yaml",
        "tests/test_conformance.py",
    }
    for path, text in files.items():
        if path.endswith(".py"):
            compile(text, path, "exec")
            assert max(len(line) for line in text.splitlines()) <= 120, path
    project = tomllib.loads(files["pyproject.toml"])["project"]
    assert project["name"] == layout.distribution == f"motioncraft-{name.replace('_', '-')}"
    assert project["entry-points"][ENTRY_POINT_GROUP] == {name: f"{package}.spec:SPEC"}
    assert project["description"] == layout.description
    spec_source: dict = {}
    exec(
        compile(
            files[f"src/{package}/spec.py"].replace(f"from {package} import __version__", "__version__ = '0'"),
            "spec.py",
            "exec",
        ),
        spec_source,
    )
    spec = spec_source["SPEC"]
    assert (spec.name, spec.feature_dim, spec.feature_rate, spec.description) == (name, dim, rate, layout.description)
    assert spec.problems() == []
    assert (spec.window, spec.stride, spec.task_name) == (64, 64, name)
    assert spec.beats_ref == f"{package}.beats:feature_beats" and "beat_align" in spec.metrics
    assert spec.metric_refs == (f"{package}.metrics:SignalSpeedCorrelation",)
    import yaml

    recipe = yaml.safe_load(files[f"src/{package}/recipes/{name}-synth.yaml"])
    assert recipe["modalities"] == [name] and recipe["model"]["init_args"]["modality"] == name
    assert recipe["data"]["init_args"]["modality"] == name
    assert recipe["trainer"]["logger"][0]["init_args"]["save_dir"] == "${trainer.default_root_dir}"


# -- writing: refusing, replacing, atomicity, the CLI -----------------------------------------------------------
def test_an_existing_package_is_refused_unless_overwrite_and_a_foreign_folder_always(tmp_path):
    folder = create_plugin(NAME, tmp_path)
    assert folder == tmp_path / DIST and (folder / "src" / PACKAGE / "spec.py").is_file()
    with pytest.raises(OutputExistsError, match="already exists"):
        create_plugin(NAME, tmp_path)
    (folder / "stale.txt").write_text("old")
    create_plugin(NAME, tmp_path, feature_dim=7, overwrite=True)
    assert (
        not (folder / "stale.txt").exists() and "FEATURE_DIM = 7" in (folder / "src" / PACKAGE / "spec.py").read_text()
    )
    foreign = tmp_path / "motioncraft-other"
    foreign.mkdir()
    (foreign / "pyproject.toml").write_text('[project]\nname = "something-else"\n')
    with pytest.raises(OutputExistsError, match="is not a motioncraft-other package"):
        create_plugin("other", tmp_path, overwrite=True)
    assert (foreign / "pyproject.toml").read_text().endswith('"something-else"\n')
    assert sorted(p.name for p in tmp_path.iterdir()) == [DIST, "motioncraft-other"]


def test_an_interrupted_write_leaves_nothing_behind(tmp_path, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(scaffold, "_move_into_place", interrupted)
    with pytest.raises(KeyboardInterrupt):
        create_plugin(NAME, tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_the_cli_writes_the_package_and_reports_errors_in_one_line(tmp_path, capsys):
    assert plugins_main(["new", NAME, "--dir", str(tmp_path), "--feature-dim", "5", "--feature-rate", "120"]) == 0
    out, err = capsys.readouterr()
    assert out.strip() == str(tmp_path / DIST) and "pip install -e" in err
    assert "FEATURE_RATE = 120.0" in (tmp_path / DIST / "src" / PACKAGE / "spec.py").read_text()
    assert run_guarded(plugins_main, ["new", NAME, "--dir", str(tmp_path)]) == 2
    assert "already exists (pass --overwrite to replace it)" in capsys.readouterr().err
    assert run_guarded(plugins_main, ["new", "Bad", "--dir", str(tmp_path)]) == 2
    assert capsys.readouterr().err.count("\n") == 1


# -- the package works without installing it: fake entry point, conformance, recipe, demo data ---------------
def test_the_package_is_discovered_passes_the_suite_and_its_recipe_and_demo_data_work(on_path, tmp_path):
    registry = Registry.discover(env={}, entry_points=lambda: [entry_point(on_path)])
    (record,) = registry.records
    assert record.ok, record.error
    assert all(check.ok for check in diagnose(record)), diagnose(record)
    spec = registry.get(NAME)

    signal = np.random.default_rng(0).standard_normal((150, DIM)).astype(np.float32)  # 1.5 s at 100 Hz
    assert run_conformance(spec, signal, sample_rate=100)[-1] == "check_training"

    recipes = {r.name: r for r in list_recipes(registry)}
    assert recipes[f"{NAME}-synth"].source == f"plugin {NAME}"  # no distribution: the entry point is faked
    assert load_recipe(f"{NAME}-synth", registry)["data"]["init_args"]["data_dir"] == f"data/synth-{NAME}"

    dataset = importlib.import_module(f"{PACKAGE}.dataset")
    out = dataset.build_demo_dataset(source_dataset(tmp_path / "src-data"), tmp_path / "demo")
    store = MotionStore.open(out)
    assert store.modalities[NAME].feature_dim == DIM and store.modalities[NAME].rate == RATE
    assert all(store.features(s, NAME).shape[0] == round(s.num_frames * RATE / 30) for s in store)
    windows = spec.load_dataset_adapter()(store, "train", window=32, stride=16)
    assert windows[0]["cond"][NAME].shape == (64, DIM)


# -- the real thing: pip install -e, plugins list, the package's own tests, motioncraft fit --------------------
def run(args: list[str], cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess:
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "TRANSFORMERS_OFFLINE": "1", "PYTHONDONTWRITEBYTECODE": "1"}
    env.pop("MOTIONCRAFT_DISABLE_PLUGIN_AUTOLOAD", None)
    return subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


@pytest.fixture
def installed(tmp_path):
    """The scaffolded package, pip-installed editable into this environment and uninstalled afterwards."""
    folder = create_plugin(NAME, tmp_path / "pkgs", feature_dim=DIM, feature_rate=RATE)
    # without hatchling here pip builds in an isolated environment, which needs hatchling from the index
    offline_build = all(importlib.util.find_spec(m) for m in ("hatchling", "editables"))
    isolation = ["--no-build-isolation"] if offline_build else []
    try:
        pip = run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", *isolation, "-e", str(folder)], tmp_path)
        if pip.returncode and not isolation and "hatchling" in pip.stderr:
            pytest.skip(f"cannot build the package: hatchling is not installed nor downloadable ({pip.stderr[-300:]})")
        assert pip.returncode == 0, pip.stdout + pip.stderr
        yield folder
    finally:
        run([sys.executable, "-m", "pip", "uninstall", "-y", "-q", DIST], tmp_path)


@pytest.mark.slow  # ~90 s on 2 cores: make test-e2e (which CI runs); the in-process checks above stay in make test
def test_installed_package_is_listed_passes_its_own_tests_trains_generates_and_is_scored(
    installed, tmp_path, model_dir
):
    cli = [sys.executable, "-m", "motioncraft.cli.main"]
    listed = run([*cli, "plugins", "list", "--json"], tmp_path)
    assert listed.returncode == 0, listed.stderr
    record = next(r for r in json.loads(listed.stdout) if r["name"] == NAME)
    assert (record["status"], record["distribution"], record["entry_point"]) == ("ok", DIST, f"{PACKAGE}.spec:SPEC")

    own_tests = run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "tests"], installed)
    assert own_tests.returncode == 0, own_tests.stdout[-3000:] + own_tests.stderr[-2000:]
    assert " passed" in own_tests.stdout and "skipped" not in own_tests.stdout, own_tests.stdout[-1000:]

    data = tmp_path / f"synth-{NAME}"
    built = run(
        [sys.executable, "-m", f"{PACKAGE}.dataset", str(source_dataset(tmp_path / "src-data")), str(data)], tmp_path
    )
    assert built.returncode == 0, built.stderr
    overrides = [
        f"model.init_args.backbone={model_dir}",
        "model.init_args.encoder={hidden_dim: 16, num_layers: 1}",
        f"data.init_args.data_dir={data}",
        "data.init_args.window=32",
        "data.init_args.stride=32",
        "data.init_args.batch_size=4",
        "trainer.max_steps=2",
        "trainer.accelerator=cpu",
        "trainer.enable_progress_bar=false",
        f"trainer.default_root_dir={tmp_path / 'run'}",
    ]
    fit = run([*cli, "fit", "--recipe", f"{NAME}-synth", *overrides], tmp_path)
    assert fit.returncode == 0, fit.stdout[-2000:] + fit.stderr[-3000:]
    branch = json.loads((tmp_path / "run" / "branch" / "branch.json").read_text())
    assert branch["modality"] == NAME and branch["plugin"]["distribution"] == DIST
    assert branch["config"]["run"]["global_step"] == 2

    signal = tmp_path / "force.npy"
    np.save(signal, np.random.default_rng(1).standard_normal((int(RATE), DIM)).astype(np.float32))  # 1 s
    generated = run(
        [*cli, "generate", "--model", str(model_dir), "--branch", str(tmp_path / "run" / "branch"), "--text",
         "a person grips", "--cond", f"{NAME}={signal}", "--steps", "1", "--device", "cpu", "--no-progress",
         "--out", str(tmp_path / "gen")],
        tmp_path,
    )  # fmt: skip
    assert generated.returncode == 0, generated.stdout[-2000:] + generated.stderr[-3000:]
    assert (tmp_path / "gen" / "motion.npz").is_file()

    protocol = ["--model", str(model_dir), "--data", str(data), "--split", "train", "--window", "32", "--stride",
                "32", "--repeats", "1", "--steps", "1", "--device", "cpu", "--no-progress"]  # fmt: skip
    scored = run([*cli, "eval", *protocol, "--branch", str(tmp_path / "run" / "branch"), "--modality", NAME,
                  "--out", str(tmp_path / "eval")], tmp_path)  # fmt: skip
    assert scored.returncode == 0, scored.stdout[-2000:] + scored.stderr[-3000:]
    results = json.loads((tmp_path / "eval" / "results.json").read_text())
    assert (results["task"], results["title"]) == (NAME, "Grip Force-to-Motion")
    assert results["metrics"] == ["fid_h", "fid_b", "diversity", "beat_align", "signal_corr"]
    assert results["protocol"]["window"] == 32 and results["num_samples"] == 4
    gt, model = results["rows"]
    assert gt["metrics"]["fid_b"]["mean"] == 0.0 and model["metrics"]["fid_b"]["mean"] > 0.0
    assert model["counts"]["signal_corr"]["num_samples"] == 4
    assert results["metric_info"]["signal_corr"] == {"label": "Signal corr", "higher_is_better": True, "group": None}
    assert "Signal corr ↑" in (tmp_path / "eval" / "results.md").read_text()

    text_only = run([*cli, "eval", *protocol, "--modality", NAME, "--text-only", "--out", str(tmp_path / "ref")],
                    tmp_path)  # fmt: skip
    assert text_only.returncode == 0, text_only.stdout[-2000:] + text_only.stderr[-3000:]
    reference = json.loads((tmp_path / "ref" / "results.json").read_text())
    assert reference["model"]["conditioning"] == f"captions only, no {NAME} branch"
    assert reference["metrics"] == results["metrics"]
