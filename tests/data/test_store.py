"""Dataset writer/reader: round trip, memory maps, resume, atomic completion, validation, corruption."""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from motioncraft.data.store import (
    DatasetWriter,
    MotionStore,
    partial_dir_of,
)
from motioncraft.errors import ConfigError, InputFileError, MotionCraftError, OutputExistsError


def _writer(out: Path, **kw) -> DatasetWriter:
    kw.setdefault("modalities", {"speech": 30.0})
    return DatasetWriter(out, name="tiny", licence="CC0-1.0", sources=[], params={"v": 1}, **kw)


def _same_dataset(a: Path, b: Path) -> None:
    for name in ("motion.npy", "present.npy", "features/speech.npy"):
        np.testing.assert_array_equal(np.load(a / name), np.load(b / name), err_msg=name)
    assert (a / "sequences.jsonl").read_text() == (b / "sequences.jsonl").read_text()
    with np.load(a / "stats.npz") as za, np.load(b / "stats.npz") as zb:
        for k in ("mean", "std", "var", "count"):
            np.testing.assert_array_equal(za[k], zb[k])


def test_round_trip(tmp_path, seq_factory, write_dataset_dir):
    seqs = seq_factory(6, audio=True)
    store = MotionStore.open(write_dataset_dir(tmp_path / "ds", seqs))
    assert len(store) == 6 and store.name == "tiny"
    assert [s.id for s in store] == sorted(s["seq_id"] for s in seqs)
    for src in seqs:
        i = store.index_of(src["seq_id"])
        info = store[i]
        expected = src["motion"].copy()
        expected[:, ~src["present"]] = 0.0  # absent values are stored as the neutral value
        np.testing.assert_array_equal(store.motion(i), expected)
        np.testing.assert_array_equal(store.present(i), src["present"])
        np.testing.assert_array_equal(store.features(i, "speech"), src["features"]["speech"])
        assert info.split == src["split"] and list(info.captions) == src["captions"]
        assert dict(info.meta) == src["meta"]
        samples, rate = sf.read(store.audio_path(i), dtype="float32")
        assert rate == 8000
        np.testing.assert_allclose(samples, src["audio"][0], atol=1e-6)
    assert {s.id for s in store.split("train")} == {s["seq_id"] for s in seqs if s["split"] == "train"}
    manifest = json.loads((store.path / "manifest.json").read_text())
    assert manifest["format_version"] == 1 and manifest["frame_dim"] == 322 and manifest["fps"] == 30
    assert manifest["counts"]["total"]["frames"] == sum(len(s["motion"]) for s in seqs)
    assert manifest["modalities"]["speech"]["feature_dim"] == 2
    assert not partial_dir_of(tmp_path / "ds").exists()
    assert not (store.path / "shards").exists()


def test_reader_memory_maps_and_pickles_without_data(tmp_path, seq_factory, write_dataset_dir):
    store = MotionStore.open(write_dataset_dir(tmp_path / "ds", seq_factory(4, lengths=[400, 400, 400, 400])))
    assert isinstance(store.motion_array, np.memmap)
    assert isinstance(store.motion(1), np.memmap)
    assert isinstance(store.feature_array("speech"), np.memmap)
    blob = pickle.dumps(store)
    assert len(blob) < store.motion_array.nbytes / 4  # the frames are not in the pickle
    clone = pickle.loads(blob)
    assert clone._motion is None
    np.testing.assert_array_equal(clone.motion(2), store.motion(2))


class _Boom(RuntimeError):
    pass


def _build(out: Path, seqs, *, fail_after: int | None = None, added: list[str] | None = None) -> None:
    with _writer(out) as w:
        for k, s in enumerate(seqs):
            if fail_after is not None and k == fail_after:
                raise _Boom("injected failure")
            if not w.has(s["seq_id"]):
                w.add(**s)
                if added is not None:
                    added.append(s["seq_id"])


@pytest.mark.parametrize("error", [_Boom, KeyboardInterrupt])
def test_interrupted_build_resumes_to_the_same_dataset(tmp_path, seq_factory, error):
    seqs = seq_factory(7, audio=True)
    _build(tmp_path / "ref", seqs)
    out = tmp_path / "ds"

    def interrupted() -> None:
        with _writer(out) as w:
            for s in seqs[:4]:
                w.add(**s)
            raise error("stop")

    with pytest.raises(error):
        interrupted()
    assert not out.exists(), "a failed build must not leave a dataset folder"
    assert partial_dir_of(out).is_dir()
    with pytest.raises(InputFileError, match="interrupted build"):
        MotionStore.open(out)
    added: list[str] = []
    _build(out, seqs, added=added)
    assert added == [s["seq_id"] for s in seqs[4:]]
    _same_dataset(out, tmp_path / "ref")
    assert not partial_dir_of(out).exists()


