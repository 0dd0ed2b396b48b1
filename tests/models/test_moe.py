from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from motioncraft.models import MixtureOfExperts


def _expert(moe: MixtureOfExperts, e: int, x: torch.Tensor) -> torch.Tensor:
    return F.gelu(x @ moe.w1[e] + moe.b1[e]) @ moe.w2[e] + moe.b2[e]


@pytest.mark.parametrize("top_k", [1, 2, 3])
def test_each_token_is_the_weighted_sum_of_its_top_k_experts(top_k: int) -> None:
    torch.manual_seed(0)
    moe = MixtureOfExperts(8, 16, num_experts=5, top_k=top_k)
    x = torch.randn(3, 7, 8)
    out = moe(x)
    assert out.shape == x.shape
    flat, got = x.reshape(-1, 8), out.reshape(-1, 8)
    for i in range(flat.shape[0]):
        probs = moe.router(flat[i]).softmax(-1)
        top_p, top_i = probs.topk(top_k)
        weights = top_p / top_p.sum()
        expected = sum(w * _expert(moe, int(e), flat[i]) for w, e in zip(weights, top_i, strict=True))
        torch.testing.assert_close(got[i], expected, rtol=1e-5, atol=1e-5)


def test_aux_loss_is_finite_and_one_for_a_uniform_router() -> None:
    torch.manual_seed(0)
    moe = MixtureOfExperts(8, 16, num_experts=4, top_k=2)
    moe(torch.randn(50, 8))
    assert torch.isfinite(moe.aux_loss) and moe.aux_loss > 0
    torch.nn.init.zeros_(moe.router.weight)
    moe(torch.randn(50, 8))
    torch.testing.assert_close(moe.aux_loss, torch.tensor(1.0))


def test_aux_loss_grows_when_routing_collapses_onto_one_expert() -> None:
    moe = MixtureOfExperts(4, 8, num_experts=4, top_k=1)
    with torch.no_grad():
        moe.router.weight.zero_()
        moe.router.weight[0] = 10.0  # every positive-sum token goes to expert 0
    moe(torch.rand(32, 4) + 0.1)
    assert moe.aux_loss > 3.5  # perfect collapse gives E = 4


def test_padded_tokens_are_left_out_of_the_aux_loss_and_do_not_change_real_outputs() -> None:
    torch.manual_seed(0)
    moe = MixtureOfExperts(8, 16, num_experts=4, top_k=2)
    x = torch.randn(2, 6, 3, 8)  # (B, F, N, D) like the backbone
    mask = torch.tensor([[True] * 6, [True] * 4 + [False] * 2])
    out = moe(x, mask)
    masked_aux = moe.aux_loss.clone()
    real = torch.cat([x[0].reshape(-1, 8), x[1, :4].reshape(-1, 8)])
    real_out = moe(real)
    torch.testing.assert_close(masked_aux, moe.aux_loss)
    torch.testing.assert_close(torch.cat([out[0].reshape(-1, 8), out[1, :4].reshape(-1, 8)]), real_out)


def test_router_and_every_used_expert_get_gradients() -> None:
    torch.manual_seed(0)
    moe = MixtureOfExperts(8, 16, num_experts=4, top_k=2)
    out = moe(torch.randn(64, 8))
    (out.square().mean() + moe.aux_loss).backward()
    assert moe.router.weight.grad.abs().sum() > 0
    assert (moe.w1.grad.abs().sum(dim=(1, 2)) > 0).all()


def test_invalid_top_k() -> None:
    with pytest.raises(ValueError, match="top_k"):
        MixtureOfExperts(4, 8, num_experts=2, top_k=3)
