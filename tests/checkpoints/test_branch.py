"""Branch files: branch.json + branch.safetensors, rebuilt through the plugin registry and checked on load."""

from __future__ import annotations

import dataclasses
import json

import pytest
import torch

from motioncraft.checkpoints import load_branch, save_branch, state_fingerprint
from motioncraft.checkpoints.branch import BRANCH_CONFIG, BRANCH_WEIGHTS
from motioncraft.errors import ConfigError, InputFileError, OutputExistsError, PluginError
from motioncraft.models import BackboneConfig
from motioncraft.models.control_branch import ControlBranch
from motioncraft.models.text_to_motion import TextToMotionModel
from motioncraft.plugins.registry import Registry
from motioncraft.plugins.spec import PLUGIN_API_VERSION
from motioncraft.testing.models import TINY_BACKBONE, TINY_ENCODER, TINY_TEXT, randomize

BACKBONE, TEXT, ENCODER = dict(TINY_BACKBONE), dict(TINY_TEXT), dict(TINY_ENCODER)
REGISTRY = Registry.discover()
SPECS = REGISTRY.specs()


def make_base(seed: int = 0) -> TextToMotionModel:
    torch.manual_seed(seed)
    return randomize(TextToMotionModel(BackboneConfig.named("tiny", **BACKBONE), TEXT), seed).eval()


@pytest.fixture(scope="module")
def base() -> TextToMotionModel:
    return make_base()


def trained_branch(base, name: str = "speech") -> ControlBranch:
    branch = ControlBranch.for_modality(base.backbone, SPECS[name], cond_dim=8, encoder_options=ENCODER)
    randomize(branch, seed=5)
    branch.encoder.set_feature_stats(
        torch.arange(SPECS[name].feature_dim) * 0.5, torch.full((SPECS[name].feature_dim,), 2.0)
    )
    return branch.eval()


def save(branch, folder, base, **kwargs):
    record = next(r for r in REGISTRY.records if r.name == branch.modality)
    kwargs.setdefault("backbone_id", state_fingerprint(base.backbone))
    return save_branch(
        branch,
        folder,
        modality=branch.modality,
        plugin_distribution=record.distribution,
        plugin_version=record.version,
        config={"training": {"lr": 1e-3}},
        **kwargs,
    )


def outputs(base, branch, name: str):
    gen = torch.Generator().manual_seed(0)
    h, t_emb = base.backbone.embed(torch.randn(2, 10, 322, generator=gen), torch.tensor([3, 400]))
    feats = torch.randn(2, 10, SPECS[name].feature_dim, generator=gen)
    with torch.no_grad():
        return branch(h, t_emb, feats)


@pytest.mark.parametrize("name", sorted(SPECS))
def test_round_trip_is_exact_and_records_what_rebuilds_it(base, tmp_path, name):
    branch = trained_branch(base, name)
    save(branch, tmp_path / "b", base)
    config = json.loads((tmp_path / "b" / BRANCH_CONFIG).read_text())
    spec = SPECS[name]
    assert config["modality"] == name
    assert (
        config["plugin"]["distribution"] == f"motioncraft-{name}"
        and config["plugin"]["api_version"] == PLUGIN_API_VERSION
    )
    assert config["backbone_id"] == state_fingerprint(base.backbone)
    assert (config["num_blocks"], config["cond_dim"]) == (branch.num_blocks, 8)
    assert config["encoder"]["class"] == spec.encoder_ref
    assert config["encoder"]["args"] == {
        "feature_dim": spec.feature_dim,
        "out_dim": 8,
        "feature_rate": spec.feature_rate,
        "motion_fps": 30.0,
        **ENCODER,
    }
    assert (config["feature_dim"], config["feature_rate"]) == (spec.feature_dim, spec.feature_rate)
    assert config["config"] == {"training": {"lr": 1e-3}}
    assert not list(tmp_path.glob("b/*.pt")) and not list(tmp_path.glob("b/*.ckpt"))

    loaded = load_branch(tmp_path / "b", base)
    assert not loaded.training and loaded.backbone_id == config["backbone_id"]
    own, back = branch.state_dict(), loaded.state_dict()
    assert own.keys() == back.keys() and all(torch.equal(own[k], back[k]) for k in own)
    assert all(torch.equal(a, b) for a, b in zip(outputs(base, branch, name), outputs(base, loaded, name), strict=True))
    assert load_branch(tmp_path / "b" / BRANCH_CONFIG, base).num_blocks == branch.num_blocks


def test_branch_of_another_backbone_is_refused(base, tmp_path):
    save(trained_branch(base), tmp_path / "b", base)
    other = make_base(seed=1)
    with pytest.raises(ConfigError, match="trained on backbone") as info:
        load_branch(tmp_path / "b", other)
    message = str(info.value)
    assert state_fingerprint(base.backbone) in message and state_fingerprint(other.backbone) in message


