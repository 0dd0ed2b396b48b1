"""SMPL-X npz IO: AMASS and BEAT2 conventions, the native format, and every bad input."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import torch

from motioncraft.errors import ConfigError, InputFileError
from motioncraft.motion import layout
from motioncraft.motion.motion import Motion
from motioncraft.motion.smplx_io import detect_convention, load_motion, save_motion

BEAT2_SAMPLE = (
    Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "beat2" / "smplxflame_30" / "2_scott_0_1_1.npz"
)
AMASS_PRESENT = ("root_orient", "pose_body", "pose_hand", "pose_jaw", "trans", "betas")
BEAT2_PRESENT = (*AMASS_PRESENT, "face_expr")


def _rng() -> np.random.Generator:
    return np.random.default_rng(0)


def _amass_arrays(n: int = 10, **extra: object) -> dict[str, object]:
    rng = _rng()
    return {
        "poses": rng.normal(size=(n, 165)),
        "trans": rng.normal(size=(n, 3)),
        "betas": rng.normal(size=16),
        "mocap_frame_rate": np.float64(120.0),
        "gender": np.array("female"),
        **extra,
    }


def _beat2_arrays(n: int = 10, **extra: object) -> dict[str, object]:
    rng = _rng()
    return {
        "poses": rng.normal(size=(n, 165)).astype(np.float32),
        "trans": rng.normal(size=(n, 3)),
        "betas": rng.normal(size=300).astype(np.float32),
        "expressions": rng.normal(size=(n, 100)),
        "model": np.array("smplx2020"),
        "gender": np.array("neutral"),
        "mocap_frame_rate": np.int32(30),
        **extra,
    }


def _write(tmp_path: Path, arrays: dict[str, object], name: str = "clip.npz") -> Path:
    path = tmp_path / name
    np.savez(path, **{k: v for k, v in arrays.items() if v is not None})
    return path


def _present(*slots: str) -> torch.Tensor:
    return layout.dim_mask(list(slots))


# --------------------------------------------------------------------------- AMASS
def test_amass_poses_are_placed_in_mc_bench_slots(tmp_path: Path) -> None:
    arrays = _amass_arrays()
    m = load_motion(_write(tmp_path, arrays))
    poses = arrays["poses"].astype(np.float32)
    assert m.num_frames == 10 and m.fps == 120.0
    np.testing.assert_array_equal(m.root_orient.numpy(), poses[:, 0:3])
    np.testing.assert_array_equal(m.slot("pose_body").numpy(), poses[:, 3:66])
    np.testing.assert_array_equal(m.pose_jaw.numpy(), poses[:, 66:69])
    np.testing.assert_array_equal(m.slot("pose_hand").numpy(), poses[:, 75:165])  # eyes 69:75 dropped
    np.testing.assert_array_equal(m.trans.numpy(), arrays["trans"].astype(np.float32))
    np.testing.assert_array_equal(m.betas.numpy(), np.tile(arrays["betas"][:10].astype(np.float32), (10, 1)))
    assert (m.face_expr == 0).all() and (m.face_shape == 0).all()
    assert torch.equal(m.present, _present(*AMASS_PRESENT))
    assert m.meta == {"source": "amass", "gender": "female"}


@pytest.mark.parametrize(
    "gender",
    ["male", b"male", np.bytes_(b"male"), np.array("male"), np.array(b"male"), np.array(["male"])],
    ids=["str", "bytes", "np.bytes_", "0d-str", "0d-bytes", "1-elem"],
)
def test_amass_gender_as_str_or_bytes(tmp_path: Path, gender: object) -> None:
    assert load_motion(_write(tmp_path, _amass_arrays(gender=gender))).meta["gender"] == "male"


def test_amass_legacy_frame_rate_key_and_missing_betas(tmp_path: Path) -> None:
    arrays = _amass_arrays(mocap_frame_rate=None, mocap_framerate=np.array(60.0), betas=None)
    m = load_motion(_write(tmp_path, arrays))
    assert m.fps == 60.0
    assert not m.is_present("betas") and (m.betas == 0).all()


def test_amass_split_keys(tmp_path: Path) -> None:
    rng = _rng()
    n = 6
    split = {k: rng.normal(size=(n, w)) for k, w in (("root_orient", 3), ("pose_body", 63))}
    base = {"trans": np.zeros((n, 3)), "mocap_frame_rate": 30.0}
    m = load_motion(_write(tmp_path, {**split, **base}, "body.npz"))
    np.testing.assert_array_equal(m.slot("pose_body").numpy(), split["pose_body"].astype(np.float32))
    assert torch.equal(m.present, _present("root_orient", "pose_body", "trans"))  # no hands, no jaw in the file
    full = {
        **split,
        "pose_hand": rng.normal(size=(n, 90)),
        "pose_jaw": rng.normal(size=(n, 3)),
        "pose_eye": np.ones((n, 6)),
    }
    m = load_motion(_write(tmp_path, {**full, **base}, "full.npz"), convention="amass")
    np.testing.assert_array_equal(m.slot("pose_hand").numpy(), full["pose_hand"].astype(np.float32))
    np.testing.assert_array_equal(m.pose_jaw.numpy(), full["pose_jaw"].astype(np.float32))
    assert m.is_present("pose_hand") and m.is_present("pose_jaw")


@pytest.mark.parametrize(("width", "kept"), [(16, 10), (10, 10), (300, 10), (8, 8)])
def test_betas_first_ten_or_zero_padded(tmp_path: Path, width: int, kept: int) -> None:
    betas = np.arange(1, width + 1, dtype=np.float64)
    m = load_motion(_write(tmp_path, _amass_arrays(betas=betas)))
    expected = np.zeros(10, dtype=np.float32)
    expected[:kept] = betas[:kept]
    np.testing.assert_array_equal(m.betas[0].numpy(), expected)


def test_per_frame_betas(tmp_path: Path) -> None:
    betas = np.arange(10 * 16, dtype=np.float64).reshape(10, 16)
    m = load_motion(_write(tmp_path, _amass_arrays(betas=betas)))
    np.testing.assert_array_equal(m.betas.numpy(), betas[:, :10].astype(np.float32))


# --------------------------------------------------------------------------- BEAT2
def test_beat2_expressions_fill_the_expression_slot(tmp_path: Path) -> None:
    arrays = _beat2_arrays()
    m = load_motion(_write(tmp_path, arrays))
    assert m.meta == {"source": "beat2", "gender": "neutral", "model": "smplx2020"}
    assert m.fps == 30.0
    np.testing.assert_array_equal(m.face_expr.numpy(), arrays["expressions"][:, :50].astype(np.float32))
    assert (m.face_shape == 0).all()
    assert torch.equal(m.present, _present(*BEAT2_PRESENT))


def test_real_beat2_file_loads() -> None:
    if not BEAT2_SAMPLE.is_file():
        pytest.skip(f"BEAT2 sample not found at {BEAT2_SAMPLE} (team-only sample data; DESIGN.md §10)")
    m = Motion.load(BEAT2_SAMPLE)
    with np.load(BEAT2_SAMPLE, allow_pickle=False) as raw:
        expressions, poses, trans = raw["expressions"], raw["poses"], raw["trans"]
    assert m.num_frames == 1906 and m.fps == 30.0
    assert m.meta["source"] == "beat2" and m.meta["model"] == "smplx2020"
    np.testing.assert_array_equal(m.face_expr.numpy(), expressions[:, :50].astype(np.float32))
    np.testing.assert_array_equal(m.slot("pose_hand").numpy(), poses[:, 75:165])
    np.testing.assert_array_equal(m.trans.numpy(), trans.astype(np.float32))
    assert m.is_present("face_expr") and m.is_present("pose_hand")
    assert not m.is_present("face_shape")


# --------------------------------------------------------------------------- round trips
def _motion_for(slots: tuple[str, ...], fps: float = 30.0, n: int = 9) -> Motion:
    gen = torch.Generator().manual_seed(1)
    present = _present(*slots)
    data = torch.randn(n, layout.FRAME_DIM, generator=gen) * present
    data[:, layout.SLICES["betas"]] = torch.randn(10, generator=gen)  # one body shape
    return Motion(data, fps, present, {"gender": "male"})


@pytest.mark.parametrize(("convention", "slots"), [("amass", AMASS_PRESENT), ("beat2", BEAT2_PRESENT)])
def test_round_trip(tmp_path: Path, convention: str, slots: tuple[str, ...]) -> None:
    m = _motion_for(slots, fps=60.0)
    path = m.save(tmp_path / f"{convention}.npz", convention)
    assert detect_convention(np.load(path, allow_pickle=False).files) == convention
    back = Motion.load(path)
    assert torch.equal(back.data, m.data)  # float32 values survive bit-exactly
    assert back.fps == 60.0 and torch.equal(back.present, m.present)
    assert back.meta["gender"] == "male" and back.meta["source"] == convention


def test_written_files_follow_the_conventions(tmp_path: Path) -> None:
    m = _motion_for(BEAT2_PRESENT)
    with np.load(save_motion(m, tmp_path / "b.npz", convention="beat2"), allow_pickle=False) as z:
        assert z["poses"].shape == (9, 165) and z["expressions"].shape == (9, 100)
        assert z["betas"].shape == (300,) and str(z["model"]) == "smplx2020" and int(z["mocap_frame_rate"]) == 30
    with np.load(save_motion(m, tmp_path / "a.npz", convention="amass"), allow_pickle=False) as z:
        assert z["poses"].shape == (9, 165) and (z["poses"][:, 69:75] == 0).all()
        np.testing.assert_array_equal(z["pose_body"], z["poses"][:, 3:66])
        assert float(z["mocap_frame_rate"]) == 30.0 and str(z["gender"]) == "male"


def test_absent_slots_stay_absent_through_smplx_files(tmp_path: Path) -> None:
    # A face-less motion written as BEAT2 gets zero expressions; they must not come back as data.
    m = _motion_for(AMASS_PRESENT)
    back = Motion.load(m.save(tmp_path / "b.npz", "beat2"))
    assert not back.is_present("face_expr") and torch.equal(back.data, m.data)


def test_unknown_convention_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="amass, beat2|mc, amass, beat2"):
        _motion_for(AMASS_PRESENT).save(tmp_path / "x.npz", "fbx")
    with pytest.raises(ConfigError):
        load_motion(tmp_path / "x.npz", convention="smpl")
    assert not any(tmp_path.iterdir())


# --------------------------------------------------------------------------- bad inputs
def _truncate(tmp_path: Path, source: Path) -> Path:
    raw = source.read_bytes()
    out = tmp_path / "cut.npz"
    out.write_bytes(raw[: len(raw) // 2])
    return out


def _pickled(tmp_path: Path) -> Path:
    path = tmp_path / "pickled.npz"
    np.savez(path, poses=np.array([{"evil": 1}], dtype=object), trans=np.zeros((1, 3)), mocap_frame_rate=30.0)
    return path


def _nan_at(key: str, frame: int, value: float) -> Callable[[Path], Path]:
    def make(tmp_path: Path) -> Path:
        arrays = _beat2_arrays()
        arrays[key] = arrays[key].copy()
        arrays[key][frame, 1] = value
        return _write(tmp_path, arrays)

    return make


BAD_FILES: dict[str, tuple[Callable[[Path], Path], tuple[str, ...]]] = {
    "missing": (lambda p: p / "nope.npz", ("does not exist",)),
    "directory": (lambda p: (p / "d.npz").mkdir() or p / "d.npz", ("is a directory",)),
    "text": (lambda p: (p / "t.npz").write_text("poses,trans\n1,2\n") and p / "t.npz", ("not an .npz archive",)),
    "npy": (lambda p: np.save(p / "a.npy", np.zeros(3)) or p / "a.npy", (".npy array",)),
    "truncated": (lambda p: _truncate(p, _write(p, _beat2_arrays(200), "full.npz")), ("truncated",)),
    "empty zip": (lambda p: _write(p, {}), ("not a recognised motion npz", "keys: none")),
    "no trans": (lambda p: _write(p, _amass_arrays(trans=None)), ("missing key(s) 'trans'", "amass convention")),
    "no fps": (
        lambda p: _write(p, _amass_arrays(mocap_frame_rate=None)),
        ("'mocap_frame_rate' or 'mocap_framerate'", "amass"),
    ),
    "no body": (
        lambda p: _write(p, {"root_orient": np.zeros((3, 3)), "trans": np.zeros((3, 3)), "mocap_frame_rate": 30.0}),
        ("'poses' or 'root_orient' + 'pose_body'",),
    ),
    "smplh": (
        lambda p: _write(p, _amass_arrays(poses=np.zeros((10, 156)))),
        ("SMPL-H (156 values per frame", "expected SMPL-X 165"),
    ),
    "width 99": (lambda p: _write(p, _amass_arrays(poses=np.zeros((10, 99)))), ("99 values per frame", "SMPL-X 165")),
    "1-d poses": (lambda p: _write(p, _amass_arrays(poses=np.zeros(165))), ("'poses' must be 2-D",)),
    "lengths": (
        lambda p: _write(p, _amass_arrays(trans=np.zeros((9, 3)))),
        ("'trans' has 9 frames but 'poses' has 10",),
    ),
    "expr lengths": (
        lambda p: _write(p, _beat2_arrays(expressions=np.zeros((12, 100)))),
        ("'expressions' has 12 frames but 'poses' has 10",),
    ),
    "zero frames": (lambda p: _write(p, _amass_arrays(0)), ("0 frames",)),
    "nan": (_nan_at("trans", 7, np.nan), ("'trans'", "non-finite", "frame 7")),
    "inf": (_nan_at("expressions", 3, np.inf), ("'expressions'", "inf", "frame 3")),
    "nan betas": (lambda p: _write(p, _amass_arrays(betas=np.full(16, np.nan))), ("'betas'", "non-finite")),
    "pickled": (_pickled, ("contains a pickled object array; refusing to unpickle", "'poses'")),
    "string poses": (lambda p: _write(p, _amass_arrays(poses=np.array([["a"] * 165]))), ("must hold numbers",)),
    "bad fps": (lambda p: _write(p, _amass_arrays(mocap_frame_rate=0.0)), ("positive frame rate",)),
    "fps array": (lambda p: _write(p, _amass_arrays(mocap_frame_rate=np.array([30.0, 60.0]))), ("single number",)),
    "int gender": (lambda p: _write(p, _amass_arrays(gender=np.int64(1))), ("'gender' must be a string",)),
    "bad betas": (lambda p: _write(p, _amass_arrays(betas=np.zeros((3, 16)))), ("'betas' must have shape",)),
    "bad hint": (lambda p: _write(p, _amass_arrays(motioncraft_present=np.ones(322))), ("motioncraft_present",)),
    "mc width": (lambda p: _write(p, {"motion": np.zeros((4, 300), np.float32), "fps": 30.0}), ("300 values",)),
    "mc nan": (
        lambda p: _write(p, {"motion": np.full((4, 322), np.nan, np.float32), "fps": 30.0}),
        ("'motion'", "frame 0"),
    ),
    "mc overflow": (
        lambda p: _write(p, {"motion": np.full((2, 322), 1e300), "fps": 30.0}),
        ("too large for float32",),
    ),
    "mc present": (
        lambda p: _write(p, {"motion": np.zeros((4, 322), np.float32), "fps": 30.0, "present": np.ones(5, bool)}),
        ("'present' must be a (322,) bool array",),
    ),
    "mc meta": (
        lambda p: _write(p, {"motion": np.zeros((4, 322), np.float32), "fps": 30.0, "meta": np.array("{oops")}),
        ("'meta' is not valid JSON",),
    ),
    "mc meta list": (
        lambda p: _write(p, {"motion": np.zeros((4, 322), np.float32), "fps": 30.0, "meta": np.array("[1]")}),
        ("'meta' must be a JSON object",),
    ),
    "mc newer": (
        lambda p: _write(p, {"motion": np.zeros((4, 322), np.float32), "fps": 30.0, "format_version": 99}),
        ("newer MotionCraft",),
    ),
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_bad_file_raises_input_file_error(tmp_path: Path, case: str) -> None:
    make, phrases = BAD_FILES[case]
    path = make(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    with pytest.raises(InputFileError) as info:
        load_motion(path)
    message = str(info.value)
    assert info.value.path == path and message.startswith(str(path))
    assert "\n" not in message
    for phrase in phrases:
        assert phrase in message, (phrase, message)
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # loading writes nothing


def test_forced_beat2_convention_reports_missing_expressions(tmp_path: Path) -> None:
    path = _write(tmp_path, _amass_arrays())
    with pytest.raises(InputFileError, match=r"missing key\(s\) 'expressions' expected in the beat2 convention"):
        load_motion(path, convention="beat2")


def test_truncated_real_beat2_file(tmp_path: Path) -> None:
    if not BEAT2_SAMPLE.is_file():
        pytest.skip(f"BEAT2 sample not found at {BEAT2_SAMPLE} (team-only sample data; DESIGN.md §10)")
    with pytest.raises(InputFileError, match="truncated or corrupt"):
        load_motion(_truncate(tmp_path, BEAT2_SAMPLE))


def test_corrupt_member_is_reported(tmp_path: Path) -> None:
    # Damage the stored array bytes but keep the zip directory intact.
    path = _write(tmp_path, _amass_arrays(200))
    raw = bytearray(path.read_bytes())
    start = raw.find(b"\x93NUMPY", raw.find(b"poses.npy"))
    raw[start : start + 8] = b"garbage!"
    path.write_bytes(bytes(raw))
    with pytest.raises(InputFileError, match="'poses'"):
        load_motion(path)


def test_detect_convention() -> None:
    assert detect_convention(["motion", "fps"]) == "mc"
    assert detect_convention(["poses", "expressions", "trans"]) == "beat2"
    assert detect_convention(["poses", "trans"]) == "amass"
    assert detect_convention(["root_orient", "pose_body"]) == "amass"
    assert detect_convention(["joints"]) is None
