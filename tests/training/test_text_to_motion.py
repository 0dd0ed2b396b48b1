from __future__ import annotations

import pytest
import torch

from motioncraft.errors import ConfigError
from motioncraft.motion.representation import MotionRepresentation
from motioncraft.training import cosine_with_warmup

from .conftest import clip_batch, tiny_module

#: the paper's (and 7fcffa7's) model space: absolute root, windows where they stand, x0 MSE only
PAPER = {"canonical_windows": False, "root_encoding": "absolute", "velocity_loss_weight": 0.0}


def test_tiny_model_overfits_a_handful_of_clips():
    torch.manual_seed(0)
    module = tiny_module(lr=3e-3)
    batch = clip_batch(num=4, frames=40)
    optimizer = torch.optim.Adam([p for p in module.parameters() if p.requires_grad], lr=3e-3)

    def eval_loss() -> float:
        module.eval()
        with torch.no_grad():
            losses = [module.diffusion_loss(batch, torch.Generator().manual_seed(s))["mse"] for s in range(8)]
        module.train()
        return float(torch.stack(losses).mean())

    before = eval_loss()
    module.train()
    for _ in range(400):
        loss = module.diffusion_loss(batch)["loss"]
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    after = eval_loss()
    assert after < before / 10, (before, after)


def test_loss_covers_only_the_parts_the_dataset_has():
    module = tiny_module()
    batch = clip_batch(num=2)
    none_present = dict(batch, present=torch.zeros_like(batch["present"]))
    assert module.diffusion_loss(none_present, torch.Generator().manual_seed(0))["mse"].item() == 0.0
    padded = dict(batch, frame_mask=torch.zeros_like(batch["frame_mask"]))
    assert module.diffusion_loss(padded, torch.Generator().manual_seed(0))["mse"].item() == 0.0
    assert module.diffusion_loss(batch, torch.Generator().manual_seed(0))["mse"].item() > 0.0


def test_text_dropout_drops_roughly_the_requested_share(monkeypatch):
    module = tiny_module(cond_dropout=0.5)
    seen: list[list] = []
    original = module.model.encode_text

    def spy(captions):
        seen.append(list(captions))
        return original(captions)

    monkeypatch.setattr(module.model, "encode_text", spy)
    module.train()
    batch = clip_batch(num=4)
    batch["caption"] = ["a person waves"] * 4
    for _ in range(50):
        module.diffusion_loss(batch)
    dropped = sum(c is None for row in seen for c in row) / (50 * 4)
    assert 0.35 < dropped < 0.65


def test_cosine_schedule_goes_from_one_to_the_final_ratio():
    f = cosine_with_warmup(total_steps=100, warmup_steps=10, final_ratio=0.1)
    assert f(0) == pytest.approx(0.1)
    assert f(9) == pytest.approx(1.0)
    assert f(10) == pytest.approx(1.0)
    assert f(100) == pytest.approx(0.1)
    assert f(55) == pytest.approx(0.55)


def test_bad_hyperparameters_are_config_errors():
    with pytest.raises(ConfigError, match="cond_dropout"):
        tiny_module(cond_dropout=1.5)
    with pytest.raises(ConfigError, match="min_lr"):
        tiny_module(lr=1e-4, min_lr=1e-3)
    with pytest.raises(ConfigError, match="unknown backbone size"):
        tiny_module(size="huge")


def test_checkpoint_of_another_size_is_refused_with_the_difference():
    module = tiny_module()
    other = tiny_module(
        backbone={"num_layers": 2, "part_dim": 16, "ff_dim": 32, "num_heads": 2, "moe_placement": "none"}
    )
    checkpoint = {"hyper_parameters": dict(other.hparams), "state_dict": other.state_dict()}
    with pytest.raises(ConfigError, match="num_layers"):
        module.on_load_checkpoint(checkpoint)


def _walking_batch(num: int = 2, frames: int = 40) -> dict:
    """clip_batch with a root that starts away from the origin and walks 2 cm a frame along +X."""
    batch = clip_batch(num=num, frames=frames)
    trans = torch.zeros(num, frames, 3)
    trans[..., 0] = 5.0 + 0.02 * torch.arange(frames)
    trans[..., 1] = 0.9
    batch["motion"][..., 309:312] = trans
    batch["motion"][..., 0:3] = torch.tensor([0.0, 1.0, 0.0])
    return batch


