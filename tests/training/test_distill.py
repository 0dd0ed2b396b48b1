"""Consistency distillation: the target, what trains, checkpoints, the exported bundle, branches re-attached."""

from __future__ import annotations

import json
from pathlib import Path

import lightning as L
import pytest
import torch

from motioncraft.checkpoints import read_bundle_config, save_branch, save_model, state_fingerprint
from motioncraft.data.datamodule import MotionDataModule
from motioncraft.diffusion.guidance import motioncraft_guidance_schedule
from motioncraft.errors import ConfigError, InputFileError
from motioncraft.generation.pipeline import MotionCraft
from motioncraft.models.control_branch import ControlBranch
from motioncraft.motion.layout import FRAME_DIM
from motioncraft.plugins.registry import Registry
from motioncraft.testing.models import TINY_ENCODER, tiny_base_model
from motioncraft.training import ConsistencyDistillation, ExportModel
from motioncraft.training.lightning_cli import validate_recipe

from .conftest import clip_batch, quick_trainer, write_dataset


@pytest.fixture(scope="module")
def teacher(tmp_path_factory) -> Path:
    model = tiny_base_model(seed=3)
    model.set_statistics(torch.linspace(-0.1, 0.1, FRAME_DIM), torch.linspace(0.5, 1.5, FRAME_DIM))
    folder = tmp_path_factory.mktemp("teacher") / "model"
    return save_model(model, folder, extra={"diffusion": {"num_steps": 1000, "beta_start": 1e-4, "beta_end": 0.02}})


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    return write_dataset(tmp_path_factory.mktemp("data") / "tiny")


def batch(frames: int = 40) -> dict:
    b = clip_batch(num=4, frames=frames)
    b["caption"][3] = ""  # a captionless row
    return b


def test_the_target_is_the_ema_students_prediction_after_one_guided_ddim_step(teacher):
    mod = ConsistencyDistillation(str(teacher)).eval()
    b = batch()
    x0 = mod.model_values(b)
    n = torch.tensor([1, 7, 30, 49])
    g = torch.Generator().manual_seed(0)
    x_t = mod.diffusion.q_sample(x0, mod.grid[n], torch.randn(x0.shape, generator=g))
    captions: list[str | None] = [*b["caption"][:3], None]
    target, t = mod.consistency_target(x_t, n, captions, b["frame_mask"])
    assert t.tolist() == [20, 140, 600, 980]

    # by hand: guided teacher x0 (null for the captionless row), a DDIM step to s, the EMA student there
    tm, d = mod.teacher, mod.diffusion
    cond = tm(x_t, t, tm.encode_text(captions), b["frame_mask"])
    null = tm(x_t, t, tm.encode_text([None] * 4), b["frame_mask"])
    w = motioncraft_guidance_schedule(1000)(t).view(-1, 1, 1)
    guided = torch.where(torch.tensor([1, 1, 1, 0], dtype=torch.bool).view(-1, 1, 1), null + w * (cond - null), null)
    guided = guided.masked_fill(~tm.present, 0.0)
    s = t - 20
    a_t, a_s = d.alphas_cumprod[t].float().view(-1, 1, 1), d.alphas_cumprod[s].float().view(-1, 1, 1)
    eps = (x_t - a_t.sqrt() * guided) / (1 - a_t).sqrt()
    x_s = a_s.sqrt() * guided + (1 - a_s).sqrt() * eps
    ema = mod.ema(x_s, s, mod.ema.encode_text(captions), b["frame_mask"]).masked_fill(~tm.present, 0.0)
    # float32 sums in another order (batched vs. separate passes): a few ulps of values of order 1
    torch.testing.assert_close(target[1:], ema[1:], rtol=1e-4, atol=1e-4)
    # the grid's first point is the boundary: the teacher's guided prediction itself
    torch.testing.assert_close(target[:1], guided[:1], rtol=1e-4, atol=1e-4)


def test_a_constant_text_guidance_weight_is_distilled_as_given(teacher):
    mod = ConsistencyDistillation(str(teacher), text_guidance=2.0)
    assert mod.text_weight(torch.tensor([0, 500, 980])).tolist() == [2.0, 2.0, 2.0]
    schedule = ConsistencyDistillation(str(teacher)).text_weight(torch.tensor([0, 1000]))
    assert schedule.tolist() == pytest.approx([1.0, 7.5])


def fit(mod: ConsistencyDistillation, dataset: Path, root: Path, steps: int = 3) -> L.Trainer:
    trainer = quick_trainer(root, steps, [ExportModel()])
    trainer.fit(mod, datamodule=MotionDataModule(str(dataset), task="t2m", batch_size=4, max_frames=48))
    return trainer


