from __future__ import annotations

import copy

import pytest
import torch

from motioncraft.models import SIZES, BackboneConfig, MotionCraftBackbone, count_parameters, parameter_table


def _model(make_config, randomize, **overrides) -> MotionCraftBackbone:
    torch.manual_seed(0)
    return randomize(MotionCraftBackbone(make_config(**overrides))).eval()


@pytest.mark.parametrize("size", list(SIZES))
def test_output_shape_for_every_named_size(size: str) -> None:
    torch.manual_seed(0)
    config = BackboneConfig.named(size)
    model = MotionCraftBackbone(config).eval()
    x = torch.randn(2, 16, 322)
    text = torch.randn(2, 5, config.text_dim)
    with torch.no_grad():
        out = model(x, torch.tensor([0, 999]), text, torch.ones(2, 5, dtype=torch.bool))
    assert out.shape == (2, 16, 322) and torch.isfinite(out).all()
    assert len(model.blocks) == SIZES[size][0]


def test_static_adjacency_of_every_block_is_initialised_to_identity(make_config) -> None:
    model = MotionCraftBackbone(make_config())
    for block in model.blocks:
        assert torch.equal(block.static.adjacency, torch.eye(12))


@pytest.mark.parametrize(("patch", "in_time"), [(1, False), (3, False), (1, True)])
def test_padded_text_tokens_do_not_change_the_output(make_config, randomize, inputs, patch, in_time) -> None:
    model = _model(make_config, randomize, temporal_patch=patch, text_in_time=in_time)
    with torch.no_grad():
        ref = model(**inputs)
        junk = torch.cat([inputs["text"], 50 * torch.randn(2, 4, inputs["text"].shape[-1])], dim=1)
        mask = torch.cat([inputs["text_mask"], torch.zeros(2, 4, dtype=torch.bool)], dim=1)
        out = model(inputs["x_t"], inputs["t"], junk, mask)
        changed = model(inputs["x_t"], inputs["t"], junk, torch.ones_like(mask))
    torch.testing.assert_close(out, ref, rtol=1e-6, atol=1e-6)
    assert not torch.allclose(changed, ref, atol=1e-4)


@pytest.mark.parametrize(("patch", "valid"), [(1, 10), (2, 10), (2, 9), (4, 9)])
def test_padded_frames_do_not_affect_real_frames(make_config, randomize, inputs, patch, valid) -> None:
    model = _model(make_config, randomize, temporal_patch=patch)
    x = inputs["x_t"]
    frame_mask = torch.zeros(2, 16, dtype=torch.bool)
    frame_mask[:, :valid] = True
    other = x.clone()
    other[:, valid:] = 100 * torch.randn(2, 16 - valid, 322)
    args = (inputs["t"], inputs["text"], inputs["text_mask"])
    with torch.no_grad():
        a = model(x, *args, frame_mask=frame_mask)[:, :valid]
        b = model(other, *args, frame_mask=frame_mask)[:, :valid]
        cut = model(x[:, :valid], *args)
        unmasked = model(other, *args)[:, :valid]
    torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(a, cut, rtol=1e-5, atol=1e-5)
    assert not torch.allclose(unmasked, a, atol=1e-3)


