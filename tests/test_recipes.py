"""Recipe discovery, lookup and safe loading (core root and plugin recipe folders in tmp_path)."""

from __future__ import annotations

import uuid
from dataclasses import replace
from pathlib import Path

import pytest

import motioncraft
from motioncraft.errors import ConfigError, PluginError
from motioncraft.plugins.registry import Registry
from motioncraft.plugins.spec import ModalitySpec
from motioncraft.recipes import RecipeInfo, core_recipe_root, find_recipe, list_recipes, load_recipe

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = """\
# Tiny text-to-motion run on the synthetic set
# (second comment line is not the description)
trainer:
  max_steps: 10
model:
  size: tiny
  lr: ${optim.lr}
optim:
  lr: 2.0e-4
"""


def spec(name: str, recipes: str | None = None) -> ModalitySpec:
    return ModalitySpec(
        name=name,
        api_version=1,
        version="0.1",
        description="fake",
        feature_dim=1,
        feature_rate=30.0,
        extractor_ref="json:dumps",
        encoder_ref="collections:OrderedDict",
        recipes=recipes,
    )


@pytest.fixture
def core(tmp_path: Path) -> Path:
    root = tmp_path / "core"
    (root / "t2m").mkdir(parents=True)
    (root / "t2m" / "tiny-synth.yaml").write_text(EXAMPLE)
    (root / "eval").mkdir()
    (root / "eval" / "synth.yaml").write_text("\n\nevaluator: {latent: 256}\n")  # no leading comment
    (root / "t2m" / ".tiny-synth.partial.yaml").write_text("half written")  # an atomic-write temporary
    (root / "_private").mkdir()
    (root / "_private" / "x.yaml").write_text("a: 1\n")
    (root / "README.md").write_text("# not a recipe\n")
    return root


