"""Nothing MotionCraft loads can run code: checkpoints are weights-only, bundles and branches are safetensors,
recipes name classes from an allow-list only, and YAML is read with safe loading.

Every malicious file below would create a sentinel file when unpickled or constructed; each test first shows
that the payload does fire when loaded unsafely, then that MotionCraft refuses it without running it.
"""

from __future__ import annotations

import collections
import pickle
import shutil
from pathlib import Path

import pytest
import torch
import yaml

from motioncraft.checkpoints import load_lightning_checkpoint, load_model
from motioncraft.checkpoints.branch import load_branch
from motioncraft.errors import ConfigError, InputFileError, MotionCraftError


class Payload:
    """Unpickling this calls ``open(sentinel, "w")``: creating the file proves the code ran."""

    def __init__(self, sentinel: Path):
        self.sentinel = sentinel

    def __reduce__(self):
        return (open, (str(self.sentinel), "w"))


class SneakyDict(collections.OrderedDict):
    """A plain-looking ``OrderedDict`` subclass, pickled by reference; rebuilding it runs ``__init__``."""

    sentinel: str | None = None

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        if self.sentinel is not None:
            Path(self.sentinel).touch()


def _sneaky_dict(sentinel: Path, monkeypatch) -> SneakyDict:
    value = SneakyDict(a=torch.zeros(1))
    monkeypatch.setattr(SneakyDict, "sentinel", str(sentinel))
    return value


@pytest.fixture
def sentinel(tmp_path: Path) -> Path:
    return tmp_path / "payload-ran"


def _lightning_checkpoint(path: Path, **extra) -> Path:
    torch.save({"state_dict": {"model.w": torch.ones(3)}, "global_step": 2, **extra}, path)
    return path


def _fires(path: Path, sentinel: Path) -> bool:
    """Unsafe loading of ``path`` (what MotionCraft never does) runs the payload."""
    copy = path.with_name(path.name + ".pt")  # torch.load hands *.safetensors names to safetensors
    shutil.copyfile(path, copy)
    torch.load(copy, weights_only=False)
    copy.unlink()
    fired = sentinel.exists()
    sentinel.unlink(missing_ok=True)
    return fired


def test_a_plain_lightning_checkpoint_loads(tmp_path):
    data = load_lightning_checkpoint(_lightning_checkpoint(tmp_path / "good.ckpt"))
    assert torch.equal(data["state_dict"]["model.w"], torch.ones(3)) and data["global_step"] == 2


@pytest.mark.parametrize("kind", ["reduce-payload", "dict-subclass"])
@pytest.mark.parametrize("mmap", [False, True])
def test_a_checkpoint_with_a_pickled_object_is_refused_and_never_runs(tmp_path, sentinel, kind, mmap, monkeypatch):
    payload = Payload(sentinel) if kind == "reduce-payload" else _sneaky_dict(sentinel, monkeypatch)
    path = _lightning_checkpoint(tmp_path / "evil.ckpt", hyper_parameters={"callback": payload})
    assert _fires(path, sentinel)
    with pytest.raises(InputFileError, match="pickled objects") as info:
        load_lightning_checkpoint(path, mmap=mmap)
    assert "evil.ckpt" in str(info.value) and "\n" not in str(info.value)
    assert not sentinel.exists()


def test_a_checkpoint_that_is_a_bare_pickle_is_refused(tmp_path, sentinel):
    path = tmp_path / "old-style.ckpt"
    path.write_bytes(pickle.dumps({"state_dict": Payload(sentinel)}, protocol=2))
    with pytest.raises(InputFileError, match="old-style.ckpt"):
        load_lightning_checkpoint(path)
    with pytest.raises(InputFileError, match="not a zip archive"):
        load_lightning_checkpoint(path, mmap=True)
    assert not sentinel.exists()


def test_the_cli_refuses_a_pickle_carrying_checkpoint_before_lightning_sees_it(tmp_path, sentinel):
    from motioncraft.cli.train import run

    path = _lightning_checkpoint(tmp_path / "evil.ckpt", loops=Payload(sentinel))
    with pytest.raises(InputFileError, match="pickled objects"):
        run("validate", ["--recipe", "t2m/tiny-synth", "--ckpt_path", str(path)])
    assert not sentinel.exists()


# ---------------------------------------------------------------------------------- bundles and branches
def _no_pickles(monkeypatch):
    def forbidden(*args, **kwargs):
        raise AssertionError("torch.load/pickle must not be used to read bundles or branches")

    monkeypatch.setattr(torch, "load", forbidden)
    monkeypatch.setattr(pickle, "load", forbidden)
    monkeypatch.setattr(pickle, "loads", forbidden)


def test_bundles_and_branches_load_from_safetensors_alone(model_dir, branch_dirs, monkeypatch):
    _no_pickles(monkeypatch)
    model = load_model(model_dir)
    branch = load_branch(branch_dirs["speech"], model)
    assert sum(p.numel() for p in branch.parameters()) > 0