@pytest.fixture(scope="module")
def distilled(teacher, dataset, tmp_path_factory) -> tuple[ConsistencyDistillation, dict, Path]:
    mod = ConsistencyDistillation(str(teacher), steps=3, lr=1e-3, min_lr=1e-4, fresh_noise=0.4)
    before = {k: v.clone() for k, v in mod.state_dict().items()}
    root = tmp_path_factory.mktemp("distill")
    fit(mod, dataset, root)
    return mod, before, root / "model"


def test_fit_trains_the_student_moves_the_ema_toward_it_and_leaves_the_teacher(distilled):
    mod, before, _ = distilled
    after = mod.state_dict()
    teacher_keys = [k for k in after if k.startswith("teacher.")]
    assert teacher_keys and all(torch.equal(after[k], before[k]) for k in teacher_keys)
    weight = "backbone.decoder.weight"
    student, ema, start = after[f"model.{weight}"], after[f"ema.{weight}"], before[f"model.{weight}"]
    assert not torch.equal(student, start)
    # the EMA moved from the start toward the student, but not all the way (decay 0.95 over 3 steps)
    assert 0 < (ema - start).norm() < (student - start).norm()
    assert not mod.teacher.training and not mod.ema.training and mod.model.training


def test_the_exported_student_records_its_sampler_and_its_teacher(distilled, teacher):
    mod, _, bundle = distilled
    _, config = read_bundle_config(bundle)
    teacher_id = state_fingerprint(mod.teacher.backbone)
    assert config["distilled"] == {
        "method": "consistency",
        "sampler": "consistency",
        "steps": 3,
        "fresh_noise": 0.4,
        "ends_at_zero": True,
        "grid": 50,
        "text_guidance": "1 + 6.5 t/T",
        "teacher": {"path": str(teacher), "backbone_id": teacher_id},
        "compatible_backbone_ids": [teacher_id],
    }
    assert config["diffusion"] == {"num_steps": 1000, "beta_start": 1e-4, "beta_end": 0.02}
    assert config["backbone_id"] != teacher_id


def test_generation_defaults_to_the_students_sampler_with_one_pass_per_step(distilled, monkeypatch):
    _, _, bundle = distilled
    mc = MotionCraft.load(bundle, device="cpu")
    assert mc.sampling == ("consistency", 3) and mc.text_guidance_baked
    assert mc.sampler_options == {"fresh_noise": 0.4, "ends_at_zero": True}
    sampler = mc._sampler("consistency", 3)  # the recorded options reach the sampler
    assert sampler.fresh_noise == 0.4 and sampler.schedule.model_timesteps(torch.tensor([0, 1, 2])).tolist() == [
        0,
        480,
        980,
    ]
    assert mc.resolve_sampling(None, None) == ("consistency", 3)
    assert mc.resolve_sampling(None, 2) == ("consistency", 2)
    assert mc.resolve_sampling("ddim", None) == ("ddim", 50)
    from motioncraft.evaluation.runner import PipelineGenerator

    evaluated = PipelineGenerator(mc)  # `motioncraft eval` without --sampler/--steps
    assert (evaluated.sampler, evaluated.steps) == ("consistency", 3)
    rows: list[int] = []
    forward = type(mc.controlled).forward

    def counting(self, x_t, *args, **kwargs):
        rows.append(x_t.shape[0])
        return forward(self, x_t, *args, **kwargs)

    monkeypatch.setattr(type(mc.controlled), "forward", counting)
    motion = mc.generate("a person waves", seconds=1.0, seed=0)
    assert motion.meta["sampler"] == "consistency" and motion.meta["steps"] == 3
    # text guidance was distilled in: three calls of one row each, no null pass
    assert rows == [1, 1, 1]


def test_a_branch_trained_on_the_teacher_reattaches_to_the_student(distilled, teacher, tmp_path):
    from motioncraft.checkpoints import load_model

    mod, _, bundle = distilled
    registry = Registry.discover()
    spec = registry.specs()["speech"]
    base = load_model(teacher)
    branch = ControlBranch.for_modality(base.backbone, spec, cond_dim=8, encoder_options=dict(TINY_ENCODER))
    record = next(r for r in registry.records if r.name == "speech")
    folder = save_branch(
        branch,
        tmp_path / "branch",
        modality="speech",
        plugin_distribution=record.distribution,
        plugin_version=record.version,
        backbone_id=state_fingerprint(base.backbone),
        config={},
    )
    mc = MotionCraft.load(bundle, [folder], device="cpu", registry=registry)
    assert list(mc.branches) == ["speech"]
    # a backbone that is neither the branch's nor its student is still refused
    other = save_model(tiny_base_model(seed=9), tmp_path / "other")
    with pytest.raises(ConfigError, match="branch was trained on backbone"):
        MotionCraft.load(other, [folder], device="cpu", registry=registry)