def test_canonical_velocity_training_models_steps_not_positions():
    """With identity statistics the batch is raw; the model's values are steps in the window's own frame."""
    module = tiny_module(canonical_windows=True, root_encoding="velocity")
    batch = _walking_batch()
    x0 = module.model_values(batch)
    steps = x0[..., 309:312]
    torch.testing.assert_close(steps[:, 0, [0, 2]], torch.zeros(2, 2))
    # the window faced yaw 1 rad and walked along +X: in its own frame that is a 2 cm step along
    # R_y(-1)·(1, 0, 0) = (cos 1, 0, sin 1)
    expected = torch.tensor([torch.cos(torch.tensor(1.0)), torch.sin(torch.tensor(1.0))]) * 0.02
    # float32 differences of positions near 5 m: a few ULPs of 5 m (4.8e-7 each)
    torch.testing.assert_close(steps[:, 1:, [0, 2]], expected.expand(2, 39, 2), rtol=0, atol=2e-6)
    torch.testing.assert_close(steps[..., 1], torch.full((2, 40), 0.9))
    loss = module.diffusion_loss(batch, torch.Generator().manual_seed(0))
    assert torch.isfinite(loss["loss"]) and loss["mse"] > 0


def test_paper_representation_leaves_the_batch_untouched():
    module = tiny_module(**PAPER)
    batch = _walking_batch()
    assert module.model_values(batch) is batch["motion"]


def test_velocity_loss_and_loss_weights_enter_the_loss():
    batch = clip_batch(num=2)
    plain = tiny_module(velocity_loss_weight=0.0)
    torch.manual_seed(0)
    weighted = tiny_module(velocity_loss_weight=2.0, loss_weights={"trans": 10.0})
    weighted.load_state_dict(plain.state_dict())
    a = plain.diffusion_loss(batch, torch.Generator().manual_seed(3))
    b = weighted.diffusion_loss(batch, torch.Generator().manual_seed(3))
    assert "vel" not in a and b["vel"] > 0
    assert float(b["loss"]) == pytest.approx(float(b["mse"] + 2.0 * b["vel"] + 0.01 * b["aux"]), rel=1e-5)
    assert float(b["mse"]) != pytest.approx(float(a["mse"]))  # the weights changed the MSE's mean
    with pytest.raises(ConfigError, match="unknown loss weight name"):
        tiny_module(loss_weights={"tail": 2.0})
    with pytest.raises(ConfigError, match="velocity_loss_weight"):
        tiny_module(velocity_loss_weight=-1.0)


def test_the_velocity_loss_can_be_limited_to_low_noise_rows(monkeypatch):
    batch = clip_batch(num=4)
    ungated = tiny_module(velocity_loss_weight=1.0, velocity_loss_max_t=None)
    gated = tiny_module(velocity_loss_weight=1.0, velocity_loss_max_t=500)
    gated.load_state_dict(ungated.state_dict())
    # timesteps 100 and 900 for two rows each: the gated loss keeps the two low-noise rows, weighted by their share
    monkeypatch.setattr(torch, "randint", lambda *a, **k: torch.tensor([100, 900, 100, 900]))
    a = ungated.diffusion_loss(batch, torch.Generator().manual_seed(3))
    b = gated.diffusion_loss(batch, torch.Generator().manual_seed(3))
    assert float(b["mse"]) == pytest.approx(float(a["mse"]))
    low = {k: v[[0, 2]] if isinstance(v, torch.Tensor) else [v[0], v[2]] for k, v in batch.items()}
    monkeypatch.setattr(torch, "randint", lambda *a, **k: torch.tensor([100, 100]))
    only_low = ungated.diffusion_loss(low, torch.Generator().manual_seed(3))
    assert 0 < float(b["vel"]) < float(a["vel"])
    assert float(b["vel"]) == pytest.approx(0.5 * float(only_low["vel"]), rel=0.3)
    for bad in (0, 1001, 2.5):
        with pytest.raises(ConfigError, match="velocity_loss_max_t"):
            tiny_module(velocity_loss_max_t=bad)


