"""Fuzzing the file loaders: whatever the bytes, a loader returns or raises a :class:`MotionCraftError`.

Inputs are random bytes or text, valid files with a few bytes flipped, inserted, deleted or cut off (mostly
in the header, where parsers branch), and for npz random dictionaries of arrays. Any other exception
(a ``zipfile``/``numpy``/``soundfile``/``bvhio`` error escaping) or a hang fails the test.
"""

from __future__ import annotations

import contextlib
import io
import signal
import sys
import tempfile
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
import torch
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from motioncraft.errors import MotionCraftError
from motioncraft.motion import layout
from motioncraft.motion.motion import Motion
from motioncraft.motion.smplx_io import load_motion, save_motion

FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
#: seconds one example may take before it counts as a hang
HANG_SECONDS = 20


class Hang(Exception):
    pass


@contextlib.contextmanager
def time_limit(seconds: float) -> Iterator[None]:
    """Raise :class:`Hang` in the main thread after ``seconds`` (bvhio loops forever on some files)."""
    if sys.platform == "win32":  # no SIGALRM
        yield
        return

    def expire(*_):
        raise Hang(f"the loader did not return within {seconds} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def loads_or_refuses(load: Callable[[Path], object], path: Path, data: bytes) -> None:
    """``load(path)`` returns or raises a one-line MotionCraftError; numpy warnings (an extra stderr line) fail."""
    path.write_bytes(data)
    with time_limit(HANG_SECONDS), warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        try:
            load(path)
        except MotionCraftError as exc:
            assert str(exc).strip() and "\n" not in str(exc), repr(str(exc))


@st.composite
def mutated(draw: st.DrawFn, seed: bytes, header: int = 64) -> bytes:
    """``seed`` with 1-6 byte edits (most in its first ``header`` bytes), sometimes cut short."""
    data = bytearray(seed)
    for _ in range(draw(st.integers(1, 6))):
        if not data:
            break
        where = draw(st.one_of(st.integers(0, min(header, len(data)) - 1), st.integers(0, len(data) - 1)))
        action = draw(st.sampled_from(["flip", "byte", "insert", "delete", "zero4", "ones4"]))
        if action == "flip":
            data[where] ^= 1 << draw(st.integers(0, 7))
        elif action == "byte":
            data[where] = draw(st.integers(0, 255))
        elif action == "insert":
            data[where:where] = draw(st.binary(min_size=1, max_size=8))
        elif action == "delete":
            del data[where : where + draw(st.integers(1, 8))]
        else:
            data[where : where + 4] = b"\x00" * 4 if action == "zero4" else b"\xff" * 4
    if draw(st.integers(0, 4)) == 0:
        data = data[: draw(st.integers(0, len(data)))]
    return bytes(data)


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


# ------------------------------------------------------------------------------------------------ npz
def _npz_bytes(convention: str) -> bytes:
    g = torch.Generator().manual_seed(1)
    motion = Motion(0.2 * torch.randn(4, layout.FRAME_DIM, generator=g), 30.0)
    with tempfile.TemporaryDirectory() as folder:
        return save_motion(motion, Path(folder) / "seed.npz", convention=convention).read_bytes()


NPZ_SEEDS = {name: _npz_bytes(name) for name in ("mc", "amass", "beat2")}


def test_the_npz_seeds_load(tmp_path):
    for name, data in NPZ_SEEDS.items():
        (tmp_path / f"{name}.npz").write_bytes(data)
        assert load_motion(tmp_path / f"{name}.npz").num_frames == 4, name


@FUZZ
@given(data=st.one_of(st.binary(max_size=600), st.binary(max_size=600).map(lambda b: b"PK\x03\x04" + b)))
@example(data=b"\x93NUMPY\x01\x00")
@example(data=b"PK\x05\x06" + b"\x00" * 18)  # an empty zip archive
def test_random_bytes_as_npz(work, data):
    loads_or_refuses(load_motion, work / "random.npz", data)


@FUZZ
@given(data=st.sampled_from(sorted(NPZ_SEEDS)).flatmap(lambda name: mutated(NPZ_SEEDS[name], header=128)))
def test_mutated_npz(work, data):
    loads_or_refuses(load_motion, work / "mutated.npz", data)


NPZ_KEYS = [
    "motion",
    "fps",
    "present",
    "meta",
    "format_version",
    "poses",
    "trans",
    "betas",
    "expressions",
    "mocap_frame_rate",
    "mocap_framerate",
    "root_orient",
    "pose_body",
    "pose_hand",
    "pose_jaw",
    "gender",
    "model",
    "surface_model_type",
    "motioncraft_present",
    "extra",
]
DTYPES = st.sampled_from([np.float32, np.float64, np.int64, np.uint8, np.bool_, np.complex64, "<U8", "S4"])
WIDTHS = st.sampled_from([0, 1, 3, 10, 50, 63, 90, 100, 156, 165, 300, 322])


@st.composite
def arrays(draw: st.DrawFn) -> np.ndarray:
    frames = draw(st.integers(0, 5))
    shape = draw(st.sampled_from([(), (frames,), (frames, draw(WIDTHS)), (1, frames, 3)]))
    dtype = draw(DTYPES)
    elements = None
    if np.dtype(dtype).kind == "f":
        elements = st.floats(allow_nan=True, allow_infinity=True, width=np.dtype(dtype).itemsize * 8)
    return draw(hnp.arrays(dtype, shape, elements=elements, fill=st.nothing() if elements is None else None))


@FUZZ
@given(contents=st.dictionaries(st.sampled_from(NPZ_KEYS), arrays(), min_size=1, max_size=6), pickled=st.booleans())
def test_random_dicts_of_arrays(work, contents, pickled):
    if pickled:  # an object array can only be stored as a pickle: the loader must refuse, not unpickle
        contents["motion"] = np.array([{"a": 1}, None], dtype=object)
    buffer = io.BytesIO()
    np.savez(buffer, **contents)
    loads_or_refuses(load_motion, work / "dict.npz", buffer.getvalue())


def test_a_pickled_object_array_is_refused_by_name(tmp_path):
    path = tmp_path / "pickled.npz"
    np.savez(path, motion=np.array([object()], dtype=object), fps=np.float64(30))
    with pytest.raises(MotionCraftError, match="pickled object"):
        load_motion(path)


# ------------------------------------------------------------------------------------------------ audio
def _audio_bytes(fmt: str, subtype: str | None) -> bytes:
    rate = 8000
    t = np.arange(int(0.25 * rate)) / rate
    buffer = io.BytesIO()
    sf.write(buffer, (0.3 * np.sin(2 * np.pi * 330 * t)).astype(np.float32), rate, format=fmt, subtype=subtype)
    return buffer.getvalue()


AUDIO_SEEDS = {
    "wav-pcm16": _audio_bytes("WAV", "PCM_16"),
    "wav-float": _audio_bytes("WAV", "FLOAT"),
    "flac": _audio_bytes("FLAC", "PCM_16"),
    "ogg": _audio_bytes("OGG", "VORBIS"),
}


def _load_audio(path: Path) -> object:
    from motioncraft.audio import load_audio

    return load_audio(path, target_sr=16000, max_seconds=60)


def test_the_audio_seeds_load(tmp_path):
    for name, data in AUDIO_SEEDS.items():
        (tmp_path / name).write_bytes(data)
        samples, _ = _load_audio(tmp_path / name)
        assert abs(len(samples) - 4000) < 100, name


def _float_wav(*values: float) -> bytes:
    samples = np.full(2000, 0.25, np.float32)
    samples[100 : 100 + len(values)] = values
    buffer = io.BytesIO()
    sf.write(buffer, samples, 8000, format="WAV", subtype="FLOAT")
    return buffer.getvalue()


@FUZZ
@given(data=st.sampled_from(sorted(AUDIO_SEEDS)).flatmap(lambda name: mutated(AUDIO_SEEDS[name], header=80)))
@example(data=_float_wav(3e38, 3e38))  # finite samples whose sum overflows
@example(data=_float_wav(np.inf, -np.inf))
@example(data=_float_wav(np.nan))
def test_mutated_audio(work, data):
    loads_or_refuses(_load_audio, work / "mutated.wav", data)


@FUZZ
@given(data=st.one_of(st.binary(max_size=400), st.binary(max_size=400).map(lambda b: b"RIFF\x00\x00\x00\x00WAVE" + b)))
def test_random_bytes_as_audio(work, data):
    loads_or_refuses(_load_audio, work / "random.wav", data)


# ------------------------------------------------------------------------------------------------ TextGrid
TEXTGRID = """File type = "ooTextFile"
Object class = "TextGrid"

xmin = 0
xmax = 2.5
tiers? <exists>
size = 2
item []:
    item [1]:
        class = "IntervalTier"
        name = "words"
        xmin = 0
        xmax = 2.5
        intervals: size = 3
        intervals [1]:
            xmin = 0
            xmax = 0.8
            text = ""
        intervals [2]:
            xmin = 0.8
            xmax = 1.6
            text = "hello"
        intervals [3]:
            xmin = 1.6
            xmax = 2.5
            text = "there"
    item [2]:
        class = "TextTier"
        name = "beats"
        xmin = 0
        xmax = 2.5
        points: size = 1
        points [1]:
            number = 1.2
            mark = "x"
"""


def _read_words(path: Path) -> object:
    from motioncraft.data.converters.textgrid import read_words

    return read_words(path)


def test_the_textgrid_seed_loads(tmp_path):
    (tmp_path / "seed.TextGrid").write_text(TEXTGRID)
    assert [w.text for w in _read_words(tmp_path / "seed.TextGrid")] == ["hello", "there"]


@FUZZ
@given(data=mutated(TEXTGRID.encode(), header=len(TEXTGRID)))
@example(data=TEXTGRID.replace('name = "words"', 'name = "beats"').encode())
@example(data=TEXTGRID.encode("utf-16"))
def test_mutated_textgrid(work, data):
    loads_or_refuses(_read_words, work / "mutated.TextGrid", data)


@FUZZ
@given(text=st.text(max_size=300))
def test_random_text_as_textgrid(work, text):
    loads_or_refuses(_read_words, work / "random.TextGrid", ('File type = "ooTextFile"\n' + text).encode())


# ------------------------------------------------------------------------------------------------ BVH
BVH = """HIERARCHY
ROOT pelvis
{
  OFFSET 0.0 0.9 0.0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT spine
  {
    OFFSET 0.0 0.1 0.0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT head
    {
      OFFSET 0.0 0.4 0.0
      CHANNELS 3 Zrotation Xrotation Yrotation
      End Site
      {
        OFFSET 0.0 0.1 0.0
      }
    }
  }
  JOINT left_hip
  {
    OFFSET 0.1 -0.05 0.0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0.0 -0.4 0.0
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.0333333
0.0 0.9 0.0 0.0 0.0 0.0 1.0 2.0 3.0 0.0 10.0 0.0 -5.0 0.0 0.0
0.0 0.9 0.1 1.0 0.0 0.0 2.0 3.0 4.0 0.0 12.0 0.0 -6.0 0.0 0.0
0.0 0.9 0.2 2.0 0.0 0.0 3.0 4.0 5.0 0.0 14.0 0.0 -7.0 0.0 0.0
"""


def _read_bvh(path: Path) -> object:
    from motioncraft.export import read_bvh

    return read_bvh(path)


def test_the_bvh_seed_loads(tmp_path):
    pytest.importorskip("bvhio")
    (tmp_path / "seed.bvh").write_text(BVH)
    assert _read_bvh(tmp_path / "seed.bvh").num_frames == 3


@st.composite
def mutated_bvh(draw: st.DrawFn) -> bytes:
    """Line-level edits (drop, duplicate, swap, replace a token) and then byte-level ones."""
    lines = BVH.splitlines()
    for _ in range(draw(st.integers(0, 4))):
        i = draw(st.integers(0, len(lines) - 1))
        action = draw(st.sampled_from(["drop", "dup", "swap", "token"]))
        if action == "drop":
            del lines[i]
        elif action == "dup":
            lines.insert(i, lines[i])
        elif action == "swap":
            j = draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
        else:
            tokens = lines[i].split() or [""]
            k = draw(st.integers(0, len(tokens) - 1))
            tokens[k] = draw(
                st.sampled_from(
                    [
                        "{",
                        "}",
                        "-1",
                        "0",
                        "1e309",
                        "nan",
                        "99999999",
                        "CHANNELS",
                        "JOINT",
                        "End",
                        "Site",
                        "Frames:",
                        "x",
                        "",
                    ]
                )
            )
            lines[i] = " ".join(tokens)
        if not lines:
            break
    text = ("\n".join(lines) + "\n").encode()
    return draw(mutated(text, header=len(text))) if draw(st.booleans()) else text


@FUZZ
@given(data=mutated_bvh())
def test_mutated_bvh(work, data):
    pytest.importorskip("bvhio")
    loads_or_refuses(_read_bvh, work / "mutated.bvh", data)


# ------------------------------------------------------------------------------------------------ recipes
def _recipe_seed() -> bytes:
    from motioncraft.recipes import find_recipe

    return find_recipe("t2m/tiny-synth").read_bytes()


RECIPE = _recipe_seed()


def _load_recipe(path: Path) -> object:
    from motioncraft.recipes import load_recipe

    return load_recipe(path)


@FUZZ
@given(data=mutated(RECIPE, header=len(RECIPE)))
@example(data=b"[" * 5000)
@example(data=b"a: " + b"{b: " * 3000)
@example(data=b"a: &x [*x]\n")
@example(data=b"modalities: [telepathy]\nmodel: {}\n")
@example(data=b"\xff\xfe\x00")
def test_mutated_recipe(work, data):
    loads_or_refuses(_load_recipe, work / "mutated.yaml", data)


@FUZZ
@given(text=st.text(max_size=300))
@example(text="a: ${oops")
@example(text="a: 1\na: 2\n")
def test_random_text_as_recipe(work, text):
    loads_or_refuses(_load_recipe, work / "random.yaml", text.encode("utf-8", "surrogatepass"))
