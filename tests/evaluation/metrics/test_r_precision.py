from __future__ import annotations

import pytest
import torch

from motioncraft.errors import ConfigError
from motioncraft.evaluation.metrics import MultimodalDistance, RPrecision, retrieval_ranks


def test_perfect_retrieval_scores_one():
    x = torch.randn(96, 8, generator=torch.Generator().manual_seed(0))
    metric = RPrecision()
    metric.update(x, x + 1e-3)
    out = metric.compute()
    assert [out[f"top{k}"].item() for k in (1, 2, 3)] == [1.0, 1.0, 1.0]
    assert out["num_samples"].item() == 96 and out["num_dropped"].item() == 0


def test_random_retrieval_scores_k_over_32():
    g = torch.Generator().manual_seed(1)
    text, motion = torch.randn(32 * 300, 16, generator=g), torch.randn(32 * 300, 16, generator=g)
    metric = RPrecision()
    metric.update(text, motion)
    out = metric.compute()
    for k in (1, 2, 3):  # binomial std over 9600 samples is < 0.003
        assert out[f"top{k}"].item() == pytest.approx(k / 32, abs=0.012)


def test_ranks_are_within_each_batch_and_ties_count_against():
    text = torch.tensor([[0.0], [10.0], [20.0]])
    motion = torch.tensor([[1.0], [10.5], [0.0]])
    # text 0: own motion at distance 1, motion 2 at 0 -> rank 1; text 1: own is the closest -> 0; text 2: farthest
    assert retrieval_ranks(text, motion).tolist() == [1, 0, 2]
    same = torch.zeros(32, 4)
    metric = RPrecision()
    metric.update(same, same)
    assert metric.compute()["top3"].item() == 0.0


def test_the_remainder_is_dropped_and_counted():
    x = torch.randn(70, 4, generator=torch.Generator().manual_seed(2))
    metric = RPrecision(seed=None)
    metric.update(x, x)
    out = metric.compute()
    assert out["num_samples"].item() == 64 and out["num_dropped"].item() == 6


def test_fewer_than_32_pairs_is_a_clear_error():
    metric = RPrecision()
    metric.update(torch.randn(31, 4), torch.randn(31, 4))
    with pytest.raises(ConfigError, match="batches of 32.*only 31"):
        metric.compute()
    with pytest.warns(UserWarning, match="before the ``update``"), pytest.raises(ConfigError, match="only 0"):
        RPrecision().compute()


def test_two_halves_and_merged_states_equal_one_update():
    g = torch.Generator().manual_seed(3)
    text, motion = torch.randn(128, 8, generator=g), torch.randn(128, 8, generator=g)
    motion[:64] = text[:64] + 0.1 * motion[:64]
    whole = RPrecision()
    whole.update(text, motion)
    expected = whole.compute()
    halves = RPrecision()
    halves.update(text[:50], motion[:50])
    halves.update(text[50:], motion[50:])
    # merge_state (what DDP's gather amounts to) puts the incoming pairs first
    first, second = RPrecision(), RPrecision()
    first.update(text[:50], motion[:50])
    second.update(text[50:], motion[50:])
    second.merge_state(first)
    for other in (halves.compute(), second.compute()):
        assert all(torch.equal(expected[k], other[k]) for k in expected)


def test_mm_dist_is_the_mean_matched_distance():
    text = torch.zeros(4, 3)
    motion = torch.tensor([[3.0, 0, 0], [0, 4.0, 0], [0, 0, 1.0], [0, 0, 0]])
    a, b = MultimodalDistance(), MultimodalDistance()
    a.update(text[:2], motion[:2])
    b.update(text[2:], motion[2:])
    a.merge_state(b)
    out = a.compute()
    assert out["mm_dist"].item() == pytest.approx(2.0) and out["num_samples"].item() == 4
    with pytest.raises(ValueError, match="matched"):
        a.update(text, motion[:3])