def test_the_acceleration_loss_enters_the_loss_on_the_velocity_losss_rows(monkeypatch):
    batch = clip_batch(num=4)
    plain = tiny_module(velocity_loss_weight=1.0)
    accel = tiny_module(velocity_loss_weight=1.0, acceleration_loss_weight=2.0)
    accel.load_state_dict(plain.state_dict())
    monkeypatch.setattr(torch, "randint", lambda *a, **k: torch.tensor([100, 900, 100, 900]))
    a = plain.diffusion_loss(batch, torch.Generator().manual_seed(3))
    b = accel.diffusion_loss(batch, torch.Generator().manual_seed(3))
    assert "acc" not in a and float(b["acc"]) > 0
    assert float(b["vel"]) == pytest.approx(float(a["vel"]))
    assert float(b["loss"]) == pytest.approx(float(a["loss"] + 2.0 * b["acc"]), rel=1e-5)
    # above velocity_loss_max_t (500) a row adds nothing to it
    monkeypatch.setattr(torch, "randint", lambda *a, **k: torch.tensor([900, 900, 900, 900]))
    assert float(accel.diffusion_loss(batch, torch.Generator().manual_seed(3))["acc"]) == 0.0
    for bad in (-1.0, True, float("nan")):
        with pytest.raises(ConfigError, match="acceleration_loss_weight"):
            tiny_module(acceleration_loss_weight=bad)


def test_snr_weighting_counts_the_low_noise_rows_more(monkeypatch):
    import motioncraft.training.text_to_motion as t2m

    batch = clip_batch(num=2)
    plain = tiny_module(velocity_loss_weight=0.0)
    weighted = tiny_module(velocity_loss_weight=0.0, snr_weight_max=5.0)
    weighted.load_state_dict(plain.state_dict())
    seen = []
    real_loss = t2m.x0_loss
    monkeypatch.setattr(t2m, "x0_loss", lambda *a: seen.append(a[5]) or real_loss(*a))
    # SNR at t = 10 is ≈ 455 (clamped to 5), at t = 900 ≈ 0.0001 (clamped to 1)
    monkeypatch.setattr(torch, "randint", lambda *a, **k: torch.tensor([10, 900]))
    a = float(plain.diffusion_loss(batch, torch.Generator().manual_seed(3))["mse"])
    b = float(weighted.diffusion_loss(batch, torch.Generator().manual_seed(3))["mse"])
    assert seen[0] is None and seen[1].tolist() == pytest.approx([5.0, 1.0])
    assert b != pytest.approx(a)
    assert weighted._row_weights(torch.tensor([0, 60, 999])).tolist() == pytest.approx([5.0, 5.0, 1.0])
    for bad in (0.5, True, "5"):
        with pytest.raises(ConfigError, match="snr_weight_max"):
            tiny_module(snr_weight_max=bad)


def test_exported_config_records_the_representation_and_reloads_it():
    from motioncraft.models.text_to_motion import TextToMotionModel

    module = tiny_module(canonical_windows=True, root_encoding="velocity")
    config = module.model.config()
    assert config["representation"] == {"canonical": True, "root": "velocity"}
    rebuilt = TextToMotionModel.from_config(config)
    assert rebuilt.representation == module.model.representation
    # bundles written before the representation existed have no such key: identity
    old = {k: v for k, v in config.items() if k != "representation"}
    assert TextToMotionModel.from_config(old).representation.is_identity
    assert "representation" not in tiny_module(**PAPER).model.config()


def test_defaults_are_the_measured_best_representation_and_loss():
    # benchmarks/RESULTS.md, "Motion that looks right": canonical windows + root velocity + velocity loss
    module = tiny_module()
    assert module.model.representation == MotionRepresentation(canonical=True, root="velocity")
    assert module.hparams.velocity_loss_weight == 1.0
    assert module.hparams.velocity_loss_max_t == 500  # "The velocity loss where the noise is low"
    # "The root that bobbed": the root translation's frame differences weigh 10x, the rest 1
    weights = module.velocity_weights
    assert weights is not None and set(weights[309:312].tolist()) == {10.0} and weights.sum() == 319 + 30
    assert tiny_module(velocity_loss_weights={}).velocity_weights is None


def test_a_sequence_without_caption_trains_as_an_unconditional_row(monkeypatch):
    # on 7fcffa7 the dataset's "" reached the text backend: "caption 1 is empty"
    module = tiny_module()
    seen: list[list] = []
    original = module.model.encode_text
    monkeypatch.setattr(module.model, "encode_text", lambda captions: seen.append(list(captions)) or original(captions))
    batch = clip_batch(num=3)
    batch["caption"] = ["a person waves", "", "  "]
    out = module.diffusion_loss(batch, torch.Generator().manual_seed(0))
    assert torch.isfinite(out["loss"]) and seen == [["a person waves", None, None]]
    out["loss"].backward()


