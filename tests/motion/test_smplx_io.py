"""SMPL-X npz IO: AMASS and BEAT2 conventions, the native format, and every bad input."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from motioncraft.errors import ConfigError, InputFileError
from motioncraft.motion import layout
from motioncraft.motion.motion import Motion
from motioncraft.motion.smplx_io import DEFAULT_CONVENTION, detect_convention, load_motion, save_motion
from motioncraft.skeleton.fk import joint_positions
from motioncraft.skeleton.rest_pose import rest_joints
from motioncraft.testing.numerics import assert_close_ulps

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
def _independent_z_to_y(root_orient: np.ndarray, trans: np.ndarray, betas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """AMASS's Z-up root and translation expressed Y-up, with scipy's rotations (not MotionCraft's)."""
    turn = Rotation.from_rotvec([-math.pi / 2, 0.0, 0.0])  # Z-up -> Y-up
    pelvis = rest_joints(torch.from_numpy(betas), dtype=torch.float64)[..., 0, :].numpy()  # the root turns about it
    root = (turn * Rotation.from_rotvec(root_orient)).as_rotvec()
    return root, turn.apply(pelvis + trans) - pelvis


def test_amass_poses_are_placed_in_mc_bench_slots(tmp_path: Path) -> None:
    arrays = _amass_arrays()
    m = load_motion(_write(tmp_path, arrays))
    poses = arrays["poses"].astype(np.float32)
    assert m.num_frames == 10 and m.fps == 120.0
    np.testing.assert_array_equal(m.slot("pose_body").numpy(), poses[:, 3:66])
    np.testing.assert_array_equal(m.pose_jaw.numpy(), poses[:, 66:69])
    np.testing.assert_array_equal(m.slot("pose_hand").numpy(), poses[:, 75:165])  # eyes 69:75 dropped
    np.testing.assert_array_equal(m.betas.numpy(), np.tile(arrays["betas"][:10].astype(np.float32), (10, 1)))
    # the root and translation come turned from AMASS's Z-up into our Y-up world
    root, trans = _independent_z_to_y(arrays["poses"][:, 0:3], arrays["trans"], arrays["betas"][:10])
    same = Rotation.from_rotvec(m.root_orient.double().numpy()).inv() * Rotation.from_rotvec(root)
    assert same.magnitude().max() < 1e-6  # radians: float32 rounding of the stored axis-angle
    # float64 computed in another order, then rounded to float32: within 1 ULP of |trans| (2 for safety)
    assert_close_ulps(m.trans, trans.astype(np.float32), ulps=2, scale=np.abs(trans).max(axis=0))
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
    root, _ = _independent_z_to_y(split["root_orient"], base["trans"], np.zeros(10))
    assert (
        Rotation.from_rotvec(m.root_orient.double().numpy()).inv() * Rotation.from_rotvec(root)
    ).magnitude().max() < 1e-6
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
        pytest.skip(f"BEAT2 sample not found at {BEAT2_SAMPLE} (team-only sample data; docs/design.md §10)")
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
    turned = ("root_orient", "trans") if convention == "amass" else ()
    for slot in layout.SLICES:
        if slot in turned:
            # turned to Z-up and back in float64 between two float32 roundings: <= 1 ULP of the slot's values
            assert_close_ulps(back.slot(slot), m.slot(slot), ulps=2, scale=m.slot(slot).abs().max().clamp(min=1.0))
        else:
            assert torch.equal(back.slot(slot), m.slot(slot)), slot  # float32 values survive bit-exactly
    assert back.fps == 60.0 and torch.equal(back.present, m.present)
    assert back.meta["gender"] == "male" and back.meta["source"] == convention


HEAD, FEET = 15, [10, 11]


def _standing(frames: int = 3) -> Motion:
    """A person standing still in MotionCraft's Y-up world, soles on the floor y = 0, facing +Z."""
    data = torch.zeros(frames, layout.FRAME_DIM)
    data[:, layout.SLICES["trans"]] = torch.tensor([0.5, 1.30, -0.25])  # the rest soles are at y = -1.30
    data[:, layout.SLICES["betas"]] = torch.linspace(-0.5, 0.5, 10)
    return Motion(data)


def _z_up_head_and_feet(path: Path, frame: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Head and mean foot joint of a zero-body-pose frame of an AMASS npz, read as a Z-up tool does:
    numpy and scipy only (no MotionCraft reader), ``R(root_orient) (J - J0) + J0 + trans`` on the rest joints."""
    with np.load(path, allow_pickle=False) as z:
        assert not z["poses"][frame, 3:].any()  # zero body pose: the rest skeleton, rotated by the root only
        root, trans, betas = z["root_orient"][frame], z["trans"][frame], z["betas"]
    rest = rest_joints(torch.from_numpy(betas), dtype=torch.float64).numpy()
    world = Rotation.from_rotvec(root).apply(rest - rest[0]) + rest[0] + trans
    return world[HEAD], world[FEET].mean(axis=0)


def test_amass_files_are_written_z_up(tmp_path: Path) -> None:
    path = _standing().save(tmp_path / "standing.npz", "amass")
    with np.load(path, allow_pickle=False) as z:
        np.testing.assert_allclose(z["root_orient"], [[math.pi / 2, 0, 0]] * 3, atol=1e-6)  # AMASS's upright
        np.testing.assert_array_equal(z["poses"][:, 0:3], z["root_orient"])
    head, feet = _z_up_head_and_feet(path)
    assert head[2] - feet[2] > 1.3  # head ~1.55 m above the feet along +Z
    assert np.hypot(*(head[:2] - feet[:2])) < 0.1  # ... and straight above them


def test_a_hand_built_amass_standing_figure_reads_upright(tmp_path: Path) -> None:
    frames = 4
    poses = np.zeros((frames, 165))
    poses[:, 0:3] = [math.pi / 2, 0.0, 0.0]  # how AMASS stores a person standing in its Z-up world
    trans = np.tile([0.2, 0.3, 0.95], (frames, 1))
    path = _write(
        tmp_path,
        {
            "poses": poses,
            "trans": trans,
            "betas": np.zeros(16),
            "mocap_frame_rate": 120.0,
            "gender": np.bytes_(b"neutral"),
        },
    )
    m = load_motion(path)
    torch.testing.assert_close(m.root_orient, torch.zeros(frames, 3), atol=1e-6, rtol=0)
    joints = joint_positions(m.data.double())
    assert (joints[:, HEAD, 1] - joints[:, FEET, 1].mean(dim=1) > 1.3).all()  # upright along our +Y


def test_real_beat2_sample_is_y_up() -> None:
    """BEAT2's files are in the SMPL-X frame (+Y up): read without turning, the speaker stands along +Y."""
    if not BEAT2_SAMPLE.is_file():
        pytest.skip(f"BEAT2 sample not found at {BEAT2_SAMPLE} (team-only sample data)")
    m = load_motion(BEAT2_SAMPLE)
    with np.load(BEAT2_SAMPLE, allow_pickle=False) as raw:
        np.testing.assert_array_equal(m.root_orient.numpy(), raw["poses"][:, 0:3])  # no change of axes
    joints = joint_positions(m.data[::30].double())
    up = (joints[:, HEAD] - joints[:, FEET].mean(dim=1)).mean(dim=0)
    assert up[1] > 1.2 and abs(up[0]) < 0.3 and abs(up[2]) < 0.3, up


def test_one_default_convention_for_api_and_cli(tmp_path: Path) -> None:
    import inspect

    from motioncraft.cli.generate import build_parser
    from motioncraft.export import export_format_for

    assert DEFAULT_CONVENTION == "amass"
    assert inspect.signature(Motion.save).parameters["convention"].default == DEFAULT_CONVENTION
    assert inspect.signature(save_motion).parameters["convention"].default == DEFAULT_CONVENTION
    assert build_parser().get_default("npz_convention") == DEFAULT_CONVENTION
    assert export_format_for(tmp_path / "x.npz") == DEFAULT_CONVENTION
    path = _standing().save(tmp_path / "default.npz")
    assert detect_convention(np.load(path, allow_pickle=False).files) == "amass"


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
    assert not back.is_present("face_expr") and torch.equal(back.data, m.data)  # Y-up as we are: no rounding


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


def _central_entry_patched(offset: int, value: bytes, member: str | None = None) -> Callable[[Path], Path]:
    """An npz whose zip central-directory entries (of ``member``, or all) have ``value`` at ``offset``."""

    def make(tmp_path: Path) -> Path:
        path = _write(tmp_path, _amass_arrays(50), "patched.npz")
        raw = bytearray(path.read_bytes())
        at = raw.find(b"PK\x01\x02")
        while at >= 0:
            name_len = int.from_bytes(raw[at + 28 : at + 30], "little")
            if member is None or raw[at + 46 : at + 46 + name_len] == member.encode():
                raw[at + offset : at + offset + len(value)] = value
            at = raw.find(b"PK\x01\x02", at + 4)
        path.write_bytes(bytes(raw))
        return path

    return make


BAD_FILES: dict[str, tuple[Callable[[Path], Path], tuple[str, ...]]] = {
    "missing": (lambda p: p / "nope.npz", ("does not exist",)),
    "directory": (lambda p: (p / "d.npz").mkdir() or p / "d.npz", ("is a directory",)),
    "text": (lambda p: (p / "t.npz").write_text("poses,trans\n1,2\n") and p / "t.npz", ("not an .npz archive",)),
    "npy": (lambda p: np.save(p / "a.npy", np.zeros(3)) or p / "a.npy", (".npy array",)),
    "truncated": (lambda p: _truncate(p, _write(p, _beat2_arrays(200), "full.npz")), ("truncated",)),
    "empty zip": (lambda p: _write(p, {}), ("not a recognised motion npz", "keys: none")),
    # zipfile raises NotImplementedError, not BadZipFile, for these (found by tests/fuzz)
    "zip version 25.5": (_central_entry_patched(6, b"\xff"), ("truncated or corrupt", "zip file version 25.5")),
    "compression method": (_central_entry_patched(10, b"\x63\x00", "poses.npy"), ("'poses'", "compression")),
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
        pytest.skip(f"BEAT2 sample not found at {BEAT2_SAMPLE} (team-only sample data; docs/design.md §10)")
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
