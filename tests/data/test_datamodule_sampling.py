"""Sampling for mixed training: items, per-sequence, per-frame and per-dataset weighted draws, under DDP too."""

from __future__ import annotations

import numpy as np
import pytest

from motioncraft.data.datamodule import DatasetWeight, MotionDataModule, WeightedShuffle
from motioncraft.errors import ConfigError


@pytest.fixture
def mix(tiny_dataset):
    """Two datasets: 'clips' (8 sequences of 60 frames, 4 train) and 'songs' (4 of 600 frames, 2 train)."""
    clips = tiny_dataset("clips", n=8, seed=1, lengths=[60] * 8)
    songs = tiny_dataset("songs", n=4, seed=2, lengths=[600, 600, 300, 600])
    return [str(clips), str(songs)]


def _module(dirs, **kw) -> MotionDataModule:
    dm = MotionDataModule(dirs, task="t2m", batch_size=2, min_frames=40, max_frames=60, **kw)
    dm.setup()
    return dm


def _assert_shares(counts: np.ndarray, expected: np.ndarray, epochs: int) -> None:
    """Empirical shares within 4 standard deviations of a per-epoch draw that is the floor or ceiling of its
    expectation (variance at most 1/4 per epoch), i.e. |error| <= 4 * 0.5 / sqrt(epochs) draws per epoch."""
    per_epoch = counts / epochs
    want = expected / expected.sum() * len(expected)
    np.testing.assert_allclose(per_epoch, want, atol=2.0 / np.sqrt(epochs))


def _draw_counts(dm: MotionDataModule, epochs: int) -> np.ndarray:
    loader = dm.train_dataloader()
    counts = np.zeros(len(dm.dataset("train")))
    for epoch in range(epochs):
        loader.sampler.set_epoch(epoch)
        for index, _seed in loader.sampler:
            counts[index] += 1
    return counts


def test_items_and_sequence_draw_every_clip_once(mix):
    for sampling in ("items", "sequence"):
        dm = _module(mix, sampling=sampling)
        assert dm.item_weights() is None  # all equal: the plain resumable shuffle
        np.testing.assert_array_equal(_draw_counts(dm, 3), 3)


def test_frame_sampling_draws_in_proportion_to_length(mix):
    dm = _module(mix, sampling="frame")
    np.testing.assert_array_equal(dm.item_weights(), [60, 60, 60, 60, 600, 600])
    counts = _draw_counts(dm, 400)
    assert counts.sum() == 400 * 6  # epochs keep their length
    _assert_shares(counts, np.array([1, 1, 1, 1, 10, 10]), 400)


def test_weighted_sampling_uses_per_dataset_rates(mix):
    weights = {"clips": 100, "songs": {"rate": 1, "per": "frame"}}  # a clip 100x, a song 600x
    dm = _module(mix, sampling="weighted", weights=weights)
    assert dm.weights == {"clips": DatasetWeight(100.0), "songs": DatasetWeight(1.0, "frame")}
    np.testing.assert_array_equal(dm.item_weights(), [100] * 4 + [600] * 2)
    _assert_shares(_draw_counts(dm, 400), np.array([1, 1, 1, 1, 6, 6]), 400)


def test_per_sequence_weights_of_windowed_data_spread_over_windows(tiny_dataset):
    data = tiny_dataset("w", n=4, seed=3, lengths=[128, 256, 64, 64])  # train: 128 and 256 frames
    dm = MotionDataModule(str(data), task="s2g", batch_size=2, sampling="sequence")
    dm.setup()
    assert len(dm.dataset("train")) == 6  # 2 + 4 windows of 64
    np.testing.assert_allclose(dm.item_weights(), [1 / 2, 1 / 2, 1 / 4, 1 / 4, 1 / 4, 1 / 4])
    items = MotionDataModule(str(data), task="s2g", batch_size=2)
    items.setup()
    assert items.item_weights() is None  # default: every window once


def test_systematic_draws_are_floor_or_ceil_and_exact_in_total():
    w = np.array([1.0, 1.0, 20.0, 5.0, 0.5, 0.0])
    sampler = WeightedShuffle(w, seed=0, batch_size=2)
    expected = len(w) * w / w.sum()
    for epoch in range(20):
        sampler.set_epoch(epoch)
        counts = np.bincount([i for i, _ in sampler], minlength=len(w))
        assert counts.sum() == len(w)
        assert np.all(counts >= np.floor(expected)) and np.all(counts <= np.ceil(expected))


def test_ranks_split_one_set_of_draws_with_distinct_item_seeds():
    w = np.linspace(1, 3, 7)
    single = WeightedShuffle(w, seed=5, batch_size=1)
    ranks = [WeightedShuffle(w, seed=5, batch_size=1, num_replicas=2, rank=r) for r in (0, 1)]
    for s in (single, *ranks):
        s.set_epoch(3)
    drawn = list(single)
    shards = [list(r) for r in ranks]
    assert [len(s) for s in shards] == [4, 4]
    assert sorted(shards[0] + shards[1][:-1]) == sorted(drawn)  # the one padded draw repeats the first
    assert shards[1][-1] == drawn[0]


def test_resume_skips_the_batches_already_taken(mix):
    dm = _module(mix, sampling="frame")
    sampler = dm.train_dataloader().sampler
    sampler.set_epoch(2)
    whole = list(sampler)
    sampler.resume(2, 1)
    assert list(sampler) == whole[2:]  # batch size 2


def test_sampling_config_errors(mix):
    with pytest.raises(ConfigError, match="unknown sampling"):
        MotionDataModule(mix, sampling="songs")
    with pytest.raises(ConfigError, match="weights go with sampling='weighted'"):
        MotionDataModule(mix, sampling="frame", weights={"clips": 1})
    with pytest.raises(ConfigError, match="weights go with sampling='weighted'"):
        MotionDataModule(mix, sampling="weighted")
    with pytest.raises(ConfigError, match="per 'sequence' or 'frame'"):
        MotionDataModule(mix, sampling="weighted", weights={"clips": {"rate": 1, "per": "second"}, "songs": 1})
    with pytest.raises(ConfigError, match="missing songs"):
        _module(mix, sampling="weighted", weights={"clips": 1})
    with pytest.raises(ConfigError, match="not all zero"):
        WeightedShuffle([0.0, 0.0], seed=0, batch_size=1)