def test_add_of_an_already_built_id_is_skipped_and_duplicates_rejected(tmp_path, seq_factory):
    seqs = seq_factory(3)
    with pytest.raises(_Boom):
        _build(tmp_path / "ds", seqs, fail_after=2)
    with _writer(tmp_path / "ds") as w:
        assert w.has(seqs[0]["seq_id"]) and not w.has(seqs[2]["seq_id"])
        assert w.add(**seqs[0]) is False
        assert w.add(**seqs[2]) is True
        with pytest.raises(ValueError, match="already added"):
            w.add(**seqs[2])


def test_partial_build_with_other_params_is_discarded(tmp_path, seq_factory):
    seqs = seq_factory(3)
    with pytest.raises(_Boom):
        _build(tmp_path / "ds", seqs, fail_after=2)
    w = DatasetWriter(tmp_path / "ds", name="tiny", licence="x", params={"v": 2}, modalities={"speech": 30.0})
    with w:
        assert not w.has(seqs[0]["seq_id"])
        for s in seqs:
            w.add(**s)
    assert len(MotionStore.open(tmp_path / "ds")) == 3


def test_existing_dataset_is_kept_unless_overwrite(tmp_path, seq_factory, write_dataset_dir):
    out = write_dataset_dir(tmp_path / "ds", seq_factory(3))
    with pytest.raises(OutputExistsError, match="overwrite"):
        write_dataset_dir(out, seq_factory(2, seed=1))
    assert len(MotionStore.open(out)) == 3
    # a failing overwrite leaves the old dataset untouched
    with pytest.raises(_Boom), _writer(out, overwrite=True) as w:
        w.add(**seq_factory(1, seed=5)[0])
        raise _Boom
    assert len(MotionStore.open(out)) == 3
    write_dataset_dir(out, seq_factory(2, seed=1), overwrite=True)
    assert len(MotionStore.open(out)) == 2


def test_overwrite_refuses_a_folder_that_is_not_a_dataset(tmp_path, seq_factory):
    out = tmp_path / "precious"
    out.mkdir()
    (out / "thesis.tex").write_text("keep me")
    with pytest.raises(OutputExistsError, match="not a MotionCraft dataset"), _writer(out, overwrite=True):
        pass
    assert (out / "thesis.tex").exists()


def test_empty_build_is_an_error(tmp_path):
    with pytest.raises(MotionCraftError, match="no sequences"), _writer(tmp_path / "ds"):
        pass
    assert not (tmp_path / "ds").exists()


def _bad(field: str, value):
    def change(s: dict) -> None:
        s[field] = value

    return change


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (_bad("motion", np.zeros((10, 321), np.float32)), "shape"),
        (_bad("motion", np.full((10, 322), np.nan, np.float32)), "NaN"),
        (_bad("motion", np.zeros((10, 322), np.int64)), "floating point"),
        (_bad("present", np.ones(322, np.int8)), "bool"),
        (_bad("split", "training"), "split"),
        (_bad("captions", "a single string"), "list of strings"),
        (_bad("captions", ["ok", "  "]), "non-empty"),
        (_bad("seq_id", ""), "id"),
        (_bad("features", {"speech": np.zeros((60, 2, 1))}), r"\(T, D\)"),
        (_bad("features", {"speech": np.full((60, 2), np.inf)}), "NaN or infinite"),
        (_bad("features", {"speech": np.zeros((600, 2))}), "declared feature rate"),
        (_bad("features", {"Speech!": np.zeros((60, 2))}), "feature name"),
        (_bad("audio", (np.zeros(100, np.float32), 0)), "sample rate"),
        (_bad("audio", "missing.wav"), "audio file cannot be read"),
        (_bad("meta", {"score": float("nan")}), "JSON"),
    ],
)
def test_add_validates_every_sequence(tmp_path, seq_factory, change, message):
    s = seq_factory(1, lengths=[60])[0]
    change(s)
    with pytest.raises(ValueError, match=message), _writer(tmp_path / "ds") as w:
        w.add(**s)
    assert not (tmp_path / "ds").exists()


def test_feature_dims_must_agree_and_rates_be_known(tmp_path, seq_factory):
    a, b = seq_factory(2, lengths=[60, 60])
    b["features"] = {"speech": np.zeros((60, 3), np.float32)}
    with pytest.raises(InputFileError, match="3 dims but earlier sequences have 2"), _writer(tmp_path / "x") as w:
        w.add(**a)
        w.add(**b)
    a["features"] = {"zz_unknown": np.zeros((60, 2), np.float32)}
    with pytest.raises(ConfigError, match="feature rate"), _writer(tmp_path / "y") as w:
        w.add(**a)


