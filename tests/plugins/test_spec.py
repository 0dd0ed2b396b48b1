"""The ModalitySpec contract and the two shipped plugins' specs and packaging."""

from __future__ import annotations

import re
import tomllib
from dataclasses import replace
from importlib import metadata
from pathlib import Path

import pytest

from motioncraft.plugins.spec import PLUGIN_API_VERSION, BranchDefaults, ModalitySpec, resolve_ref

REPO = Path(__file__).resolve().parents[2]

EXPECTED = {
    "speech": {
        "distribution": "motioncraft-speech",
        "feature_dim": 2,
        "num_blocks": 2,
        "refs": (
            "motioncraft_speech.features:extract_features",
            "motioncraft_speech.encoder:SpeechEncoder",
            "motioncraft_speech.dataset:SpeechWindows",
        ),
    },
    "music": {
        "distribution": "motioncraft-music",
        "feature_dim": 35,
        "num_blocks": 3,
        "refs": (
            "motioncraft_music.features:extract_features",
            "motioncraft_music.encoder:MusicEncoder",
            "motioncraft_music.dataset:MusicWindows",
        ),
    },
}


def shipped_spec(name: str) -> ModalitySpec:
    return resolve_ref(f"motioncraft_{name}.spec:SPEC")


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_shipped_spec_values(name: str) -> None:
    spec, want = shipped_spec(name), EXPECTED[name]
    assert spec.problems() == []
    assert spec.name == name and spec.api_version == PLUGIN_API_VERSION
    assert (spec.feature_dim, spec.feature_rate) == (want["feature_dim"], 30.0)
    assert (spec.extractor_ref, spec.encoder_ref, spec.dataset_ref) == want["refs"]
    assert spec.branch.num_blocks == want["num_blocks"]
    assert spec.recipes == f"motioncraft_{name}:recipes"
    assert set(spec.input_suffixes) == {".wav", ".flac", ".ogg", ".mp3"}
    assert spec.version == metadata.version(want["distribution"])


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_shipped_recipe_folder_is_inside_the_package(name: str) -> None:
    folder = shipped_spec(name).recipe_dir()
    assert folder is not None and folder.is_dir()
    assert folder == REPO / "plugins" / f"motioncraft-{name}" / "src" / f"motioncraft_{name}" / "recipes"


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_plugin_pyproject_declares_the_entry_point(name: str) -> None:
    root = REPO / "plugins" / f"motioncraft-{name}"
    project = tomllib.loads((root / "pyproject.toml").read_text())["project"]
    assert project["name"] == f"motioncraft-{name}"
    assert project["entry-points"]["motioncraft.modalities"] == {name: f"motioncraft_{name}.spec:SPEC"}
    assert any(dep.replace(" ", "").startswith("motioncraft>=0.1") for dep in project["dependencies"])
    # declared where imported (deptry), but the core pins torch's floor: a plugin adds no pin of its own
    core = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["dependencies"]
    torch_pins = [dep.replace(" ", "") for dep in (*project["dependencies"], *core) if re.match(r"torch\b", dep)]
    assert len(set(torch_pins)) == 1, torch_pins
    assert (root / "README.md").is_file()
    installed = metadata.distribution(f"motioncraft-{name}").entry_points
    assert [(ep.name, ep.value) for ep in installed] == [(name, f"motioncraft_{name}.spec:SPEC")]


def _valid() -> ModalitySpec:
    return ModalitySpec(
        name="gaze",
        api_version=PLUGIN_API_VERSION,
        version="0.1",
        description="eye gaze",
        feature_dim=4,
        feature_rate=60.0,
        extractor_ref="json:dumps",
        encoder_ref="collections:OrderedDict",
    )


@pytest.mark.parametrize(
    ("changes", "fragment"),
    [
        ({"name": "Gaze"}, "name 'Gaze'"),
        ({"name": "g"}, "name 'g'"),
        ({"api_version": PLUGIN_API_VERSION + 1}, "plugin API version"),
        ({"feature_dim": 0}, "feature_dim"),
        ({"feature_dim": 2.0}, "feature_dim"),
        ({"feature_rate": -1.0}, "feature_rate"),
        ({"extractor_ref": "json.dumps"}, "extractor_ref"),
        ({"encoder_ref": None}, "encoder_ref"),
        ({"dataset_ref": "x"}, "dataset_ref"),
        ({"recipes": "no-colon"}, "recipes"),
        ({"branch": BranchDefaults(num_blocks=0)}, "num_blocks"),
        ({"branch": BranchDefaults(local_parts="face")}, "local_parts"),
        ({"window": 0}, "window must be a positive"),
        ({"stride": True}, "stride must be a positive"),
        ({"metrics": ("fid_b", "r_precision")}, "metrics must be a tuple of fid_h, fid_b"),
        ({"metrics": ["fid_b"]}, "metrics must be a tuple"),
        ({"metrics": ("fid_b", "fid_b")}, "metrics lists a metric twice"),
        ({"metrics": ("beat_align",)}, "'beat_align' but no beats_ref"),
        ({"beats_ref": "beats"}, "beats_ref must look like"),
        ({"streamer_ref": "streaming.Stream"}, "streamer_ref must look like"),
        ({"metric_refs": ("pkg.metrics:Corr", "Corr")}, "metric_refs must be a tuple"),
        ({"task": "S2G"}, "task 'S2G' must be"),
        ({"title": " "}, "title must be a non-empty string"),
    ],
)
def test_problems_name_each_bad_field(changes: dict, fragment: str) -> None:
    assert _valid().problems() == []
    problems = replace(_valid(), **changes).problems()
    assert len(problems) == 1 and fragment in problems[0], problems


def test_task_name_and_title_default_to_the_modality_name() -> None:
    assert (_valid().task_name, _valid().task_title) == ("gaze", "Gaze-to-Motion")
    named = replace(_valid(), name="grip_force", task="g2m", title="Grip-to-Motion")
    assert (named.task_name, named.task_title) == ("g2m", "Grip-to-Motion")


def test_a_version_1_spec_is_read_with_the_defaults_of_the_new_fields() -> None:
    old = replace(_valid(), api_version=1)
    assert old.problems() == []
    assert (old.window, old.stride, old.metrics, old.beats_ref, old.metric_refs) == (
        64,
        64,
        ("fid_h", "fid_b", "diversity"),
        None,
        (),
    )


def test_resolve_ref_follows_dotted_attributes() -> None:
    import collections
    import os.path

    assert resolve_ref("os.path:join") is os.path.join
    assert resolve_ref("collections:OrderedDict.fromkeys") == collections.OrderedDict.fromkeys
    with pytest.raises(ModuleNotFoundError):
        resolve_ref("no_such_module_zz:x")