def test_checkpoints_leave_out_the_teacher_and_restore_it(distilled, teacher, tmp_path):
    mod, _, _ = distilled
    checkpoint = {"state_dict": {k: v.clone() for k, v in mod.state_dict().items()}}
    mod.on_save_checkpoint(checkpoint)
    assert not any(k.startswith("teacher.") for k in checkpoint["state_dict"])
    assert any(k.startswith("ema.") for k in checkpoint["state_dict"])
    fresh = ConsistencyDistillation(str(teacher))
    fresh.on_load_checkpoint(checkpoint)
    fresh.load_state_dict(checkpoint["state_dict"])
    assert torch.equal(fresh.ema.backbone.decoder.weight, mod.ema.backbone.decoder.weight)
    other = save_model(tiny_base_model(seed=11), tmp_path / "other-teacher")
    with pytest.raises(ConfigError, match="distilled from backbone"):
        ConsistencyDistillation(str(other)).on_load_checkpoint(checkpoint)


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"steps": 0}, "steps must be an integer between 1 and 50"),
        ({"steps": 51}, "steps must be an integer between 1 and 50"),
        ({"ema_decay": 1.0}, "ema_decay must be in"),
        ({"cond_dropout": 1.0}, "cond_dropout must be in"),
        ({"text_guidance": -1.0}, "text_guidance must be >= 0"),
        ({"velocity_loss_weight": -1.0}, "velocity_loss_weight must be >= 0"),
        ({"lr": 1e-5, "min_lr": 1e-4}, "min_lr <= lr"),
        ({"fresh_noise": 1.5}, r"fresh_noise must be a fraction in \[0, 1\]"),
    ],
)
def test_bad_settings_are_config_errors(teacher, kwargs, fragment):
    with pytest.raises(ConfigError, match=fragment):
        ConsistencyDistillation(str(teacher), **kwargs)


def test_a_missing_teacher_names_the_folder(tmp_path):
    with pytest.raises(InputFileError) as info:
        ConsistencyDistillation(str(tmp_path / "nowhere"))
    assert "nowhere" in str(info.value)


def test_the_shipped_recipe_validates_against_a_teacher(teacher, dataset, tmp_path):
    cli = validate_recipe(
        "distill/consistency-synth",
        [f"model.teacher={teacher}", f"data.data_dir={dataset}", f"trainer.default_root_dir={tmp_path}"],
    )
    assert isinstance(cli.model, ConsistencyDistillation)
    assert cli.model.hparams.steps == 4 and cli.trainer.max_steps > 0
    assert json.loads(json.dumps(cli.model.bundle_extra()))["distilled"]["sampler"] == "consistency"


def test_the_generate_command_uses_and_records_the_students_sampler(distilled, tmp_path):
    from motioncraft.cli.generate import main as generate

    _, _, bundle = distilled
    out = tmp_path / "out"
    generate(["--model", str(bundle), "--text", "a person waves", "--seconds", "1", "--no-progress", "--out", str(out)])
    record = json.loads((out / "motion.json").read_text())
    assert (record["sampler"], record["steps"]) == ("consistency", 3)


def test_the_loss_adds_the_velocity_term_between_prediction_and_target(teacher, monkeypatch):
    b = batch()
    plain = ConsistencyDistillation(str(teacher), velocity_loss_weight=0.0).eval()
    smooth = ConsistencyDistillation(str(teacher), velocity_loss_weight=2.0).eval()
    a = plain.diffusion_loss(b, torch.Generator().manual_seed(1))
    c = smooth.diffusion_loss(b, torch.Generator().manual_seed(1))
    assert "vel" not in a and float(c["vel"]) > 0
    assert float(c["mse"]) == pytest.approx(float(a["mse"]), rel=1e-5)
    assert float(c["loss"]) == pytest.approx(float(c["mse"] + 0.01 * c["aux"] + 2.0 * c["vel"]), rel=1e-5)


def test_a_teachers_height_loss_scale_prices_the_students_height_and_is_passed_on(teacher, tmp_path):
    from motioncraft.checkpoints import load_model

    scaled = save_model(load_model(teacher), tmp_path / "teacher", extra={"training": {"height_loss_scale": 0.25}})
    plain, mod = ConsistencyDistillation(str(teacher)), ConsistencyDistillation(str(scaled))
    assert plain.loss_weights is None and plain.height_loss_scale == 1.0
    assert mod.height_loss_scale == 0.25 and float(mod.loss_weights[310]) == 0.25
    assert float(mod.loss_weights.sum()) == pytest.approx(321.25)
