"""Normalisation statistics: masked streaming moments, floors, combination, normaliser round trips."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from motioncraft.data.stats import STD_FLOOR, Normalizer, Stats, StatsAccumulator
from motioncraft.errors import InputFileError


def _chunks(seed: int = 0, dim: int = 6):
    rng = np.random.default_rng(seed)
    out = []
    for k in range(5):
        x = rng.normal(loc=k, scale=1 + k, size=(int(rng.integers(3, 40)), dim))
        present = rng.random(dim) > 0.3
        present[0] = True
        present[-1] = False  # never present
        out.append((x, present))
    return out


def _reference(chunks, dim):
    mean, std, count = np.zeros(dim), np.ones(dim), np.zeros(dim, int)
    for d in range(dim):
        vals = np.concatenate([x[:, d] for x, p in chunks if p[d]]) if any(p[d] for _, p in chunks) else None
        if vals is not None:
            mean[d], std[d], count[d] = vals.mean(), max(vals.std(), STD_FLOOR), len(vals)
    return mean, std, count


def test_accumulator_matches_numpy_over_present_values():
    chunks = _chunks()
    acc = StatsAccumulator(6)
    for x, p in chunks:
        acc.update(x, p)
    stats = acc.result()
    mean, std, count = _reference(chunks, 6)
    np.testing.assert_allclose(stats.mean, mean, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(stats.std, std, rtol=1e-5)
    np.testing.assert_array_equal(stats.count, count)
    assert stats.mean[-1] == 0.0 and stats.std[-1] == 1.0 and stats.count[-1] == 0
    assert stats.num_frames == sum(len(x) for x, _ in chunks)


def test_constant_values_are_floored():
    acc = StatsAccumulator(3)
    acc.update(np.tile([1.0, 2.0, 3.0], (10, 1)), np.ones(3, bool))
    stats = acc.result()
    np.testing.assert_allclose(stats.std, STD_FLOOR)
    np.testing.assert_allclose(stats.var, 0.0)


def test_combine_is_exact():
    chunks = _chunks(seed=3)
    parts = []
    for group in (chunks[:2], chunks[2:]):
        acc = StatsAccumulator(6)
        for x, p in group:
            acc.update(x, p)
        parts.append(acc.result())
    combined = Stats.combine(parts)
    mean, std, count = _reference(chunks, 6)
    np.testing.assert_allclose(combined.mean, mean, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(combined.std, std, rtol=1e-5)
    np.testing.assert_array_equal(combined.count, count)


def test_save_load_round_trip_and_bad_files(tmp_path):
    acc = StatsAccumulator(4)
    acc.update(np.random.default_rng(0).normal(size=(20, 4)), np.ones(4, bool))
    stats = acc.result()
    stats.save(tmp_path / "stats.npz")
    loaded = Stats.load(tmp_path / "stats.npz", dim=4)
    np.testing.assert_array_equal(loaded.mean, stats.mean)
    assert loaded.num_frames == 20 and loaded.split == "train"
    with pytest.raises(InputFileError, match="expected all"):
        Stats.load(tmp_path / "stats.npz", dim=322)
    np.savez(tmp_path / "bad.npz", mean=np.zeros(4), std=np.zeros(4), var=np.zeros(4), count=np.zeros(4), num_frames=1)
    with pytest.raises(InputFileError, match="non-positive"):
        Stats.load(tmp_path / "bad.npz")
    np.savez(tmp_path / "partial.npz", mean=np.zeros(4))
    with pytest.raises(InputFileError, match="lacks"):
        Stats.load(tmp_path / "partial.npz")


def _normalizer(dim: int = 5) -> Normalizer:
    return Normalizer(np.arange(dim, dtype=np.float32), np.linspace(0.5, 2.0, dim, dtype=np.float32))


def test_normalizer_round_trip_numpy_and_torch():
    norm = _normalizer()
    x = np.random.default_rng(0).normal(size=(7, 5)).astype(np.float32)
    z = norm.normalize(x)
    np.testing.assert_allclose(z, (x - norm.mean) / norm.std, rtol=1e-6)
    np.testing.assert_allclose(norm.denormalize(z), x, rtol=1e-5, atol=1e-6)
    xt = torch.from_numpy(x).double()
    zt = norm.normalize(xt)
    assert zt.dtype == torch.float64
    torch.testing.assert_close(zt, torch.from_numpy(z).double(), rtol=1e-6, atol=1e-6)
    torch.testing.assert_close(norm.denormalize(zt), xt, rtol=1e-6, atol=1e-6)


def test_masked_dims_stay_neutral():
    norm = _normalizer()
    present = np.array([True, False, True, True, False])
    x = np.full((4, 5), 9.0, dtype=np.float32)
    z = norm.normalize(x, present)
    assert (z[:, ~present] == 0).all() and (z[:, present] != 0).all()
    back = norm.denormalize(np.full((4, 5), 3.0, dtype=np.float32), present)
    assert (back[:, ~present] == 0).all()
    # a batch (B, F, D) with one mask per item (B, D)
    batch = torch.full((2, 3, 5), 9.0)
    masks = torch.tensor([[True] * 5, [False] * 5])
    zb = norm.normalize(batch, masks)
    assert (zb[1] == 0).all() and (zb[0] != 0).all()


def test_normalizer_rejects_bad_std():
    with pytest.raises(ValueError, match="positive"):
        Normalizer(np.zeros(3), np.array([1.0, 0.0, 1.0]))
