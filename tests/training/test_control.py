"""Stage 2 via the LightningModule: frozen base stays bit-identical, local unfreeze, export, checkpoints, recipes."""

from __future__ import annotations

import json
from pathlib import Path

import lightning as L
import numpy as np
import pytest
import torch

from motioncraft.checkpoints import load_branch, load_model, save_model, state_fingerprint
from motioncraft.data.datamodule import MotionDataModule
from motioncraft.data.store import DatasetWriter, MotionStore
from motioncraft.errors import ConfigError, PluginError
from motioncraft.models import BackboneConfig
from motioncraft.models.text_to_motion import TextToMotionModel
from motioncraft.motion.layout import FRAME_DIM, SLICES
from motioncraft.plugins.registry import Registry
from motioncraft.testing.models import TINY_BACKBONE, TINY_ENCODER, TINY_TEXT, randomize
from motioncraft.training import ControlTraining, ExportBranch, feature_statistics

from .conftest import quick_trainer

BACKBONE, TEXT, ENCODER = dict(TINY_BACKBONE), dict(TINY_TEXT), dict(TINY_ENCODER)
SPECS = Registry.discover().specs()


@pytest.fixture(scope="module")
def bundle(tmp_path_factory) -> Path:
    """A stage-1 model bundle with dropout (so eval mode matters) and non-trivial statistics."""
    torch.manual_seed(0)
    model = TextToMotionModel(BackboneConfig.named("tiny", **BACKBONE, dropout=0.2), TEXT)
    randomize(model)
    model.set_statistics(torch.linspace(-0.1, 0.1, FRAME_DIM), torch.linspace(0.5, 1.5, FRAME_DIM))
    return save_model(model, tmp_path_factory.mktemp("stage1") / "model")


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    """Speech + music dataset: 6 train, 1 val, 1 test sequences of 64-80 frames."""
    out = tmp_path_factory.mktemp("data") / "s2g"
    rng = np.random.default_rng(0)
    present = np.ones(FRAME_DIM, dtype=bool)
    present[SLICES["face_shape"]] = False
    with DatasetWriter(out, name="tiny-s2g", licence="CC0-1.0", modalities={"speech": 30.0, "music": 30.0}) as w:
        for i in range(8):
            frames = int(rng.integers(64, 80))
            motion = (0.3 * rng.standard_normal((frames, FRAME_DIM))).astype(np.float32)
            motion[:, ~present] = 0
            speech = np.stack([rng.random(frames) * 0.2 + 0.1, (rng.random(frames) > 0.8)], 1).astype(np.float32)
            music = (rng.standard_normal((frames, 35)) * 3 + 1).astype(np.float32)
            split = "train" if i < 6 else ("val" if i == 6 else "test")
            w.add(
                f"s{i}",
                motion,
                present,
                split,
                [f"A person is giving a speech, and the content is {i}"],
                features={"speech": speech, "music": music},
            )
    return out


def module(bundle, **kwargs) -> ControlTraining:
    kwargs = {"cond_dim": 8, "encoder": ENCODER, "lr": 1e-2, "min_lr": 1e-3, "cond_dropout": 0.2, **kwargs}
    return ControlTraining(str(bundle), kwargs.pop("modality", "speech"), **kwargs)


def fit(mod: ControlTraining, dataset: Path, root: Path, steps: int = 3) -> L.Trainer:
    trainer = quick_trainer(root, steps, [ExportBranch()])
    data = MotionDataModule(str(dataset), task="s2g", window=32, stride=32, batch_size=4)
    trainer.fit(mod, datamodule=data)
    return trainer


