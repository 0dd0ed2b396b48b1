"""ControlBranch: built from a backbone, zero-initialised links, condition alignment (M_c), scale, multi-branch sum."""

from __future__ import annotations

import warnings

import pytest
import torch

from motioncraft.errors import ConfigError
from motioncraft.models import BackboneConfig
from motioncraft.models.control_branch import (
    ConditionLengthWarning,
    ControlBranch,
    MultiControlBranch,
    condition_position_mask,
    expected_condition_frames,
)
from motioncraft.models.text_to_motion import TextToMotionModel
from motioncraft.plugins.registry import Registry
from motioncraft.testing.models import TINY_BACKBONE, TINY_ENCODER, TINY_TEXT, randomize

BACKBONE, TEXT, ENCODER = dict(TINY_BACKBONE), dict(TINY_TEXT), dict(TINY_ENCODER)
SPECS = Registry.discover().specs()


@pytest.fixture(scope="module")
def base() -> TextToMotionModel:
    torch.manual_seed(0)
    return randomize(TextToMotionModel(BackboneConfig.named("tiny", **BACKBONE), TEXT)).eval()


def make_branch(base: TextToMotionModel, name: str = "speech", **kwargs) -> ControlBranch:
    kwargs.setdefault("cond_dim", 8)
    kwargs.setdefault("encoder_options", ENCODER)
    return ControlBranch.for_modality(base.backbone, SPECS[name], **kwargs).eval()


def tokens(base: TextToMotionModel, batch: int = 2, frames: int = 12, seed: int = 0):
    gen = torch.Generator().manual_seed(seed)
    x_t = torch.randn(batch, frames, 322, generator=gen)
    return base.backbone.embed(x_t, torch.tensor([5, 600][:batch] + [100] * max(0, batch - 2)))


def features(name: str, batch: int, length: int, seed: int = 1) -> torch.Tensor:
    return torch.randn(batch, length, SPECS[name].feature_dim, generator=torch.Generator().manual_seed(seed))


def test_branch_copies_the_first_k_blocks_with_their_weights(base):
    branch = make_branch(base, num_blocks=1)
    assert branch.num_blocks == 1
    own, source = branch.blocks[0].state_dict(), base.backbone.blocks[0].state_dict()
    assert own.keys() == source.keys()
    for key in own:
        assert torch.equal(own[key], source[key]), key
        assert own[key].data_ptr() != source[key].data_ptr(), f"{key} shares storage with the backbone"
    with torch.no_grad():
        next(branch.blocks[0].parameters()).add_(1.0)
    assert not torch.equal(next(branch.blocks[0].parameters()), next(base.backbone.blocks[0].parameters()))
    assert make_branch(base, "speech").num_blocks == min(SPECS["speech"].branch.num_blocks, BACKBONE["num_layers"])


@pytest.mark.parametrize("name", sorted(SPECS))
def test_untrained_branch_gives_exactly_zero_residuals(base, name):
    spec = SPECS[name]
    branch = make_branch(base, name, num_blocks=2)
    assert not branch.cond_proj.weight.any() and not branch.cond_proj.bias.any()
    assert all(not p.any() for z in branch.zero_projs for p in z.parameters())
    h, t_emb = tokens(base)
    residuals = branch(h, t_emb, features(name, 2, 12))
    assert len(residuals) == 2
    assert all(r.shape == h.shape and torch.equal(r, torch.zeros_like(r)) for r in residuals)
    assert branch.feature_rate == spec.feature_rate and branch.modality == name


def test_sizes_are_checked(base):
    with pytest.raises(ConfigError, match="num_blocks"):
        make_branch(base, num_blocks=3)
    with pytest.raises(ConfigError, match="num_blocks"):
        make_branch(base, num_blocks=0)
    encoder = SPECS["speech"].load_encoder_class()(feature_dim=2, out_dim=8, **ENCODER)
    with pytest.raises(ConfigError, match="cond_dim=4 differs"):
        ControlBranch.from_backbone(base.backbone, encoder, 1, cond_dim=4)
    assert ControlBranch.from_backbone(base.backbone, encoder, 1).cond_dim == 8


def test_position_mask_aligns_condition_frames_to_motion_frames():
    # same rate: frame f <- condition frame f; missing frames at the end are 0
    m = condition_position_mask(None, 3, 5, 30.0, 30.0)
    assert m.tolist() == [[True, True, True, False, False]]
    # the condition's own validity mask carries over
    mask = torch.tensor([[True, False, True, True, True, True]])
    assert condition_position_mask(mask, 6, 4, 30.0, 30.0).tolist() == [[True, False, True, True]]
    # twice the motion rate: motion frame f <- condition frame floor(2 f + 1/2) = 2 f
    mask = torch.tensor([[True, True, False, True, True, True]])
    assert condition_position_mask(mask, 6, 4, 60.0, 30.0).tolist() == [[True, False, True, False]]
    # half the motion rate: f <- floor(f / 2 + 1/2) = 0, 1, 1, 2, 2
    assert condition_position_mask(None, 2, 5, 15.0, 30.0).tolist() == [[True, True, True, False, False]]
    assert expected_condition_frames(64, 30.0) == 64 and expected_condition_frames(5, 15.0) == 3


def test_short_condition_leaves_the_last_frames_without_control_and_warns(base):
    branch = randomize(make_branch(base), seed=3)
    with pytest.warns(ConditionLengthWarning, match="last 4 motion frames get no speech control"):
        cond, m_c = branch.condition(features("speech", 2, 8), None, 12)
    assert cond.shape == (2, 12, 12, BACKBONE["part_dim"])
    assert m_c[:, :8].all() and not m_c[:, 8:].any()
    assert torch.equal(cond[:, 8:], torch.zeros_like(cond[:, 8:]))
    assert cond[:, :8].abs().amax(dim=(2, 3)).gt(0).all()