def test_add_names_the_source_file_in_errors(tmp_path, seq_factory):
    s = seq_factory(1, lengths=[60])[0]
    s["split"] = "nope"
    s["meta"] = {"source": "clips/walk_01.npz"}
    with pytest.raises(InputFileError) as info, _writer(tmp_path / "ds") as w:
        w.add(**s)
    assert info.value.path == Path("clips/walk_01.npz")
    assert "seq000" in str(info.value)


# ---------------------------------------------------------------------------------------------- corruption
def _edit_manifest(ds: Path, **changes) -> None:
    m = json.loads((ds / "manifest.json").read_text())
    m.update(changes)
    (ds / "manifest.json").write_text(json.dumps(m))


def _truncate(path: Path) -> None:
    path.write_bytes(path.read_bytes()[:200])


def _drop_line(path: Path) -> None:
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines[1:]) + "\n")


def _shift_offset(path: Path) -> None:
    lines = [json.loads(x) for x in path.read_text().splitlines()]
    lines[1]["offset"] += 1
    path.write_text("\n".join(json.dumps(x) for x in lines) + "\n")


@pytest.mark.parametrize(
    ("damage", "culprit", "message"),
    [
        (lambda d: (d / "manifest.json").unlink(), "", "incomplete dataset"),
        (lambda d: (d / "manifest.json").write_text("{not json"), "manifest.json", "cannot read the manifest"),
        (lambda d: _edit_manifest(d, format_version=99), "manifest.json", "format version 99"),
        (lambda d: _edit_manifest(d, frame_dim=263), "manifest.json", "expects 322"),
        (lambda d: _edit_manifest(d, total_frames=5), "motion.npy", "manifest says"),
        (lambda d: _truncate(d / "motion.npy"), "motion.npy", "cannot be read"),
        (lambda d: (d / "motion.npy").unlink(), "motion.npy", "missing"),
        (lambda d: (d / "features" / "speech.npy").unlink(), "speech.npy", "missing"),
        (lambda d: np.save(d / "present.npy", np.ones((2, 322))), "present.npy", "expected bool"),
        (lambda d: _drop_line(d / "sequences.jsonl"), "sequences.jsonl", "manifest says"),
        (lambda d: _shift_offset(d / "sequences.jsonl"), "sequences.jsonl", "offset"),
        (lambda d: (d / "sequences.jsonl").write_text("garbage\n" * 4), "sequences.jsonl", "line 1"),
        (lambda d: (d / "stats.npz").unlink(), "stats.npz", "missing"),
        (lambda d: _truncate(d / "stats.npz"), "stats.npz", "cannot read"),
    ],
)
def test_corrupt_datasets_give_clear_errors(tmp_path, seq_factory, write_dataset_dir, damage, culprit, message):
    ds = write_dataset_dir(tmp_path / "ds", seq_factory(4))
    damage(ds)
    with pytest.raises(InputFileError, match=message) as info:
        MotionStore.open(ds)
    assert str(info.value.path).endswith(culprit or "ds")


def test_missing_folder_and_partial_folder(tmp_path):
    with pytest.raises(InputFileError, match="not found"):
        MotionStore.open(tmp_path / "nothing")
    (tmp_path / "ds.partial").mkdir()
    with pytest.raises(InputFileError, match="re-run the build to finish"):
        MotionStore.open(tmp_path / "ds.partial")


def test_summary(tmp_path, seq_factory, write_dataset_dir):
    store = MotionStore.open(write_dataset_dir(tmp_path / "ds", seq_factory(8)))
    s = store.summary()
    assert s["counts"]["train"]["sequences"] == 4
    assert s["present_parts"]["face"] == 0.5 and s["present_parts"]["left_hand"] == 1.0
    assert s["modalities"] == {"speech": {"feature_dim": 2, "rate": 30.0}}
    assert s["caption_examples"][0].startswith("a person does action")
    json.dumps(s)


def test_resume_drops_damaged_and_temporary_shards(tmp_path, seq_factory):
    seqs = seq_factory(4)
    with pytest.raises(_Boom):
        _build(tmp_path / "ds", seqs, fail_after=3)
    shards = sorted((partial_dir_of(tmp_path / "ds") / "shards").glob("*.npz"))
    assert len(shards) == 3
    shards[0].write_bytes(b"half a zip")
    (shards[0].parent / ".leftover.partial.npz").write_bytes(b"")
    added: list[str] = []
    _build(tmp_path / "ds", seqs, added=added)
    assert len(added) == 2  # the damaged one and the never-built one
    _build(tmp_path / "ref", seqs)
    _same_dataset(tmp_path / "ds", tmp_path / "ref")


def test_add_outside_the_context_manager_is_refused(tmp_path, seq_factory):
    with pytest.raises(RuntimeError, match="inside"):
        _writer(tmp_path / "ds").add(**seq_factory(1)[0])