def test_frozen_base_is_bit_identical_after_training_and_the_branch_is_exported(bundle, dataset, tmp_path):
    mod = module(bundle)
    assert not any(p.requires_grad for p in mod.model.base.parameters())
    mod.train()
    assert not any(m.training for m in mod.model.base.modules()) and mod.branch.training
    branch_init = {k: v.clone() for k, v in mod.branch.state_dict().items()}
    trainer = fit(mod, dataset, tmp_path)

    original = load_model(bundle).state_dict()
    after = mod.model.base.state_dict()
    assert original.keys() == after.keys()
    assert all(torch.equal(original[k], after[k]) for k in original), "the frozen base changed"
    optimised = {id(p) for g in trainer.optimizers[0].param_groups for p in g["params"]}
    assert optimised == {id(p) for p in mod.branch.parameters()}
    assert mod.branch.cond_proj.weight.any(), "the branch did not train"
    assert any(not torch.equal(v, branch_init[k]) for k, v in mod.branch.state_dict().items())

    store = MotionStore.open(dataset)
    mean, std = feature_statistics([store], "speech")
    train = np.concatenate([store.features(s, "speech") for s in store.split("train")])
    np.testing.assert_allclose(mean, train.mean(0), rtol=1e-5)
    np.testing.assert_allclose(std, train.std(0), rtol=1e-4)
    torch.testing.assert_close(mod.branch.encoder.feature_mean, torch.as_tensor(mean))

    config = json.loads((tmp_path / "branch" / "branch.json").read_text())
    assert config["plugin"]["distribution"] == "motioncraft-speech" and config["plugin"]["version"]
    assert config["backbone_id"] == json.loads((bundle / "config.json").read_text())["backbone_id"]
    assert config["config"]["run"]["global_step"] == 3 and not config["config"]["backbone"]["tuned"]
    assert not (tmp_path / "model").exists()
    loaded = load_branch(tmp_path / "branch", load_model(bundle))
    assert all(torch.equal(v, mod.branch.state_dict()[k]) for k, v in loaded.state_dict().items())


def test_all_parts_unfreeze_trains_only_part_encoders_and_decoders(bundle, dataset, tmp_path):
    # the paper's Local-Unfreeze ✗ row (the authors' code), called "local" on 7fcffa7
    mod = module(bundle, unfreeze="all_parts").train()
    backbone = mod.model.base.backbone
    assert backbone.encoder.training and backbone.decoder.training and not backbone.blocks[0].training
    assert not mod.model.base.text_encoder.training
    fit(mod, dataset, tmp_path)
    original = load_model(bundle).state_dict()
    after = mod.model.base.state_dict()
    changed = {k for k in original if not torch.equal(original[k], after[k])}
    assert changed, "all_parts unfreeze trained nothing in the base"
    assert all(k.startswith(("backbone.encoder.", "backbone.decoder.")) for k in changed), sorted(changed)[:5]
    # the branch belongs to the tuned backbone, which is exported beside it
    tuned = load_model(tmp_path / "model")
    assert load_branch(tmp_path / "branch", tuned).num_blocks == 2
    with pytest.raises(ConfigError, match="trained on backbone"):
        load_branch(tmp_path / "branch", load_model(bundle))


def test_full_unfreeze_trains_what_stage_one_trained(bundle):
    mod = module(bundle, unfreeze="full")
    trainable = {n for n, p in mod.model.base.named_parameters() if p.requires_grad}
    stage1 = {n for n, p in load_model(bundle).named_parameters() if p.requires_grad}
    assert trainable == stage1 and any(n.startswith("text_encoder.") for n in trainable)
    mod.train()
    assert mod.model.base.backbone.training


def test_checkpoints_leave_out_the_frozen_base_and_restore_it(bundle):
    mod = module(bundle)
    with torch.no_grad():
        mod.branch.cond_proj.weight.fill_(0.5)
    checkpoint = {"state_dict": mod.state_dict(), "hyper_parameters": dict(mod.hparams)}
    mod.on_save_checkpoint(checkpoint)
    assert checkpoint["state_dict"] and not any(k.startswith("model.base.") for k in checkpoint["state_dict"])
    fresh = module(bundle)
    fresh.on_load_checkpoint(checkpoint)
    fresh.load_state_dict(checkpoint["state_dict"], strict=True)
    assert torch.equal(fresh.branch.cond_proj.weight, mod.branch.cond_proj.weight)
    checkpoint["motioncraft_backbone_id"] = "0" * 16
    checkpoint["state_dict"] = {k: v for k, v in checkpoint["state_dict"].items() if not k.startswith("model.base.")}
    with pytest.raises(ConfigError, match="trained on backbone 0000000000000000"):
        module(bundle).on_load_checkpoint(checkpoint)
    other = dict(checkpoint, hyper_parameters={**checkpoint["hyper_parameters"], "cond_dim": 16})
    with pytest.raises(ConfigError, match="cond_dim=16"):
        module(bundle).on_load_checkpoint(other)


