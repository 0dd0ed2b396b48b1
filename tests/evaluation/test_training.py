from __future__ import annotations

import math

import pytest
import torch

from motioncraft.errors import ConfigError
from motioncraft.evaluation.training import (
    EvaluatorModule,
    ExportEvaluator,
    info_nce,
    kl_gaussians,
    masked_smooth_l1,
    retrieval_losses,
)

from .conftest import TINY, clip_batch, tiny_evaluator, write_dataset

WEIGHTS = {"recons": 1.0, "kl": 1e-5, "latent": 1e-5, "contrastive": 0.1}


def test_kl_of_unit_gaussians_has_known_values():
    zero, one = torch.zeros(3, 4), torch.ones(3, 4)
    assert kl_gaussians((zero, zero), (zero, zero)).item() == pytest.approx(0.0)
    assert kl_gaussians((one, zero), (zero, zero)).item() == pytest.approx(0.5)
    # KL(N(0, e) || N(0, 1)) = 0.5 (e - 1 - 1)
    assert kl_gaussians((zero, one), (zero, zero)).item() == pytest.approx(0.5 * (math.e - 2))


def test_info_nce_rewards_matched_pairs_and_filters_duplicate_captions():
    g = torch.Generator().manual_seed(0)
    x = torch.randn(6, 8, generator=g)
    matched = info_nce(x, x, temperature=0.1)
    shuffled = info_nce(x, x.roll(1, 0), temperature=0.1)
    assert matched.item() < 0.1 < shuffled.item()
    same_caption = torch.nn.functional.normalize(torch.ones(6, 4), dim=-1)
    # every other item has the same caption: no negatives remain, nothing to push apart
    assert info_nce(x, x.roll(1, 0), same_caption).item() == pytest.approx(0.0, abs=1e-6)
    distinct = torch.eye(6)
    assert info_nce(x, x.roll(1, 0), distinct).item() == pytest.approx(shuffled.item())


def test_reconstruction_counts_only_present_values_on_valid_frames():
    batch = clip_batch(num=2)
    target = batch["motion"]
    pred = target.clone()
    pred[:, :, ~batch["present"][0]] = 100.0
    pred[-1, -5:] = 100.0
    assert masked_smooth_l1(pred, target, batch["present"], batch["frame_mask"]).item() == 0.0
    pred[0, 0, 0] += 3.0  # smooth L1 of 3 is 2.5
    expected = 2.5 / (batch["frame_mask"].sum() * batch["present"][0].sum())
    assert masked_smooth_l1(pred, target, batch["present"], batch["frame_mask"]).item() == pytest.approx(
        expected.item()
    )


def test_losses_are_finite_and_a_few_steps_reduce_them():
    torch.manual_seed(0)
    model = tiny_evaluator()
    batch = clip_batch(num=6)
    args = (batch["motion"], batch["frame_mask"], batch["present"], batch["caption"])

    def eval_loss() -> float:
        model.eval()
        with torch.no_grad():
            out = retrieval_losses(model, *args, weights=WEIGHTS, sample=False)
        model.train()
        return float(out["loss"])

    first = retrieval_losses(model, *args, weights=WEIGHTS)
    assert all(torch.isfinite(first[k]) for k in ("loss", "recons", "kl", "latent", "contrastive"))
    assert first["text_latent"].shape == first["motion_latent"].shape == (6, TINY["latent_dim"])
    before = eval_loss()
    optimizer = torch.optim.AdamW([p for p in model.parameters() if p.requires_grad], lr=3e-3)
    for _ in range(40):
        loss = retrieval_losses(model, *args, weights=WEIGHTS)["loss"]
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    after = eval_loss()
    assert after < 0.7 * before, (before, after)


def test_items_without_captions_are_left_out(fake_text):
    module = EvaluatorModule(text_backend="fake", **TINY)
    batch = clip_batch(num=4)
    batch["caption"][1] = ""
    out = module._losses(batch, sample=False)
    assert out is not None and out["text_latent"].shape[0] == 3
    batch["caption"] = [""] * 4
    assert module._losses(batch, sample=False) is None


