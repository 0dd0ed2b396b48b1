from __future__ import annotations

import pytest
import torch

from motioncraft.evaluation.metrics import Diversity, diversity


def test_identical_samples_have_zero_diversity():
    metric = Diversity()
    metric.update(torch.ones(10, 5))
    out = metric.compute()
    assert out["diversity"].item() == 0.0
    assert out["num_samples"].item() == 10 and out["num_pairs"].item() == 45


def test_small_sets_average_all_pairs():
    x = torch.tensor([[0.0, 0.0], [3.0, 4.0], [6.0, 8.0]])  # pair distances 5, 10, 5
    value, pairs = diversity(x)
    assert value.item() == pytest.approx(20 / 3) and pairs == 3


def test_large_sets_use_seeded_random_pairs_like_mdm():
    x = torch.randn(1000, 8, generator=torch.Generator().manual_seed(0))
    value, pairs = diversity(x, num_pairs=300, seed=1)
    again, _ = diversity(x, num_pairs=300, seed=1)
    other, _ = diversity(x, num_pairs=300, seed=2)
    exact, _ = diversity(x, num_pairs=None)
    assert pairs == 300 and torch.equal(value, again) and not torch.equal(value, other)
    assert value.item() == pytest.approx(exact.item(), rel=0.05)  # E|x - y| = 4 for N(0, I_8): ~3.88


def test_updates_in_two_objects_merge():
    x = torch.randn(40, 3, generator=torch.Generator().manual_seed(3))
    whole, a, b = Diversity(), Diversity(), Diversity()
    whole.update(x)
    b.update(x[:15])
    a.update(x[15:])
    a.merge_state(b)
    assert a.compute()["diversity"].item() == pytest.approx(whole.compute()["diversity"].item(), rel=1e-6)


def test_one_sample_is_an_error():
    metric = Diversity()
    metric.update(torch.zeros(1, 4))
    with pytest.raises(ValueError, match="N >= 2"):
        metric.compute()