def test_batches_are_mapped_into_the_base_models_space(bundle, dataset):
    mod = module(bundle)
    data = MotionDataModule(str(dataset), task="s2g", window=32, stride=32, batch_size=2)
    data.setup("fit")
    mod._trainer = type("T", (), {"datamodule": data})()  # setup() only reads trainer.datamodule
    mod.setup("fit")
    batch = next(iter(data.train_dataloader()))
    x = mod.to_model_space(batch["motion"], batch["present"])
    raw = data.normalizer.denormalize(batch["motion"], batch["present"])
    expected = torch.where(batch["present"][:, None], mod.model.base.normalize(raw), torch.zeros(()))
    torch.testing.assert_close(x, expected)
    assert not torch.allclose(x, batch["motion"])


def test_text_dropout_follows_the_guidance_training_mode(bundle):
    for mode in ("independent", "joint", "never"):
        mod = module(bundle, cond_dropout=0.5, text_guidance_training=mode).train()
        keep_c, keep_t = mod._keep_masks(400, torch.device("cpu"), torch.Generator().manual_seed(0))
        assert 0.35 < keep_c.float().mean() < 0.65
        if mode == "never":
            assert not keep_t.any()
        elif mode == "joint":
            assert torch.equal(keep_t, keep_c)
        else:
            assert 0.35 < keep_t.float().mean() < 0.65 and not torch.equal(keep_t, keep_c)


def test_bad_settings_are_reported(bundle, dataset, tmp_path):
    with pytest.raises(PluginError, match="smell"):
        module(bundle, modality="smell")
    with pytest.raises(ConfigError, match="unfreeze"):
        module(bundle, unfreeze="some")
    with pytest.raises(ConfigError, match="cond_dropout"):
        module(bundle, cond_dropout=1.0)
    data = MotionDataModule(str(dataset), task="m2d", window=72, stride=72, batch_size=2)
    trainer = L.Trainer(
        max_steps=1,
        accelerator="cpu",
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        default_root_dir=str(tmp_path),
    )
    with pytest.raises(ConfigError, match="max_frames=64"):
        trainer.fit(module(bundle, modality="music"), datamodule=data)


@pytest.mark.parametrize(("name", "window", "stride"), [("speech", 64, 64), ("music", 120, 30)])
def test_dataset_adapters_resolve_with_the_modality_windows(dataset, name, window, stride):
    adapter = SPECS[name].load_dataset_adapter()
    store = MotionStore.open(dataset)
    windows = adapter(store, "train")
    assert (windows.window, windows.stride, windows.modalities) == (window, stride, (name,))
    small = adapter(store, "train", window=32, stride=16)
    item = small[0]
    assert item["motion"].shape == (32, FRAME_DIM) and item["cond"][name].shape == (32, SPECS[name].feature_dim)


def test_plugin_recipes_are_listed_and_instantiate(bundle, dataset, tmp_path, monkeypatch):
    from motioncraft.recipes import list_recipes, load_recipe
    from motioncraft.training.lightning_cli import validate_recipe

    names = {r.name: r for r in list_recipes()}
    for name, modality in (("s2g", "speech"), ("s2g-synth", "speech"), ("m2d", "music"), ("m2d-synth", "music")):
        assert names[name].source == f"motioncraft-{modality}" and names[name].description
        recipe = load_recipe(name)
        assert recipe["modalities"] == [modality] and recipe["model"]["init_args"]["modality"] == modality
        assert recipe["trainer"]["callbacks"][-1]["class_path"] == "motioncraft.training.ExportBranch"
    monkeypatch.chdir(tmp_path)  # the recipe's run folders are relative
    cli = validate_recipe("s2g-synth", [f"model.init_args.backbone={bundle}", f"data.init_args.data_dir={dataset}"])
    assert isinstance(cli.model, ControlTraining) and cli.model.hparams.modality == "speech"
    assert state_fingerprint(cli.model.model.base.backbone) == cli.model.source_backbone_id


def test_noise_schedule_comes_from_the_stage1_bundle(bundle, tmp_path):
    other = save_model(
        load_model(bundle),
        tmp_path / "model",
        extra={"diffusion": {"num_steps": 100, "beta_start": 1e-4, "beta_end": 0.02}},
    )
    assert module(other).diffusion.num_steps == 100
    assert module(bundle).diffusion.num_steps == 1000
    with pytest.raises(ConfigError, match="diffusion num_steps=100, not 1000"):
        module(other, diffusion_steps=1000)