@pytest.mark.parametrize("in_time", [False, True])
def test_unconditional_batch_item_is_finite(make_config, randomize, inputs, in_time) -> None:
    model = _model(make_config, randomize, text_in_time=in_time)
    mask = inputs["text_mask"].clone()
    mask[1] = False
    with torch.no_grad():
        out = model(inputs["x_t"], inputs["t"], inputs["text"], mask)
        no_text = model(inputs["x_t"], inputs["t"])
    assert torch.isfinite(out).all()
    torch.testing.assert_close(out[1], no_text[1], rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("placement", ["last", "every", "none"])
def test_swapping_batch_items_permutes_the_outputs(make_config, randomize, inputs, placement) -> None:
    model = _model(make_config, randomize, moe_placement=placement)
    order = torch.tensor([1, 0])
    with torch.no_grad():
        out = model(**inputs)
        swapped = model(**{k: v[order] for k, v in inputs.items()})
    torch.testing.assert_close(swapped, out[order], rtol=1e-5, atol=1e-5)
    assert not torch.allclose(out[0], out[1])


def test_zero_block_residuals_equal_none_and_nonzero_ones_are_added_to_block_inputs(
    make_config, randomize, inputs
) -> None:
    model = _model(make_config, randomize)
    b, f = inputs["x_t"].shape[:2]
    shape = (b, f, 12, model.config.part_dim)
    with torch.no_grad():
        ref = model(**inputs)
        zeros = model(**inputs, block_residuals=[torch.zeros(shape), torch.zeros(shape)])
        partial = model(**inputs, block_residuals=[None])
        bumped = model(**inputs, block_residuals=[None, torch.randn(shape)])
        # the same residual done by hand: embed, block 0, add, block 1, decode
        res = torch.randn(shape)
        via_api = model(**inputs, block_residuals=[None, res])
        h, t_emb = model.embed(inputs["x_t"], inputs["t"])
        ctx = model.project_text(inputs["text"], inputs["text_mask"])
        h = model.blocks[0](h, t_emb, ctx)
        manual = model.decode(model.blocks[1](h + res, t_emb, ctx))
    torch.testing.assert_close(zeros, ref)
    torch.testing.assert_close(partial, ref)
    assert not torch.allclose(bumped, ref, atol=1e-4)
    torch.testing.assert_close(via_api, manual, rtol=1e-6, atol=1e-6)
    with pytest.raises(ValueError, match="block residuals"):
        model(**inputs, block_residuals=[None] * 3)
    with pytest.raises(ValueError, match=r"block_residuals\[0\]"):
        model(**inputs, block_residuals=[torch.zeros(b, f, 12, 3)])


def test_blocks_can_be_copied_for_a_control_branch(make_config, randomize, inputs) -> None:
    model = _model(make_config, randomize)
    branch = copy.deepcopy(model.blocks[:1])
    h, t_emb = model.embed(inputs["x_t"], inputs["t"])
    ctx = model.project_text(inputs["text"], inputs["text_mask"])
    with torch.no_grad():
        torch.testing.assert_close(branch[0](h, t_emb, ctx), model.blocks[0](h, t_emb, ctx))
    assert branch[0].temporal.qkv.weight.data_ptr() != model.blocks[0].temporal.qkv.weight.data_ptr()


def test_blocks_with_experts_can_be_copied_after_a_training_step(make_config, inputs) -> None:
    model = MotionCraftBackbone(make_config(moe_placement="every")).train()
    model(**inputs)
    assert model.aux_loss.requires_grad
    branch = copy.deepcopy(model.blocks[:1])
    assert float(branch[0].ff.aux_loss) == 0.0 and model.blocks[0].ff.aux_loss.grad_fn is not None


def test_moe_routes_and_exposes_a_finite_aux_loss(make_config, inputs) -> None:
    model = MotionCraftBackbone(make_config(moe_placement="every")).train()
    model(**inputs)
    assert model.aux_loss.shape == () and torch.isfinite(model.aux_loss) and model.aux_loss > 0
    assert sum(1 for b in model.blocks if hasattr(b.ff, "router")) == len(model.blocks)
    plain = MotionCraftBackbone(make_config(moe_placement="none"))
    plain(**inputs)
    assert plain.moe is None and float(plain.aux_loss) == 0.0


@pytest.mark.parametrize(
    "overrides", [{}, {"moe_placement": "every", "temporal_patch": 2, "part_ff": False}, {"text_in_time": True}]
)
def test_gradients_reach_every_parameter_after_the_first_update(make_config, inputs, overrides) -> None:
    """The zero-initialised gates block gradients to their branch at step 0; one optimiser step opens them."""
    torch.manual_seed(0)
    model = MotionCraftBackbone(make_config(**overrides)).train()
    opt = torch.optim.SGD(model.parameters(), lr=0.1)
    target = torch.randn_like(inputs["x_t"])
    for _ in range(2):
        opt.zero_grad()
        loss = (model(**inputs) - target).square().mean() + 0.01 * model.aux_loss
        loss.backward()
        opt.step()
    dead = [
        n
        for n, p in model.named_parameters()
        if p.grad is None or not torch.isfinite(p.grad).all() or p.grad.abs().sum() == 0
    ]
    assert not dead


def test_text_in_time_adds_the_projected_mean_of_the_real_text_tokens(make_config, randomize, inputs) -> None:
    from motioncraft.models.mc_attn import TextContext

    plain = _model(make_config, randomize)
    model = _model(make_config, randomize, text_in_time=True)
    assert plain.text_to_time is None and model.text_to_time is not None and model.text_to_time.bias is None
    tokens, mask = inputs["text"], inputs["text_mask"]
    t_emb = torch.randn(2, model.config.time_embed_dim)
    with torch.no_grad():
        out = model.condition_time(t_emb, TextContext(tokens, mask))
        all_real = model.condition_time(t_emb, TextContext(tokens, None))
    weight = model.text_to_time.weight
    for row in range(2):
        real = tokens[row, mask[row]]
        torch.testing.assert_close(out[row], t_emb[row] + weight @ real.mean(0), rtol=1e-5, atol=1e-6)
        torch.testing.assert_close(all_real[row], t_emb[row] + weight @ tokens[row].mean(0), rtol=1e-5, atol=1e-6)
    assert torch.equal(model.condition_time(t_emb, None), t_emb)
    assert torch.equal(plain.condition_time(t_emb, TextContext(tokens, mask)), t_emb)
    # the caption reaches the output through the timestep embedding as well as the attention
    with torch.no_grad():
        torch.nn.init.zeros_(model.text_to_time.weight)
        without = model(**inputs)
    torch.manual_seed(5)
    with torch.no_grad():
        model.text_to_time.weight.normal_()
        assert not torch.allclose(model(**inputs), without, atol=1e-4)


def test_a_fresh_text_in_time_backbone_is_the_paper_backbone(make_config, randomize, inputs) -> None:
    """Zero-initialised and built last: same seed, same weights and outputs as without the option."""
    plain = _model(make_config, randomize)
    torch.manual_seed(0)
    fresh = MotionCraftBackbone(make_config(text_in_time=True))
    assert fresh.text_to_time is not None and not fresh.text_to_time.weight.any()
    torch.manual_seed(0)
    reference = MotionCraftBackbone(make_config())
    shared = {k: v for k, v in fresh.state_dict().items() if not k.startswith("text_to_time.")}
    assert shared.keys() == reference.state_dict().keys()
    assert all(torch.equal(v, reference.state_dict()[k]) for k, v in shared.items())
    # trained elsewhere, the projection still zero: the output is the paper backbone's
    fresh.load_state_dict({**plain.state_dict(), "text_to_time.weight": fresh.text_to_time.weight}, strict=True)
    with torch.no_grad():
        torch.testing.assert_close(fresh.eval()(**inputs), plain(**inputs), rtol=0, atol=0)


def test_text_in_time_needs_the_text_path(make_config) -> None:
    from motioncraft.errors import ConfigError

    with pytest.raises(ConfigError, match="text_in_time needs temporal_text"):
        make_config(text_in_time=True, temporal_text=False)


def test_count_parameters_and_the_table(make_config) -> None:
    model = MotionCraftBackbone(make_config())
    total = count_parameters(model)
    assert total == sum(p.numel() for p in model.parameters())
    model.blocks.requires_grad_(False)
    assert count_parameters(model, trainable_only=True) == total - count_parameters(model.blocks)
    rows = parameter_table()
    assert [r["size"] for r in rows] == list(SIZES)
    assert rows[0]["backbone"] < rows[1]["backbone"] and all(r["with_text_stack"] > 63e6 for r in rows)


def test_rebuilt_from_json_config_loads_the_state_dict(make_config) -> None:
    model = MotionCraftBackbone(make_config(static_graph_init="random_softmax"))
    again = MotionCraftBackbone(BackboneConfig.from_json(model.config.to_json()))
    again.load_state_dict(model.state_dict())  # strict: identical architecture


def test_bad_shapes_give_clear_errors(make_config, inputs) -> None:
    model = MotionCraftBackbone(make_config())
    with pytest.raises(ValueError, match="x_t must be"):
        model(inputs["x_t"][..., :300], inputs["t"])
    with pytest.raises(ValueError, match="max_frames=32"):
        model(torch.randn(1, 40, 322), 5)
    with pytest.raises(ValueError, match="text must be"):
        model(inputs["x_t"], inputs["t"], torch.randn(2, 5, 7))
    with pytest.raises(ValueError, match="frame_mask"):
        model(inputs["x_t"], inputs["t"], frame_mask=torch.ones(2, 3, dtype=torch.bool))
    assert model(inputs["x_t"], 5).shape == inputs["x_t"].shape  # a scalar step broadcasts
    long = MotionCraftBackbone(make_config(positional="sinusoidal"))
    assert long(torch.randn(1, 40, 322), 5).shape == (1, 40, 322)


@pytest.mark.parametrize("placement", ["last", "every"])
def test_large_no_grad_batches_run_in_chunks_with_the_same_result_and_aux_loss(
    make_config, randomize, inputs, placement
) -> None:
    model = _model(make_config, randomize, moe_placement=placement)
    gen = torch.Generator().manual_seed(5)
    rows = 7  # two chunks of 3 rows and one of 1
    batch = {k: torch.cat([v] * 4)[:rows] for k, v in inputs.items()}
    batch["x_t"] = torch.randn(batch["x_t"].shape, generator=gen)
    batch["text_mask"][3:] = False  # unconditional rows, as guidance stacks them
    batch["frame_mask"] = torch.ones(rows, batch["x_t"].shape[1], dtype=torch.bool)
    batch["frame_mask"][1, -4:] = False
    shape = (rows, batch["x_t"].shape[1], 12, model.config.part_dim)
    residuals = [torch.randn(shape, generator=gen)]
    with torch.no_grad():
        model.inference_rows = None
        whole = model(**batch, block_residuals=residuals)
        whole_aux = model.aux_loss
        model.inference_rows = 3
        chunked = model(**batch, block_residuals=residuals)
        chunked_aux = model.aux_loss
        calls = []
        hook = model.decoder.register_forward_hook(lambda m, args, out: calls.append(out.shape[0]))
        model(**batch, block_residuals=residuals)
        hook.remove()
    assert calls == [3, 3, 1]
    torch.testing.assert_close(chunked, whole, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(chunked_aux, whole_aux, rtol=1e-6, atol=1e-6)
    calls.clear()
    hook = model.decoder.register_forward_hook(lambda m, args, out: calls.append(out.shape[0]))
    model(**batch).sum()  # with gradients: one call
    hook.remove()
    assert calls == [rows]
