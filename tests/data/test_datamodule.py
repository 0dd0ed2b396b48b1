"""MotionDataModule: tasks, several datasets, clear errors, worker loaders."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from motioncraft.data.datamodule import MotionDataModule
from motioncraft.data.stats import Stats
from motioncraft.errors import ConfigError, InputFileError, PluginError


def test_t2m_batches(tiny_dataset):
    dm = MotionDataModule(str(tiny_dataset(n=8)), task="t2m", batch_size=3, min_frames=40, max_frames=64)
    dm.setup("fit")
    batch = next(iter(dm.train_dataloader()))
    assert batch["motion"].shape[0] == 3 and batch["motion"].shape[1] <= 64
    assert batch["frame_mask"].dtype == torch.bool and batch["frame_mask"].any(1).all()
    assert batch["cond"] == {}
    assert len(dm.val_dataloader().dataset) == 2 and len(dm.test_dataloader().dataset) == 2
    assert dm.normalizer is not None and dm.stats is not None


def test_s2g_windows_with_workers(tiny_dataset):
    dm = MotionDataModule(str(tiny_dataset(n=8)), task="s2g", batch_size=4, num_workers=2)
    dm.setup()
    assert dm.window == 64 and dm.stride == 64 and dm.modality == "speech"
    loader = dm.train_dataloader()
    assert loader.persistent_workers
    n = 0
    for batch in loader:
        assert batch["motion"].shape[1:] == (64, 322)
        assert batch["cond"]["speech"].shape[1:] == (64, 2)
        n += batch["motion"].shape[0]
    assert n == len(dm.dataset("train")) > 0
    assert dm.feature_dims == {"speech": 2}


def test_m2d_defaults_and_missing_modality(tiny_dataset):
    dm = MotionDataModule(str(tiny_dataset()), task="m2d")
    assert (dm.window, dm.stride, dm.modality) == (120, 30, "music")
    with pytest.raises(ConfigError, match="needs 'music' features"):
        dm.setup()


def test_several_datasets_use_union_stats(tiny_dataset):
    a, b = tiny_dataset("a", n=6, seed=1), tiny_dataset("b", n=6, seed=2)
    dm = MotionDataModule([str(a), str(b)], task="t2m", batch_size=2)
    dm.setup()
    from motioncraft.data.store import MotionStore

    sa, sb = MotionStore.open(a), MotionStore.open(b)
    assert len(dm.dataset("train")) == len(sa.split("train")) + len(sb.split("train"))
    np.testing.assert_allclose(dm.stats.mean, Stats.combine([sa.stats, sb.stats]).mean)
    assert not np.allclose(dm.stats.mean, sa.stats.mean)


def test_missing_or_incomplete_dataset(tmp_path, tiny_dataset):
    with pytest.raises(InputFileError, match="not found"):
        MotionDataModule(str(tmp_path / "nope")).setup()
    ds = tiny_dataset()
    (ds / "manifest.json").unlink()
    with pytest.raises(InputFileError, match="incomplete dataset"):
        MotionDataModule(str(ds)).setup()


def test_modality_windows_come_from_the_spec_and_its_dataset_adapter(tiny_dataset):
    from motioncraft_speech.dataset import SpeechWindows

    data = str(tiny_dataset(n=8))
    dm = MotionDataModule(data, modality="speech", batch_size=4)
    assert (dm.window, dm.stride, dm.modality, dm.task) == (64, 64, "speech", "s2g")
    dm.setup()
    assert type(dm.dataset("train")) is SpeechWindows  # the spec's dataset_ref cuts the windows
    alias = MotionDataModule(data, task="s2g", window=32, stride=16)
    assert (alias.modality, alias.window, alias.stride) == ("speech", 32, 16)
    assert MotionDataModule("x", modality="music").window == 120


def test_bad_arguments():
    with pytest.raises(ConfigError, match="unknown task 'dance'; expected one of t2m, .*modality: NAME"):
        MotionDataModule("x", task="dance")
    with pytest.raises(PluginError, match="no installed plugin provides modality 'smell'"):
        MotionDataModule("x", modality="smell")
    with pytest.raises(ConfigError, match="batch_size"):
        MotionDataModule("x", batch_size=0)


def test_no_training_items_is_clear(tiny_dataset):
    dm = MotionDataModule(str(tiny_dataset()), task="t2m", min_frames=500, max_frames=600)
    dm.setup()
    with pytest.raises(ConfigError, match="no t2m training items"):
        dm.train_dataloader()