def test_a_pickle_in_place_of_the_model_weights_is_refused_unrun(model_dir, tmp_path, sentinel, monkeypatch):
    bundle = tmp_path / "bundle"
    shutil.copytree(model_dir, bundle)
    torch.save({"weights": Payload(sentinel)}, bundle / "model.safetensors")
    assert _fires(bundle / "model.safetensors", sentinel)
    _no_pickles(monkeypatch)
    with pytest.raises(InputFileError, match="model.safetensors"):
        load_model(bundle)
    assert not sentinel.exists()


def test_a_bundle_with_only_a_pickled_checkpoint_is_not_a_model(model_dir, tmp_path, sentinel, monkeypatch):
    bundle = tmp_path / "bundle"
    shutil.copytree(model_dir, bundle)
    (bundle / "model.safetensors").unlink()
    torch.save({"state_dict": Payload(sentinel)}, bundle / "pytorch_model.bin")
    _no_pickles(monkeypatch)
    with pytest.raises(InputFileError, match="weights missing"):
        load_model(bundle)
    assert not sentinel.exists()


def test_a_pickle_in_place_of_branch_weights_is_refused_unrun(model_dir, branch_dirs, tmp_path, sentinel, monkeypatch):
    base = load_model(model_dir)
    folder = tmp_path / "branch"
    shutil.copytree(branch_dirs["speech"], folder)
    torch.save({"weights": Payload(sentinel)}, folder / "branch.safetensors")
    _no_pickles(monkeypatch)
    with pytest.raises(InputFileError, match="branch.safetensors"):
        load_branch(folder, base)
    assert not sentinel.exists()


# ---------------------------------------------------------------------------------- recipes and YAML
def _recipe(tmp_path: Path, recipe: dict) -> Path:
    path = tmp_path / "recipe.yaml"
    path.write_text(yaml.safe_dump(recipe))
    return path


@pytest.fixture
def shipped() -> dict:
    from motioncraft.recipes import find_recipe, read_yaml_mapping

    return read_yaml_mapping(find_recipe("t2m/tiny-synth"))


@pytest.mark.parametrize(
    ("where", "class_path"),
    [("model", "os.system"), ("callback", "subprocess.Popen"), ("logger", "builtins.exec")],
)
def test_a_class_outside_the_allow_list_is_refused_unless_allowed(tmp_path, shipped, where, class_path):
    from motioncraft.training.lightning_cli import prepare_recipe

    if where == "model":
        shipped["model"]["class_path"] = class_path
    else:
        shipped["trainer"]["callbacks" if where == "callback" else "logger"].append({"class_path": class_path})
    path = _recipe(tmp_path, shipped)
    with pytest.raises(ConfigError, match=rf"{class_path}.*--allow-any-class"):
        prepare_recipe(str(path))
    _, recipe = prepare_recipe(str(path), allow_any_class=True)  # the user vouched for it: parsed, not refused
    assert class_path in yaml.safe_dump(recipe)


def test_a_class_path_override_outside_the_allow_list_is_refused(tmp_path, shipped):
    from motioncraft.cli.train import run

    path = _recipe(tmp_path, shipped)
    with pytest.raises(ConfigError, match="os.system"):
        run("fit", ["--recipe", str(path), "model.class_path=os.system"])


def test_the_allow_list_admits_the_core_and_the_installed_plugins():
    from motioncraft.training.lightning_cli import allowed_packages

    allowed = allowed_packages()
    assert {"motioncraft", "lightning", "torch"} <= set(allowed)
    assert not {"os", "subprocess", "builtins", "sys"} & set(allowed)


PYTHON_TAGS = [
    "model: !!python/object/apply:builtins.open [{sentinel!r}, 'w']\n",
    "model: !!python/object/new:builtins.open [{sentinel!r}, 'w']\n",
    "model: !!python/name:os.system\n",
    "trainer: {{callbacks: [!!python/object/apply:builtins.open [{sentinel!r}, 'w']]}}\n",
]


@pytest.mark.parametrize("text", PYTHON_TAGS)
def test_yaml_python_tags_are_refused_and_never_run(tmp_path, sentinel, text):
    from motioncraft.recipes import load_recipe, read_yaml_mapping

    path = tmp_path / "evil.yaml"
    path.write_text(text.format(sentinel=str(sentinel)))
    if "apply" in text:  # the payload is real: an unsafe loader runs it
        yaml.unsafe_load(path.read_text())
        assert sentinel.exists()
        sentinel.unlink()
    for load in (read_yaml_mapping, load_recipe):
        with pytest.raises(ConfigError, match="evil.yaml") as info:
            load(path)
        assert "\n" not in str(info.value)
    assert not sentinel.exists()


def test_a_timeline_with_python_tags_is_refused_and_never_runs(tmp_path, sentinel):
    from motioncraft.generation.timeline import read_timeline

    path = tmp_path / "timeline.yaml"
    path.write_text(f"- {{at: 0, text: !!python/object/apply:builtins.open [{str(sentinel)!r}, 'w']}}\n")
    with pytest.raises(MotionCraftError, match="timeline.yaml"):
        read_timeline(path)
    assert not sentinel.exists()
