"""BEAT2: the real sample triplet end to end, audio/motion alignment, transcripts and bad inputs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from motioncraft.data.converters import beat2
from motioncraft.data.converters.textgrid import read_words, transcript
from motioncraft.data.store import MotionStore
from motioncraft.errors import InputFileError
from motioncraft.motion.layout import SLICES

REAL_ID = "2_scott_0_1_1"
TEXTGRID = """File type = "ooTextFile"
Object class = "TextGrid"

xmin = 0
xmax = {end}
tiers? <exists>
size = 1
item []:
    item [1]:
        class = "IntervalTier"
        name = "{tier}"
        xmin = 0
        xmax = {end}
        intervals: size = 3
        intervals [1]:
            xmin = 0
            xmax = 0.5
            text = ""
        intervals [2]:
            xmin = 0.5
            xmax = 1.0
            text = "hello"
        intervals [3]:
            xmin = 1.0
            xmax = {end}
            text = "world"
"""


def real_triplet(shared: Path) -> dict[str, Path]:
    root = shared / "beat2"
    files = {
        "motion": root / "smplxflame_30" / f"{REAL_ID}.npz",
        "audio": root / "wave16k" / f"{REAL_ID}.wav",
        "textgrid": root / "textgrid" / f"{REAL_ID}.TextGrid",
    }
    missing = [str(p) for p in files.values() if not p.is_file()]
    if missing:
        pytest.skip(f"real BEAT2 sample not available ({', '.join(missing)})")
    return files


def beat2_tree(root: Path, files: dict[str, dict[str, Path]], split_rows: list[str]) -> Path:
    """A BEAT2-shaped folder whose files are symlinks to ``files[id][kind]``."""
    for sub in (beat2.MOTION_DIR, beat2.AUDIO_DIR, beat2.TEXTGRID_DIR):
        (root / sub).mkdir(parents=True, exist_ok=True)
    names = {
        "motion": (beat2.MOTION_DIR, ".npz"),
        "audio": (beat2.AUDIO_DIR, ".wav"),
        "textgrid": (beat2.TEXTGRID_DIR, ".TextGrid"),
    }
    for seq_id, kinds in files.items():
        for kind, target in kinds.items():
            sub, ext = names[kind]
            (root / sub / f"{seq_id}{ext}").symlink_to(target.resolve())
    (root / beat2.SPLIT_CSV).write_text("id,type\n" + "\n".join(split_rows) + "\n")
    return root


@pytest.fixture(scope="module")
def real_store(tmp_path_factory) -> MotionStore:
    shared = Path(__file__).resolve().parents[3] / ".." / "shared" / "data"
    files = real_triplet(shared)
    tmp = tmp_path_factory.mktemp("beat2")
    src = beat2_tree(tmp / "src", {REAL_ID: files}, [f"{REAL_ID},train", "2_scott_0_2_2,additional"])
    return MotionStore.open(beat2.build(tmp / "ds", src=src, progress=False))


def synthetic_npz(path: Path, frames: int, seed: int = 0) -> Path:
    rng = np.random.default_rng(seed)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(
        path,
        poses=rng.normal(scale=0.1, size=(frames, 165)).astype(np.float32),
        trans=rng.normal(scale=0.1, size=(frames, 3)),
        betas=rng.normal(size=300).astype(np.float32),
        expressions=rng.normal(size=(frames, 100)),
        model=np.array("smplx2020"),
        gender=np.array("neutral"),
        mocap_frame_rate=np.array(30),
    )
    return path


def synthetic_source(tmp_path: Path, wav, *, frames: int, audio_s: float) -> Path:
    raw = tmp_path / "raw"
    tg = raw / "a.TextGrid"
    tg.parent.mkdir(parents=True, exist_ok=True)
    tg.write_text(TEXTGRID.format(end=audio_s, tier="words"))
    files = {"motion": synthetic_npz(raw / "a.npz", frames), "audio": wav(raw / "a.wav", audio_s), "textgrid": tg}
    return beat2_tree(tmp_path / "src", {"4_lawrence_0_1_1": files}, ["4_lawrence_0_1_1,val"])


# ------------------------------------------------------------------------------------------------ real sample
def test_real_sequence_frames_and_slices(real_store):
    assert len(real_store) == 1  # the 'additional' row is not used by default
    seq = real_store[0]
    assert seq.id == REAL_ID and seq.split == "train"
    assert seq.num_frames == 1906  # 63.5 s of motion; its audio (64.1 s) is longer, so nothing is cropped
    assert "cropped_frames" not in seq.meta and seq.meta["audio_seconds"] == pytest.approx(64.097, abs=1e-3)
    present = real_store.present(0)
    for slot in ("root_orient", "pose_body", "pose_hand", "pose_jaw", "face_expr", "trans"):
        assert present[SLICES[slot]].all(), slot
    for slot in ("face_shape", "betas"):
        assert not present[SLICES[slot]].any(), slot
        assert not real_store.motion(0)[:, SLICES[slot]].any(), slot
    raw = np.load(Path(seq.meta["source"]))
    np.testing.assert_allclose(real_store.motion(0)[:, SLICES["face_expr"]], raw["expressions"][:, :50], rtol=1e-6)
    np.testing.assert_allclose(seq.meta["betas"], raw["betas"][:10], atol=1e-6)
    assert seq.meta["speaker"] == "2"


def test_real_caption_and_speech_features(real_store):
    seq = real_store[0]
    (caption,) = seq.captions
    assert caption.startswith(
        "A person is giving a speech, and the content is the first thing i like to do on weekends"
    )
    assert caption.endswith(".")
    rate = real_store.modalities["speech"].rate
    feats = real_store.features(0, "speech")
    assert feats.shape[1] == 2
    assert abs(feats.shape[0] - round(seq.num_frames * rate / 30)) <= 1
    assert np.isfinite(feats).all() and feats[:, 0].std() > 0.1


def test_real_stats_have_the_authors_constant_dims_but_the_expression_swap(real_store, shared_data):
    path = shared_data / "motioncraft-stats" / "motioncraft_beats2_std.npy"
    if not path.is_file():
        pytest.skip(f"authors' BEAT2 statistics not available at {path}")
    theirs = np.load(path) < 1e-6
    ours = real_store.stats.var < 1e-12
    expected = theirs.copy()
    expected[SLICES["face_expr"]] = False  # they left the expression slot empty; we fill it
    expected[SLICES["face_shape"]] = True  # ... and put the expressions where we leave the face shape empty
    assert np.flatnonzero(theirs[SLICES["face_expr"]]).size == 50
    np.testing.assert_array_equal(ours, expected)


def test_keep_betas_stores_them_as_data(tmp_path, wav):
    src = synthetic_source(tmp_path, wav, frames=60, audio_s=2.0)
    store = MotionStore.open(beat2.build(tmp_path / "ds", src=src, keep_betas=True, progress=False))
    assert store.present(0)[SLICES["betas"]].all()
    raw_betas = np.load(src / beat2.MOTION_DIR / "4_lawrence_0_1_1.npz")["betas"][:10]
    np.testing.assert_allclose(store.motion(0)[0, SLICES["betas"]], raw_betas, rtol=1e-6)


# ------------------------------------------------------------------------------------------------ alignment
def test_slightly_short_audio_crops_the_motion(tmp_path, wav):
    src = synthetic_source(tmp_path, wav, frames=90, audio_s=2.8)  # motion 3.0 s
    store = MotionStore.open(beat2.build(tmp_path / "ds", src=src, progress=False))
    seq = store[0]
    assert seq.num_frames == 84 and seq.meta["cropped_frames"] == 6
    assert store.features(0, "speech").shape[0] == 84
    assert seq.split == "val" and seq.captions == ("A person is giving a speech, and the content is hello world.",)
    assert store.manifest["conversion"]["cropped_to_audio"] == ["4_lawrence_0_1_1"]


def test_much_shorter_audio_is_an_error_naming_both_durations(tmp_path, wav):
    src = synthetic_source(tmp_path, wav, frames=90, audio_s=2.0)
    with pytest.raises(
        InputFileError, match=r"4_lawrence_0_1_1\.wav: audio is 2\.00 s but its motion 4_lawrence_0_1_1\.npz is 3\.00 s"
    ):
        beat2.build(tmp_path / "ds", src=src, progress=False)


# ------------------------------------------------------------------------------------------------ bad inputs
def test_missing_files_are_one_error(tmp_path):
    src = tmp_path / "src"
    for sub in (beat2.MOTION_DIR, beat2.AUDIO_DIR, beat2.TEXTGRID_DIR):
        (src / sub).mkdir(parents=True)
    (src / beat2.SPLIT_CSV).write_text("id,type\n1_wayne_0_1_1,train\n1_wayne_0_2_2,test\n")
    (src / beat2.MOTION_DIR / "1_wayne_0_1_1.npz").write_bytes(b"")
    with pytest.raises(InputFileError) as err:
        beat2.build(tmp_path / "ds", src=src, progress=False)
    msg = str(err.value)
    assert "5 missing" in msg
    assert "wave16k/1_wayne_0_1_1.wav" in msg and "smplxflame_30/1_wayne_0_2_2.npz" in msg


def test_missing_folders_are_one_error(tmp_path):
    (tmp_path / "src").mkdir()
    with pytest.raises(InputFileError, match="4 missing: train_test_split.csv, smplxflame_30/, wave16k/, textgrid/"):
        beat2.build(tmp_path / "ds", src=tmp_path / "src", progress=False)


def test_split_file_errors(tmp_path):
    csv = tmp_path / "train_test_split.csv"
    csv.write_text("id,type\na,train\nb,holdout\n")
    with pytest.raises(InputFileError, match="line 3: unknown type 'holdout'"):
        beat2.read_split(csv)
    csv.write_text("name,kind\n")
    with pytest.raises(InputFileError, match="columns id,type"):
        beat2.read_split(csv)
    csv.write_text("id,type\na,train\nb,additional\n")
    assert beat2.read_split(csv) == {"a": "train"}
    assert beat2.read_split(csv, include_additional=True) == {"a": "train", "b": "train"}


def test_speaker_filter(tmp_path, wav):
    src = synthetic_source(tmp_path, wav, frames=60, audio_s=2.0)
    with pytest.raises(Exception, match="no sequences selected for speakers 2"):
        beat2.build(tmp_path / "ds", src=src, speakers="2", progress=False)


def test_corrupt_motion_names_the_file(tmp_path, wav):
    src = synthetic_source(tmp_path, wav, frames=60, audio_s=2.0)
    motion = src / beat2.MOTION_DIR / "4_lawrence_0_1_1.npz"
    motion.unlink()
    motion.write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(InputFileError, match="4_lawrence_0_1_1.npz"):
        beat2.build(tmp_path / "ds", src=src, progress=False)
    assert not (tmp_path / "ds").exists()


# ------------------------------------------------------------------------------------------------ TextGrid
def test_real_textgrid_words(shared_data):
    path = shared_data / "beat2" / "textgrid" / f"{REAL_ID}.TextGrid"
    if not path.is_file():
        pytest.skip(f"real BEAT2 TextGrid not available at {path}")
    words = read_words(path)
    assert len(words) > 100 and words[0].text == "the" and words[0].start == pytest.approx(1.42)
    assert all(a.start <= b.start for a, b in zip(words, words[1:], strict=False))
    assert transcript(words).startswith("the first thing i like to do")


@pytest.mark.parametrize("encoding", ["utf-8", "utf-8-sig", "utf-16-le", "utf-16"])
def test_textgrid_encodings(tmp_path, encoding):
    path = tmp_path / "x.TextGrid"
    text = TEXTGRID.format(end=2.0, tier="words")
    data = text.encode(encoding)
    path.write_bytes(b"\xff\xfe" + data if encoding == "utf-16-le" else data)
    assert transcript(read_words(path)) == "hello world"


def test_textgrid_errors(tmp_path):
    path = tmp_path / "x.TextGrid"
    path.write_text(TEXTGRID.format(end=2.0, tier="phones"))
    with pytest.raises(InputFileError, match="no 'words' tier \\(tiers: 'phones'\\)"):
        read_words(path)
    path.write_text("this is not a textgrid\n")
    with pytest.raises(InputFileError, match="x.TextGrid: is not a readable Praat TextGrid"):
        read_words(path)
    path.write_bytes(b"\x00\xff\xfe\x80garbage")
    with pytest.raises(InputFileError, match="x.TextGrid"):
        read_words(path)
    with pytest.raises(InputFileError, match="does not exist"):
        read_words(tmp_path / "gone.TextGrid")