def test_checkpoint_written_before_the_rename_still_loads(tmp_path):
    """LightningCLI records the class in the checkpoint's hparams (``_class_path``); before the rename it was
    ``motioncraft.training.TextToMotion``, and such checkpoints load as :class:`TextToMotionTraining`."""
    import lightning

    from motioncraft.training import TextToMotionTraining

    torch.manual_seed(0)
    module = tiny_module()
    hparams = {
        "_class_path": "motioncraft.training.TextToMotion",
        "_instantiator": "lightning.pytorch.cli.instantiate_module",
        **dict(module.hparams),
    }
    path = tmp_path / "old.ckpt"
    torch.save(
        {
            "state_dict": module.state_dict(),
            "hyper_parameters": hparams,
            "pytorch-lightning_version": lightning.__version__,
        },
        path,
    )
    with pytest.warns(DeprecationWarning, match="TextToMotion was renamed .*TextToMotionTraining"):
        loaded = TextToMotionTraining.load_from_checkpoint(path, weights_only=False)
    assert type(loaded) is TextToMotionTraining
    for name, value in module.state_dict().items():
        torch.testing.assert_close(loaded.state_dict()[name], value, rtol=0, atol=0, msg=name)
    with pytest.raises(AttributeError, match="TextToMotionNever"):
        import motioncraft.training

        motioncraft.training.TextToMotionNever  # noqa: B018


def test_a_size_that_is_not_one_of_the_named_ones_is_a_one_line_recipe_error(tmp_path):
    from typing import get_args

    from motioncraft.models.config import SIZES, SizeName
    from motioncraft.training.lightning_cli import validate_recipe

    assert set(get_args(SizeName)) == set(SIZES)
    with pytest.raises(ConfigError) as info:
        validate_recipe("t2m/tiny-synth", [f"trainer.default_root_dir={tmp_path}", "model.size=huge"])
    message = str(info.value)
    assert "\n" not in message and "size" in message and "huge" in message and "small-deep" in message


def test_the_foot_contact_loss_prices_planted_feet_that_move():
    from motioncraft.diffusion.losses import foot_contact_loss

    feet = torch.zeros(1, 4, 2, 3)
    feet[0, :, 0, 0] = torch.tensor([0.0, 0.01, 0.02, 0.03])  # joint 0 slides 1 cm a frame: 0.3 m/s at 30 fps
    planted = torch.tensor([[[True, True]] * 4])
    assert float(foot_contact_loss(feet, planted)) == pytest.approx(0.09 / 2, rel=1e-5)  # half the joints slide
    swinging = torch.tensor([[[False, True]] * 4])
    assert float(foot_contact_loss(feet, swinging)) == 0.0  # a foot in the air may move
    frame_mask = torch.tensor([[True, True, False, False]])
    assert float(foot_contact_loss(feet, planted, frame_mask)) == pytest.approx(0.09 / 2, rel=1e-5)


def test_the_foot_contact_term_enters_the_loss_and_trains_the_network():
    batch = clip_batch(num=2)
    batch["motion"].zero_()  # the rest pose standing still: every foot joint planted on the floor
    plain = tiny_module()
    footed = tiny_module(foot_contact_loss_weight=3.0)
    footed.load_state_dict(plain.state_dict())
    a = plain.diffusion_loss(batch, torch.Generator().manual_seed(3))
    b = footed.diffusion_loss(batch, torch.Generator().manual_seed(3))
    assert "foot" not in a and float(b["foot"]) > 0  # the untrained prediction moves the planted feet
    expected = b["mse"] + 1.0 * b["vel"] + 0.01 * b["aux"] + 3.0 * b["foot"]
    assert float(b["loss"]) == pytest.approx(float(expected), rel=1e-5)
    b["foot"].backward()
    grads = [p.grad for p in footed.model.backbone.parameters() if p.grad is not None]
    assert grads and any(float(g.abs().sum()) > 0 for g in grads)
    with pytest.raises(ConfigError, match="foot_contact_loss_weight"):
        tiny_module(foot_contact_loss_weight=-1.0)


@pytest.mark.parametrize("zero", [False, True])
def test_zero_mean_steps_reach_the_model_statistics(tiny_dataset, tmp_path, zero):
    from motioncraft.data.datamodule import MotionDataModule

    from .conftest import quick_trainer

    module = tiny_module(zero_mean_steps=zero)
    data = MotionDataModule(str(tiny_dataset), task="t2m", batch_size=2, min_frames=8, max_frames=32)
    quick_trainer(tmp_path, 1, []).fit(module, datamodule=data)
    steps = module.model.mean[[309, 311]]
    assert bool((steps == 0).all()) is zero
    assert module.hparams.zero_mean_steps is zero