def test_missing_plugin_names_the_package_to_install(base, tmp_path):
    save(trained_branch(base, "music"), tmp_path / "b", base)
    only_speech = Registry.from_specs([SPECS["speech"]])
    with pytest.raises(PluginError, match="pip install motioncraft-music"):
        load_branch(tmp_path / "b", base, registry=only_speech)
    with pytest.raises(PluginError, match="pip install motioncraft-music"):
        load_branch(tmp_path / "b", base, registry=Registry.from_specs([]))


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [("feature_dim", 3, "dim 2 at 30 Hz.*dim 3 at 30 Hz"), ("feature_rate", 60.0, "dim 2 at 30 Hz.*dim 2 at 60 Hz")],
)
def test_feature_dim_or_rate_mismatch_with_the_installed_plugin_is_refused(base, tmp_path, field, value, match):
    save(trained_branch(base, "speech"), tmp_path / "b", base)
    changed = Registry.from_specs([dataclasses.replace(SPECS["speech"], **{field: value})])
    with pytest.raises(ConfigError, match=match):
        load_branch(tmp_path / "b", base, registry=changed)


def test_other_plugin_api_version_is_refused(base, tmp_path):
    save(trained_branch(base), tmp_path / "b", base)
    path = tmp_path / "b" / BRANCH_CONFIG
    config = json.loads(path.read_text())
    config["plugin"]["api_version"] = 99
    path.write_text(json.dumps(config))
    with pytest.raises(PluginError, match="plugin API version 99"):
        load_branch(tmp_path / "b", base)


def test_branch_saved_under_plugin_api_1_still_loads(base, tmp_path):
    branch = trained_branch(base)
    save(branch, tmp_path / "b", base)
    path = tmp_path / "b" / BRANCH_CONFIG
    config = json.loads(path.read_text())
    config["plugin"]["api_version"] = 1  # API 2 changed what a spec says, not a branch's weights
    path.write_text(json.dumps(config))
    loaded = load_branch(tmp_path / "b", base)
    assert all(
        torch.equal(a, b) for a, b in zip(loaded.state_dict().values(), branch.state_dict().values(), strict=True)
    )


def test_existing_branch_is_kept_without_overwrite(base, tmp_path):
    branch = trained_branch(base)
    save(branch, tmp_path / "b", base)
    with pytest.raises(OutputExistsError, match="already holds a control branch"):
        save(branch, tmp_path / "b", base)
    save(branch, tmp_path / "b", base, overwrite=True)


def test_bad_files_are_input_errors_naming_the_file(base, tmp_path):
    with pytest.raises(InputFileError, match="not found"):
        load_branch(tmp_path / "nothing", base)
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputFileError, match="no branch.json"):
        load_branch(tmp_path / "empty", base)
    save(trained_branch(base), tmp_path / "b", base)
    weights = tmp_path / "b" / BRANCH_WEIGHTS
    weights.write_bytes(weights.read_bytes()[:100])
    with pytest.raises(InputFileError, match="cannot read weights") as info:
        load_branch(tmp_path / "b", base)
    assert str(weights) in str(info.value)
    (tmp_path / "b" / BRANCH_CONFIG).write_text("{not json")
    with pytest.raises(InputFileError, match="not valid JSON"):
        load_branch(tmp_path / "b", base)


def test_weights_of_another_size_are_refused(base, tmp_path):
    branch = trained_branch(base)
    save(branch, tmp_path / "b", base)
    path = tmp_path / "b" / BRANCH_CONFIG
    config = json.loads(path.read_text())
    config["encoder"]["args"]["hidden_dim"] = 32
    path.write_text(json.dumps(config))
    with pytest.raises(InputFileError, match="do not fit"):
        load_branch(tmp_path / "b", base)


def test_branches_saved_separately_load_together(base, tmp_path):
    from motioncraft.models.controlled import ControlledModel

    save(trained_branch(base, "speech"), tmp_path / "speech", base)
    save(randomize(trained_branch(base, "music"), seed=11), tmp_path / "music", base)
    branches = {name: load_branch(tmp_path / name, base) for name in ("speech", "music")}
    model = ControlledModel(base, branches)
    gen = torch.Generator().manual_seed(0)
    x, t = torch.randn(2, 10, 322, generator=gen), torch.tensor([3, 400])
    conds = {n: torch.randn(2, 10, SPECS[n].feature_dim, generator=gen) for n in branches}
    with torch.no_grad():
        bare = base(x, t, None)
        both = model(x, t, None, conds=conds)
        speech = ControlledModel(base, {"speech": branches["speech"]})(x, t, None, conds={"speech": conds["speech"]})
        assert torch.equal(model(x, t, None, conds=conds, scales={"music": 0.0}), speech)
    assert not torch.allclose(both, bare) and not torch.allclose(both, speech) and not torch.allclose(speech, bare)


def test_the_bridge_is_recorded_and_old_branches_load_with_the_shared_one(base, tmp_path):
    branch = ControlBranch.for_modality(
        base.backbone, SPECS["speech"], cond_dim=8, encoder_options=ENCODER, bridge="latent"
    )
    randomize(branch, seed=5)
    save(branch.eval(), tmp_path / "latent", base)
    assert json.loads((tmp_path / "latent" / BRANCH_CONFIG).read_text())["bridge"] == "latent"
    loaded = load_branch(tmp_path / "latent", base)
    assert loaded.bridge == "latent"
    assert all(
        torch.equal(a, b) for a, b in zip(outputs(base, branch, "speech"), outputs(base, loaded, "speech"), strict=True)
    )
    save(trained_branch(base), tmp_path / "old", base)
    config_path = tmp_path / "old" / BRANCH_CONFIG
    config = json.loads(config_path.read_text())
    del config["bridge"]  # written before the bridge was a choice
    config_path.write_text(json.dumps(config))
    assert load_branch(tmp_path / "old", base).bridge == "part"
