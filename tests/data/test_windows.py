"""Load-time windows: T2M crops, fixed speech/music windows, feature alignment, collate, workers."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from motioncraft.data.stats import Normalizer
from motioncraft.data.store import MotionStore
from motioncraft.data.windows import (
    FixedWindows,
    ModalityWindows,
    TextMotionWindows,
    collate,
    crop_features,
    feature_frames,
)
from motioncraft.errors import ConfigError


@pytest.fixture
def store(tmp_path, seq_factory, write_dataset_dir) -> MotionStore:
    # train sequences: 300, 30 (too short), 196; val: 250; test: 120
    seqs = seq_factory(5, lengths=[300, 30, 250, 120, 196])
    for s, split in zip(seqs, ["train", "train", "val", "test", "train"], strict=True):
        s["split"] = split
    return MotionStore.open(write_dataset_dir(tmp_path / "ds", seqs))


def test_t2m_train_crops_lie_in_range(store):
    ds = TextMotionWindows(store, "train", min_frames=40, max_frames=196)
    assert len(ds) == 2 and ds.skipped == {"too_short": 1, "missing_modality": 0}
    torch.manual_seed(0)
    lengths, captions = set(), set()
    for _ in range(60):
        for i in range(len(ds)):
            item = ds[i]
            n = item["num_frames"]
            assert 40 <= n <= 196 and item["motion"].shape == (n, 322)
            assert 0 <= item["start"] <= store[store.index_of(item["id"])].num_frames - n
            lengths.add(n)
            captions.add(item["caption"])
    assert len(lengths) > 20, "train crops should vary in length"
    assert len(captions) > 2, "train captions are drawn among the sequence's captions"


def test_t2m_eval_is_deterministic(store):
    ds = TextMotionWindows(store, "val", min_frames=40, max_frames=196)
    a, b = ds[0], ds[0]
    assert a["num_frames"] == 196 and a["start"] == 0
    torch.testing.assert_close(a["motion"], b["motion"])
    assert a["caption"] == b["caption"] == store[store.index_of(a["id"])].captions[0]


def test_items_are_normalised_with_masked_dims_zero(store):
    ds = TextMotionWindows(store, "val")
    item = ds[0]
    i = store.index_of(item["id"])
    raw = np.asarray(store.motion(i)[: item["num_frames"]])
    present = store.present(i)
    expected = Normalizer.from_stats(store.stats).normalize(raw, present)
    np.testing.assert_allclose(item["motion"].numpy(), expected, rtol=1e-6)
    assert torch.equal(item["present"], torch.from_numpy(present))
    raw_ds = TextMotionWindows(store, "val", normalize=False)
    np.testing.assert_array_equal(raw_ds[0]["motion"].numpy(), raw)


@pytest.mark.parametrize(("window", "stride", "expected"), [(64, 64, 4), (120, 30, 7)])
def test_fixed_window_counts(tmp_path, seq_factory, write_dataset_dir, window, stride, expected):
    seqs = seq_factory(2, lengths=[300, 50])
    for s in seqs:
        s["split"] = "train"
    store = MotionStore.open(write_dataset_dir(tmp_path / "ds", seqs))
    ds = FixedWindows(store, "train", "speech", window=window, stride=stride)
    assert len(ds) == expected and ds.skipped["too_short"] == 1
    starts = [ds[i]["start"] for i in range(len(ds))]
    assert starts == [k * stride for k in range(expected)]
    assert all(ds[i]["num_frames"] == window for i in range(len(ds)))


class DanceLikeWindows(ModalityWindows):
    modality = "speech"
    default_window = 120
    default_stride = 30


def test_modality_windows_default_to_the_subclass_window_and_stride(tmp_path, seq_factory, write_dataset_dir):
    seqs = seq_factory(2, lengths=[300, 50])
    for s in seqs:
        s["split"] = "train"
    store = MotionStore.open(write_dataset_dir(tmp_path / "ds", seqs))
    ds = DanceLikeWindows(store, "train", normalize=False)
    plain = FixedWindows(store, "train", "speech", window=120, stride=30, normalize=False)
    assert (ds.window, ds.stride, ds.modalities, len(ds)) == (120, 30, ("speech",), 7) and len(plain) == 7
    assert [ds[i]["start"] for i in range(len(ds))] == [plain[i]["start"] for i in range(len(plain))]
    assert ds[2]["cond"]["speech"].tolist() == plain[2]["cond"]["speech"].tolist()
    ds = DanceLikeWindows(store, "train", 64, stride=64)
    assert (ds.window, ds.stride, len(ds)) == (64, 64, 4)
    with pytest.raises(ConfigError, match="window and stride must be positive"):
        DanceLikeWindows(store, "train", stride=0)


@pytest.mark.parametrize(
    ("ref", "modality", "window", "stride"),
    [
        ("motioncraft_speech.dataset:SpeechWindows", "speech", 64, 64),
        ("motioncraft_music.dataset:MusicWindows", "music", 120, 30),
    ],
)
def test_shipped_adapters_use_the_paper_windows(ref, modality, window, stride):
    module, _, name = ref.partition(":")
    adapter = getattr(pytest.importorskip(module), name)
    assert issubclass(adapter, ModalityWindows)
    assert (adapter.modality, adapter.default_window, adapter.default_stride) == (modality, window, stride)


@pytest.mark.parametrize("rate", [30.0, 60.0, 15.0])
def test_features_are_aligned_to_motion_frames(tmp_path, seq_factory, write_dataset_dir, rate):
    seqs = seq_factory(1, lengths=[300], speech_rate=rate)
    seqs[0]["split"] = "train"
    store = MotionStore.open(write_dataset_dir(tmp_path / "ds", seqs, rate=rate))
    ds = FixedWindows(store, "train", "speech", window=120, stride=30, normalize=False)
    for i in range(len(ds)):
        item = ds[i]
        feats = item["cond"]["speech"]
        assert feats.shape == (feature_frames(120, rate), 2)
        # column 0 of motion is the motion frame index, of features the motion frame they belong to
        assert item["motion"][0, 0].item() == item["start"]
        assert feats[0, 0].item() == pytest.approx(item["start"], abs=30.0 / rate)
        assert item["cond_mask"]["speech"].all()


def test_crop_features_pads_and_masks_past_the_end():
    feats = np.arange(10, dtype=np.float32)[:, None]
    out, mask = crop_features(feats, start=8, num_frames=4, rate=30.0)
    assert out[:, 0].tolist() == [8, 9, 0, 0] and mask.tolist() == [True, True, False, False]
    assert feature_frames(64, 16000 / 512) == round(64 * 16000 / 512 / 30)


def test_missing_modality_is_a_config_error(store):
    with pytest.raises(ConfigError, match="no music features"):
        FixedWindows(store, "train", "music")
    with pytest.raises(ConfigError, match="min_frames"):
        TextMotionWindows(store, "train", min_frames=50, max_frames=40)


def test_collate_pads_and_masks(store):
    ds = TextMotionWindows(store, "train", min_frames=40, max_frames=196, modalities=("speech",))
    torch.manual_seed(1)
    items = [ds[0], ds[1]]
    lengths = [it["num_frames"] for it in items]
    batch = collate(items)
    assert batch["motion"].shape == (2, max(lengths), 322)
    assert batch["frame_mask"].sum(1).tolist() == lengths
    for b, n in enumerate(lengths):
        assert (batch["motion"][b, n:] == 0).all()
        torch.testing.assert_close(batch["motion"][b, :n], items[b]["motion"])
    assert batch["present"].shape == (2, 322) and batch["num_frames"].tolist() == lengths
    cm = batch["cond_mask"]["speech"]
    assert batch["cond"]["speech"].shape[:2] == cm.shape and cm.sum(1).tolist() == lengths  # rate 30
    assert batch["id"] == [it["id"] for it in items] and len(batch["caption"]) == 2


def test_collate_marks_items_lacking_a_modality():
    a = {
        "motion": torch.ones(3, 322),
        "present": torch.ones(322, dtype=torch.bool),
        "num_frames": 3,
        "start": 0,
        "caption": "x",
        "id": "a",
        "cond": {"music": torch.ones(3, 35)},
        "cond_mask": {"music": torch.ones(3, dtype=torch.bool)},
    }
    b = {**a, "id": "b", "cond": {}, "cond_mask": {}}
    batch = collate([a, b])
    assert batch["cond"]["music"].shape == (2, 3, 35)
    assert batch["cond_mask"]["music"].tolist() == [[True] * 3, [False] * 3]


def test_dataloader_with_two_workers(store):
    ds = FixedWindows(store, "train", "speech", window=64, stride=64)
    loader = DataLoader(ds, batch_size=2, num_workers=2, collate_fn=collate)
    batches = list(loader)
    assert sum(b["motion"].shape[0] for b in batches) == len(ds) == 4 + 3
    ids = [i for b in batches for i in b["id"]]
    assert sorted(ids) == sorted(ds[i]["id"] for i in range(len(ds)))


def test_windows_pickle_without_the_data(store):
    import pickle

    ds = FixedWindows(store, "train", "speech")
    _ = ds[0]  # opens the memory maps
    clone = pickle.loads(pickle.dumps(ds))
    assert clone.store._motion is None
    torch.testing.assert_close(clone[3]["motion"], ds[3]["motion"])