def test_a_sequence_without_caption_trains_as_an_unconditional_text_row(bundle, dataset, monkeypatch):
    # on 7fcffa7 the dataset's "" reached the text backend: "caption 0 is empty"
    mod = module(bundle, cond_dropout=0.0).train()
    seen: list[list] = []
    original = mod.model.base.encode_text
    monkeypatch.setattr(
        mod.model.base, "encode_text", lambda captions: seen.append(list(captions)) or original(captions)
    )
    data = MotionDataModule(str(dataset), task="s2g", window=32, stride=32, batch_size=2)
    data.setup("fit")
    batch = next(iter(data.train_dataloader()))
    batch["caption"] = ["", "a person talks"]
    out = mod.diffusion_loss(batch, torch.Generator().manual_seed(0))
    assert torch.isfinite(out["loss"]) and seen == [[None, "a person talks"]]


@pytest.mark.parametrize(
    ("modality", "parts"), [("speech", ("left_hand", "right_hand", "face")), ("music", ("left_hand", "right_hand"))]
)
def test_local_parts_unfreeze_trains_only_the_parts_the_control_drives(bundle, dataset, tmp_path, modality, parts):
    # the paper's Local-Unfreeze ✓ row, which 7fcffa7 could not select
    mod = module(bundle, modality=modality, unfreeze="local_parts", weight_decay=0.1).train()
    assert mod.local_parts == parts == SPECS[modality].branch.local_parts
    backbone = mod.model.base.backbone
    masks = {
        f"backbone.{layer}.{k}": v
        for layer in ("encoder", "decoder")
        for k, v in getattr(backbone, layer).part_masks(parts).items()
    }
    task = "s2g" if modality == "speech" else "m2d"
    trainer = quick_trainer(tmp_path, 3, [ExportBranch()])
    trainer.fit(mod, datamodule=MotionDataModule(str(dataset), task=task, window=32, stride=32, batch_size=4))
    original = load_model(bundle).state_dict()
    after = mod.model.base.state_dict()
    changed = {k for k in original if not torch.equal(original[k], after[k])}
    assert changed == set(masks), sorted(changed)
    for key, mask in masks.items():
        assert torch.equal(after[key][~mask], original[key][~mask]), f"{key}: a frozen part moved"
        assert not torch.equal(after[key][mask], original[key][mask]), f"{key}: the unfrozen parts did not train"
    assert load_branch(tmp_path / "branch", load_model(tmp_path / "model")).modality == modality


def test_unfreeze_modes_are_named_after_the_papers_ablation(bundle):
    with pytest.raises(ConfigError, match="unfreeze 'local' is now called 'all_parts'.*✓ row .* is 'local_parts'"):
        module(bundle, unfreeze="local")
    assert module(bundle, unfreeze="local_parts", unfreeze_parts=["face"]).local_parts == ("face",)
    with pytest.raises(ConfigError, match="unknown body part\\(s\\) 'tail'"):
        module(bundle, unfreeze="local_parts", unfreeze_parts=["tail"])
    with pytest.raises(ConfigError, match="unfreeze_parts applies to unfreeze='local_parts' only"):
        module(bundle, unfreeze="all_parts", unfreeze_parts=["face"])
    # a checkpoint saved with the old name resumes under the new one
    mod = module(bundle, unfreeze="all_parts")
    checkpoint = {"state_dict": mod.state_dict(), "hyper_parameters": {**dict(mod.hparams), "unfreeze": "local"}}
    mod.on_load_checkpoint(checkpoint)


def test_the_latent_bridge_is_a_recipe_choice(bundle):
    mod = module(bundle, bridge="latent")
    assert mod.branch.bridge == "latent" and mod.hparams.bridge == "latent"
    with pytest.raises(ConfigError, match="bridge must be one of part, latent"):
        module(bundle, bridge="dense")


def test_velocity_loss_enters_the_branch_loss_by_default(bundle, dataset):
    data = MotionDataModule(str(dataset), task="s2g", window=32, stride=32, batch_size=2)
    data.setup("fit")
    batch = next(iter(data.train_dataloader()))
    plain = module(bundle, velocity_loss_weight=0.0)
    default = module(bundle)
    default.load_state_dict(plain.state_dict())
    assert default.hparams.velocity_loss_weight == 1.0
    a = plain.diffusion_loss(batch, torch.Generator().manual_seed(0))
    b = default.diffusion_loss(batch, torch.Generator().manual_seed(0))
    assert "vel" not in a and b["vel"] > 0
    torch.testing.assert_close(b["mse"], a["mse"])  # same noise, same prediction
    assert float(b["loss"]) == pytest.approx(float(b["mse"] + b["vel"] + 0.01 * b["aux"]), rel=1e-5)
    with pytest.raises(ConfigError, match="velocity_loss_weight"):
        module(bundle, velocity_loss_weight=-1.0)