@pytest.fixture
def plugin_package(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[str, Path]:
    """An importable package ``<name>/recipes/`` holding a plugin's recipes."""
    name = f"mc_fake_plugin_{uuid.uuid4().hex[:8]}"
    folder = tmp_path / "site" / name / "recipes"
    folder.mkdir(parents=True)
    (folder.parent / "__init__.py").write_text("")
    (folder / "s2g.yaml").write_text("# Speech-driven gestures\nmodalities: [fakespeech]\nbranch: {num_blocks: 2}\n")
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    return name, folder


def test_core_and_plugin_recipes_are_listed_by_name(core: Path, plugin_package: tuple[str, Path]) -> None:
    package, folder = plugin_package
    registry = Registry.from_specs([spec("fakespeech", f"{package}:recipes"), spec("norecipes")])
    recipes = list_recipes(registry, core_root=core)
    assert recipes == [
        RecipeInfo("eval/synth", core / "eval" / "synth.yaml", "core", ""),
        RecipeInfo("s2g", folder / "s2g.yaml", "plugin fakespeech", "Speech-driven gestures"),
        RecipeInfo(
            "t2m/tiny-synth", core / "t2m" / "tiny-synth.yaml", "core", "Tiny text-to-motion run on the synthetic set"
        ),
    ]


def test_a_broken_plugin_contributes_no_recipes(core: Path, plugin_package: tuple[str, Path]) -> None:
    package, _ = plugin_package
    registry = Registry.from_specs([replace(spec("fakespeech", f"{package}:recipes"), api_version=5)])
    assert [r.name for r in list_recipes(registry, core_root=core)] == ["eval/synth", "t2m/tiny-synth"]


def test_name_clash_names_both_sources(core: Path, plugin_package: tuple[str, Path]) -> None:
    package, folder = plugin_package
    (folder / "t2m").mkdir()
    (folder / "t2m" / "tiny-synth.yaml").write_text("a: 1\n")
    registry = Registry.from_specs([spec("fakespeech", f"{package}:recipes")])
    with pytest.raises(ConfigError, match="recipe 't2m/tiny-synth' is defined twice") as err:
        list_recipes(registry, core_root=core)
    assert "by core (" in str(err.value) and "by plugin fakespeech (" in str(err.value)
    assert str(folder / "t2m" / "tiny-synth.yaml") in str(err.value)


def test_find_recipe_by_name_suffix_and_path(core: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    empty = Registry()
    want = core / "t2m" / "tiny-synth.yaml"
    assert find_recipe("t2m/tiny-synth", empty, core_root=core) == want
    assert find_recipe("t2m/tiny-synth.yaml", empty, core_root=core) == want
    own = tmp_path / "mine.yaml"
    own.write_text("a: 1\n")
    assert find_recipe(own, empty, core_root=core) == own
    monkeypatch.chdir(tmp_path)
    assert find_recipe("mine.yaml", empty, core_root=core) == own  # a user's relative path
    (tmp_path / "t2m" / "tiny-synth").mkdir(parents=True)  # a run's folder named like the recipe
    assert find_recipe("t2m/tiny-synth", empty, core_root=core) == want


def test_unknown_recipe_lists_close_matches(core: Path, tmp_path: Path) -> None:
    empty = Registry()
    with pytest.raises(ConfigError, match=r"unknown recipe 't2m/tiny-synh'; did you mean 't2m/tiny-synth'\?"):
        find_recipe("t2m/tiny-synh", empty, core_root=core)
    with pytest.raises(ConfigError, match=r"'tiny-synth'; did you mean 't2m/tiny-synth'[,?]"):
        find_recipe("tiny-synth", empty, core_root=core)
    with pytest.raises(ConfigError, match=r"unknown recipe 'zzz' \(run 'motioncraft recipes ls'"):
        find_recipe("zzz", empty, core_root=core)
    with pytest.raises(ConfigError, match="no such recipe file") as err:
        find_recipe(tmp_path / "missing.yaml", empty, core_root=core)
    assert err.value.path == tmp_path / "missing.yaml"
    with pytest.raises(ConfigError, match="is a folder"):
        find_recipe(core / "t2m", empty, core_root=core)
    (tmp_path / "notes.txt").write_text("a: 1\n")
    with pytest.raises(ConfigError, match=r"end in \.yaml"):
        find_recipe(tmp_path / "notes.txt", empty, core_root=core)


def test_load_recipe_returns_a_plain_dict_with_interpolations_unresolved(core: Path) -> None:
    data = load_recipe("t2m/tiny-synth", Registry(), core_root=core)
    assert data == {"trainer": {"max_steps": 10}, "model": {"size": "tiny", "lr": "${optim.lr}"}, "optim": {"lr": 2e-4}}
    assert type(data) is dict and type(data["model"]) is dict


def test_recipe_needing_a_missing_plugin_names_the_package(tmp_path: Path) -> None:
    recipe = tmp_path / "s2g.yaml"
    recipe.write_text("modalities: [speech]\nbranch: {num_blocks: 2}\n")
    with pytest.raises(
        PluginError, match=r"s2g.yaml: recipe needs modality 'speech' is not installed; pip install motioncraft-speech"
    ):
        load_recipe(recipe, Registry())
    assert load_recipe(recipe, Registry.from_specs([spec("speech")]))["modalities"] == ["speech"]
    recipe.write_text("modalities: speech\n")
    assert load_recipe(recipe, Registry.from_specs([spec("speech")])) == {"modalities": "speech"}
    recipe.write_text("modalities: {speech: 1}\n")
    with pytest.raises(ConfigError, match="'modalities' must be a list"):
        load_recipe(recipe, Registry())


@pytest.mark.parametrize(
    ("content", "fragment"),
    [
        ("a: [1\n", "invalid YAML: line 2, column 1"),
        ("a: 1\na: 2\n", "found duplicate key a"),
        ("- 1\n- 2\n", "must be a YAML mapping"),
        ("", "is empty"),
        ("# only a comment\n", "is empty"),
        ("just a string\n", "must be a YAML mapping"),
    ],
)
def test_bad_yaml_is_a_config_error_naming_the_file(tmp_path: Path, content: str, fragment: str) -> None:
    recipe = tmp_path / "bad.yaml"
    recipe.write_text(content)
    with pytest.raises(ConfigError, match="bad.yaml") as err:
        load_recipe(recipe, Registry())
    assert fragment in str(err.value) and "\n" not in str(err.value)


def test_yaml_tags_never_execute_code(tmp_path: Path) -> None:
    marker = tmp_path / "pwned"
    recipe = tmp_path / "evil.yaml"
    recipe.write_text(f"a: !!python/object/apply:os.system ['touch {marker}']\n")
    with pytest.raises(ConfigError, match="invalid YAML"):
        load_recipe(recipe, Registry())
    assert not marker.exists()


def test_non_utf8_recipe(tmp_path: Path) -> None:
    recipe = tmp_path / "latin1.yaml"
    recipe.write_bytes("name: caf\xe9\n".encode("latin-1"))
    with pytest.raises(ConfigError, match="latin1.yaml"):
        load_recipe(recipe, Registry())


def test_core_root_of_this_checkout_does_not_depend_on_the_cwd(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    if Path(motioncraft.__file__).resolve().parent != REPO / "src" / "motioncraft":
        pytest.skip("motioncraft is not installed from this checkout")
    root = core_recipe_root()
    assert root == REPO / "recipes"
    assert (root / "README.md").is_file()
    monkeypatch.chdir(tmp_path)
    assert core_recipe_root() == root