def test_long_condition_is_cropped_and_warns(base):
    branch = randomize(make_branch(base), seed=3)
    h, t_emb = tokens(base)
    with pytest.warns(ConditionLengthWarning, match="cropped"):
        residuals = branch(h, t_emb, features("speech", 2, 20))
    assert all(r.shape == h.shape for r in residuals)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        branch(h, t_emb, features("speech", 2, 12))  # exact length: silent


def test_masked_condition_frames_have_no_influence(base):
    branch = randomize(make_branch(base), seed=4)
    h, t_emb = tokens(base)
    feats = features("speech", 2, 12)
    mask = torch.ones(2, 12, dtype=torch.bool)
    mask[0, 7:] = False
    changed = feats.clone()
    changed[0, 7:] = 100.0
    a, b = branch(h, t_emb, feats, mask), branch(h, t_emb, changed, mask)
    assert all(torch.equal(x, y) for x, y in zip(a, b, strict=True))
    cond, m_c = branch.condition(feats, mask, 12)
    assert not m_c[0, 7:].any() and torch.equal(cond[0, 7:], torch.zeros_like(cond[0, 7:]))
    unmasked = branch(h, t_emb, changed)
    assert not torch.allclose(unmasked[0], a[0])


def test_scale_multiplies_the_residuals(base):
    branch = randomize(make_branch(base), seed=5)
    h, t_emb = tokens(base)
    feats = features("speech", 2, 12)
    one = branch(h, t_emb, feats, scale=1.0)
    branch.scale = 2.0
    two = branch(h, t_emb, feats)
    assert any(r.abs().max() > 0 for r in one)
    for a, b in zip(one, two, strict=True):
        torch.testing.assert_close(b, 2 * a)


def test_inactive_rows_get_zero_residuals(base):
    branch = randomize(make_branch(base), seed=6)
    h, t_emb = tokens(base, batch=3)
    feats = features("speech", 3, 12)
    full = branch(h, t_emb, feats)
    part = branch(h, t_emb, feats, active=torch.tensor([True, False, True]))
    for a, b in zip(full, part, strict=True):
        assert torch.equal(b[1], torch.zeros_like(b[1]))
        torch.testing.assert_close(b[[0, 2]], a[[0, 2]])
    assert branch(h, t_emb, feats, active=torch.zeros(3, dtype=torch.bool)) == []


def test_multi_branch_sums_residuals_and_skips_zero_scales(base):
    speech = randomize(make_branch(base, "speech", num_blocks=1), seed=7)
    music = randomize(make_branch(base, "music", num_blocks=2), seed=8)
    multi = MultiControlBranch({"speech": speech, "music": music})
    h, t_emb = tokens(base)
    conds = {"speech": features("speech", 2, 12), "music": (features("music", 2, 12), None)}
    total = multi(h, t_emb, conds)
    s, m = speech(h, t_emb, conds["speech"]), music(h, t_emb, conds["music"][0])
    assert len(total) == 2
    torch.testing.assert_close(total[0], s[0] + m[0])
    torch.testing.assert_close(total[1], m[1])
    only_speech = multi(h, t_emb, conds, scales={"music": 0.0})
    assert len(only_speech) == 1 and torch.equal(only_speech[0], s[0])
    with pytest.raises(ConfigError, match="no such control branch"):
        multi(h, t_emb, {"smell": conds["speech"]})
    with pytest.raises(ConfigError, match="scales for smell"):
        multi(h, t_emb, conds, scales={"smell": 1.0})


def test_branch_runs_under_bf16_autocast(base):
    """The paper recipes train with precision bf16-mixed."""
    branch = randomize(make_branch(base), seed=9).train()
    h, t_emb = tokens(base, batch=3)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        residuals = branch(h, t_emb, features("speech", 3, 12), active=torch.tensor([True, False, True]))
        loss = sum(r.float().square().mean() for r in residuals)
    loss.backward()
    assert branch.cond_proj.weight.grad is not None and torch.isfinite(branch.cond_proj.weight.grad).all()


def test_position_mask_makes_no_float64_tensor_on_the_device(float64_off_cpu):
    # 7fcffa7 computed the frame indices in float64 on the mask's device (MPS has no float64)
    with float64_off_cpu() as seen:
        m = condition_position_mask(torch.ones(2, 50, dtype=torch.bool, device="meta"), 50, 40, 37.5, 30.0)
    assert seen == [] and m.shape == (2, 40) and m.device.type == "meta"


def test_the_latent_bridge_is_the_papers_dm_by_dm_projection(base):
    part, latent = make_branch(base, num_blocks=1), make_branch(base, num_blocks=1, bridge="latent")
    d_b = base.backbone.config.part_dim
    assert (part.bridge, latent.bridge) == ("part", "latent")
    assert part.zero_projs[0].weight.shape == (d_b, d_b)
    assert latent.zero_projs[0].weight.shape == (12 * d_b, 12 * d_b)  # D_m x D_m, D_m = 12 D_b
    h, t_emb = tokens(base)
    assert all(torch.equal(r, torch.zeros_like(r)) for r in latent(h, t_emb, features("speech", 2, 12)))
    randomize(latent)
    out = latent(h, t_emb, features("speech", 2, 12))[0]
    # every part's residual reads every part: changing the branch's input of one part moves the others too
    bump = torch.zeros_like(h)
    bump[:, :, 0] = 1.0
    moved = latent(h + bump, t_emb, features("speech", 2, 12))[0]
    assert out.shape == h.shape and not torch.allclose(moved[:, :, 5], out[:, :, 5])
    with pytest.raises(ConfigError, match="bridge must be one of part, latent"):
        make_branch(base, bridge="dense")