def test_snr_weighting_enters_the_branch_loss(bundle, dataset, monkeypatch):
    data = MotionDataModule(str(dataset), task="s2g", window=32, stride=32, batch_size=2)
    data.setup("fit")
    batch = next(iter(data.train_dataloader()))
    plain = module(bundle)
    weighted = module(bundle, snr_weight_max=5.0)
    weighted.load_state_dict(plain.state_dict())
    monkeypatch.setattr(torch, "randint", lambda *a, **k: torch.tensor([10, 900]))  # SNR ≈ 455 and ≈ 0.0001
    a = plain.diffusion_loss(batch, torch.Generator().manual_seed(0))
    b = weighted.diffusion_loss(batch, torch.Generator().manual_seed(0))
    torch.testing.assert_close(b["vel"], a["vel"])  # only the x0 MSE is weighted
    assert float(b["mse"]) != pytest.approx(float(a["mse"]))
    with pytest.raises(ConfigError, match="snr_weight_max"):
        module(bundle, snr_weight_max=0.0)


def test_loss_weights_price_the_named_values_of_both_terms(bundle, dataset):
    data = MotionDataModule(str(dataset), task="s2g", window=32, stride=32, batch_size=2)
    data.setup("fit")
    batch = next(iter(data.train_dataloader()))
    plain = module(bundle)
    losses = {}
    for w in (1.0, 2.0, 11.0):
        mod = module(bundle, loss_weights={"trans": w}, velocity_loss_weights={"trans": w})
        mod.load_state_dict(plain.state_dict())
        losses[w] = mod.diffusion_loss(batch, torch.Generator().manual_seed(0))
    base = plain.diffusion_loss(batch, torch.Generator().manual_seed(0))
    for key in ("mse", "vel"):
        torch.testing.assert_close(losses[1.0][key], base[key])  # weight 1 is no weight
        assert float(losses[2.0][key]) != float(losses[1.0][key])
    # the velocity term sums the weighted squares over the same count: linear in the weight of the 3 trans values
    vel = {w: float(out["vel"]) for w, out in losses.items()}
    assert vel[11.0] - vel[1.0] == pytest.approx(10 * (vel[2.0] - vel[1.0]), rel=1e-4)
    # the x0 MSE is a weighted mean: with a = the trans share of the valid entries, MSE_w = (MSE_1 + (w-1)·a·m_t)
    # / (1 + (w-1)·a), m_t the trans values' own mean; m_t from w = 2 predicts w = 11
    a = SLICES["trans"].stop - SLICES["trans"].start
    a /= int(batch["present"][0].sum())
    mse = {w: float(out["mse"]) for w, out in losses.items()}
    a_mt = mse[2.0] * (1 + a) - mse[1.0]
    assert mse[11.0] == pytest.approx((mse[1.0] + 10 * a_mt) / (1 + 10 * a), rel=1e-4)
    with pytest.raises(ConfigError, match="unknown loss weight name 'tail'"):
        module(bundle, loss_weights={"tail": 2.0})


def test_the_backbones_height_loss_scale_reaches_the_branch_loss(bundle, tmp_path):
    """A backbone trained with root_height_std records its height scale; the branch prices its height the same."""
    scaled = save_model(load_model(bundle), tmp_path / "model", extra={"training": {"height_loss_scale": 0.25}})
    plain = module(bundle, loss_weights={"trans": 30.0})
    mod = module(scaled, loss_weights={"trans": 30.0})
    assert plain.height_loss_scale == 1.0 and mod.height_loss_scale == 0.25
    assert float(mod.loss_weights[310]) == pytest.approx(7.5) and float(plain.loss_weights[310]) == 30.0
    assert float(mod.loss_weights[309]) == float(mod.loss_weights[311]) == 30.0
    # the velocity term had no weights: all 1, the height's scaled
    assert plain.velocity_weights is None
    assert float(mod.velocity_weights[310]) == pytest.approx(0.25) and float(mod.velocity_weights.sum()) == 321.25
    bad = save_model(load_model(bundle), tmp_path / "bad", extra={"training": {"height_loss_scale": -1}})
    with pytest.raises(ConfigError, match="height_loss_scale"):
        module(bad)