def test_root_height_std_reaches_the_model_statistics(tiny_dataset, tmp_path):
    from motioncraft.data.datamodule import MotionDataModule

    from .conftest import quick_trainer

    plain = tiny_module(loss_weights={"trans": 2.0})
    module = tiny_module(loss_weights={"trans": 2.0}, root_height_std=0.025)
    data = MotionDataModule(str(tiny_dataset), task="t2m", batch_size=2, min_frames=8, max_frames=32)
    quick_trainer(tmp_path / "a", 1, []).fit(plain, datamodule=data)
    from motioncraft.checkpoints import read_bundle_config
    from motioncraft.training import ExportModel

    trainer = quick_trainer(tmp_path / "b", 1, [ExportModel(str(tmp_path / "model"))])
    trainer.fit(module, datamodule=data)
    measured = float(plain.model.std[310])
    assert float(module.model.std[310]) == pytest.approx(0.025) and measured != pytest.approx(0.025)
    # the height's loss terms are scaled by (0.025 / measured)^2: a centimetre of height costs what it did
    scale = (0.025 / measured) ** 2
    assert float(module.loss_weights[310]) == pytest.approx(2.0 * scale)
    assert float(module.velocity_weights[310]) == pytest.approx(float(plain.velocity_weights[310]) * scale)
    others = [i for i in range(322) if i != 310]
    assert torch.equal(module.loss_weights[others], plain.loss_weights[others])
    # the bundle records the scale for the branches trained on it
    assert read_bundle_config(tmp_path / "model")[1]["training"]["height_loss_scale"] == pytest.approx(scale)
    # scaling again (a resumed fit runs setup, then restores the checkpoint's scale) gives the same weights
    before = module.loss_weights.clone()
    module._scale_height_loss(scale)
    assert torch.equal(module.loss_weights, before)
    # a resumed run scales them the same (the checkpoint carries the scale)
    path = tmp_path / "c.ckpt"
    trainer.save_checkpoint(path)
    from motioncraft.training import TextToMotionTraining

    resumed = TextToMotionTraining.load_from_checkpoint(path)
    assert torch.equal(resumed.loss_weights, module.loss_weights)
    assert torch.equal(resumed.velocity_weights, module.velocity_weights)
    for bad in (0.0, -0.1, "0.03", True):
        with pytest.raises(ConfigError, match="root_height_std"):
            tiny_module(root_height_std=bad)


def test_velocity_loss_weights_enter_the_velocity_term():
    batch = clip_batch(num=2)
    plain = tiny_module(velocity_loss_weight=1.0, velocity_loss_max_t=None, velocity_loss_weights={})
    weighted = tiny_module(velocity_loss_weight=1.0, velocity_loss_max_t=None, velocity_loss_weights={"trans": 50.0})
    weighted.load_state_dict(plain.state_dict())
    a = plain.diffusion_loss(batch, torch.Generator().manual_seed(3))
    b = weighted.diffusion_loss(batch, torch.Generator().manual_seed(3))
    assert float(b["mse"]) == pytest.approx(float(a["mse"]))
    assert float(b["vel"]) > float(a["vel"])
    with pytest.raises(ConfigError, match="unknown loss weight name"):
        tiny_module(velocity_loss_weights={"tail": 2.0})


def test_v_prediction_trains_on_the_x0_loss_and_travels_with_the_exported_model():
    from motioncraft.models.text_to_motion import TextToMotionModel

    torch.manual_seed(0)
    module = tiny_module(lr=3e-3, prediction="v")
    assert module.model.config()["prediction"] == {
        "type": "v",
        "schedule": {"num_steps": 1000, "beta_start": 1e-4, "beta_end": 0.02},
    }
    assert TextToMotionModel.from_config(module.model.config()).prediction.kind == "v"
    batch = clip_batch(num=4, frames=40)
    optimizer = torch.optim.Adam([p for p in module.parameters() if p.requires_grad], lr=3e-3)

    def eval_loss() -> float:
        with torch.no_grad():
            return float(
                torch.stack(
                    [module.diffusion_loss(batch, torch.Generator().manual_seed(s))["mse"] for s in range(8)]
                ).mean()
            )

    before = eval_loss()
    for _ in range(300):
        loss = module.diffusion_loss(batch)["loss"]
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    # the untrained readout already passes x_t through at low noise, so it starts nearer than an x0 output
    assert eval_loss() < before / 3
    with pytest.raises(ConfigError, match="prediction type 'eps'"):
        tiny_module(prediction="eps")