def test_bad_hyperparameters_are_config_errors(fake_text):
    with pytest.raises(ConfigError, match="temperature"):
        EvaluatorModule(text_backend="fake", temperature=0.0, **TINY)
    with pytest.raises(ConfigError, match="threshold_selfsim"):
        EvaluatorModule(text_backend="fake", threshold_selfsim=1.5, **TINY)
    module = EvaluatorModule(text_backend="fake", **TINY)
    with pytest.raises(ConfigError, match="another size: latent_dim=32"):
        module.on_load_checkpoint({"hyper_parameters": {**module.hparams, "latent_dim": 32}})


def test_fit_logs_r_precision_installs_statistics_and_exports(tmp_path, fake_text):
    import lightning as L

    from motioncraft.data.datamodule import MotionDataModule
    from motioncraft.data.store import MotionStore
    from motioncraft.evaluation.evaluator import dataset_id, load_evaluator

    data = write_dataset(tmp_path / "data", train=8, val=33)
    L.seed_everything(0, verbose=False)
    module = EvaluatorModule(text_backend="fake", lr=1e-3, **TINY)
    datamodule = MotionDataModule(str(data), task="t2m", batch_size=16, min_frames=32, max_frames=48)
    trainer = L.Trainer(
        max_steps=2,
        accelerator="cpu",
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        num_sanity_val_steps=0,
        default_root_dir=str(tmp_path / "run"),
        callbacks=[ExportEvaluator()],
    )
    trainer.fit(module, datamodule=datamodule)
    metrics = trainer.callback_metrics
    assert {"val/top1", "val/top3", "val/mm_dist", "val/loss"} <= set(metrics)
    assert 0.0 <= float(metrics["val/top3"]) <= 1.0
    stats = MotionStore.open(data).stats
    assert torch.allclose(module.model.std, torch.as_tensor(stats.std))
    loaded = load_evaluator(tmp_path / "run" / "evaluator", dataset=data)
    assert loaded.trained_on == dataset_id(data)
    assert loaded.checksum == module.model.checksum


def test_a_small_validation_split_still_logs_the_checkpoint_metric(tmp_path, fake_text):
    """With fewer than 32 validation pairs R-Precision cannot be computed; ``val/top3`` is logged as NaN so a
    recipe's ``ModelCheckpoint(monitor="val/top3")`` (eval/mcbench) keeps working instead of crashing."""
    import lightning as L
    from lightning.pytorch.callbacks import ModelCheckpoint

    from motioncraft.data.datamodule import MotionDataModule

    data = write_dataset(tmp_path / "data", train=4, val=3)
    module = EvaluatorModule(text_backend="fake", lr=1e-3, **TINY)
    datamodule = MotionDataModule(str(data), task="t2m", batch_size=2, min_frames=32, max_frames=48)
    checkpoint = ModelCheckpoint(dirpath=tmp_path / "ckpt", monitor="val/top3", mode="max", save_top_k=1)
    trainer = L.Trainer(
        max_steps=2, accelerator="cpu", logger=False, enable_progress_bar=False, enable_model_summary=False,
        num_sanity_val_steps=0, val_check_interval=2, callbacks=[checkpoint], default_root_dir=str(tmp_path),
    )  # fmt: skip
    with pytest.warns(UserWarning, match="R-Precision skipped: 3 validation pairs"):
        trainer.fit(module, datamodule=datamodule)
    assert math.isnan(float(trainer.callback_metrics["val/top3"]))
    assert checkpoint.best_model_path


def test_core_eval_recipes_parse(tmp_path, fake_text, monkeypatch):
    from motioncraft.data.datamodule import MotionDataModule
    from motioncraft.training.lightning_cli import validate_recipe

    monkeypatch.chdir(tmp_path)  # the recipes' relative run folders
    for name in ("eval/synth", "eval/mcbench"):
        cli = validate_recipe(name, ["model.num_layers=1", "model.latent_dim=16", "model.ff_dim=32"])
        assert isinstance(cli.model, EvaluatorModule) and isinstance(cli.datamodule, MotionDataModule)
        assert cli.datamodule.task == "t2m"
        assert any(isinstance(c, ExportEvaluator) for c in cli.trainer.callbacks)
