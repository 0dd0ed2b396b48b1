"""The Motion object: validation, slot views, parts, crop/resample, native save/load."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import torch

from motioncraft.errors import OutputExistsError
from motioncraft.motion import layout
from motioncraft.motion.motion import Motion


def _motion(num_frames: int = 12, fps: float = 30.0, **kw) -> Motion:
    gen = torch.Generator().manual_seed(0)
    return Motion(torch.randn(num_frames, layout.FRAME_DIM, generator=gen), fps, **kw)


def test_defaults_and_sizes() -> None:
    m = _motion(45, 30)
    assert m.num_frames == len(m) == 45
    assert m.seconds == pytest.approx(1.5)
    assert m.fps == 30.0 and isinstance(m.fps, float)
    assert m.present.dtype == torch.bool and m.present.all()
    assert m.meta == {}
    assert m.present_slots == tuple(layout.SLICES)
    assert "frames=45" in repr(m) and "fps=30" in repr(m)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"data": torch.zeros(5, 321)}, r"shape \(F, 322\)"),
        ({"data": torch.zeros(2, 5, 322)}, r"shape \(F, 322\)"),
        ({"data": torch.zeros(0, 322)}, "0 frames"),
        ({"data": torch.zeros(5, 322, dtype=torch.float64)}, "float32"),
        ({"data": [[0.0] * 322]}, "torch.Tensor"),
        ({"fps": 0}, "fps"),
        ({"fps": float("inf")}, "fps"),
        ({"fps": True}, "fps"),
        ({"present": torch.ones(322)}, "bool"),
        ({"present": torch.ones(321, dtype=torch.bool)}, "bool"),
        ({"meta": {"gender": None}}, "meta"),
        ({"meta": {1: "x"}}, "meta"),
    ],
)
def test_construction_rejects_programmer_errors(kwargs: dict, match: str) -> None:
    args = {"data": torch.zeros(5, layout.FRAME_DIM), "fps": 30.0, **kwargs}
    with pytest.raises(ValueError, match=match):
        Motion(**args)


def test_non_finite_value_is_located() -> None:
    data = torch.zeros(6, layout.FRAME_DIM)
    data[4, 310] = float("nan")
    with pytest.raises(ValueError, match=r"frame 4 in 'trans' \(dim 310\)"):
        Motion(data)


def test_fields_are_frozen_and_meta_is_copied() -> None:
    meta = {"gender": "male"}
    m = _motion(meta=meta)
    meta["gender"] = "female"
    assert m.meta["gender"] == "male"
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.fps = 60.0  # type: ignore[misc]


def test_slot_accessors_are_shaped_views() -> None:
    m = _motion(7)
    shapes = {
        "root_orient": (7, 3),
        "pose_body": (7, 21, 3),
        "pose_hand": (7, 30, 3),
        "pose_jaw": (7, 3),
        "face_expr": (7, 50),
        "face_shape": (7, 100),
        "trans": (7, 3),
        "betas": (7, 10),
    }
    for name, shape in shapes.items():
        assert getattr(m, name).shape == shape, name
        assert torch.equal(getattr(m, name).reshape(7, -1), m.data[:, layout.SLICES[name]]), name
        assert m.slot(name).shape == (7, layout.SLICES[name].stop - layout.SLICES[name].start)
    assert torch.equal(m.pose_body[:, 9], m.data[:, layout.joint_dims(10)])  # left_foot is body joint 10
    assert torch.equal(m.pose_hand[:, 15], m.data[:, layout.joint_dims(40)])  # first right-hand joint
    m.trans[:, 2] = 5.0  # views write through
    assert (m.data[:, 311] == 5.0).all()
    with pytest.raises(KeyError, match="expected one of"):
        m.slot("eyes")


def test_presence_queries() -> None:
    present = layout.dim_mask({"face": False, "pose_hand": False})
    m = _motion(present=present)
    assert not m.is_present("face_expr") and not m.is_present("left_hand") and m.is_present("pose_body")
    assert m.present_slots == ("root_orient", "pose_body", "pose_jaw", "trans", "betas")


def test_parts_round_trip() -> None:
    m = _motion(5, meta={"source": "test"})
    parts = m.parts()
    assert parts["right_hand"].shape == (5, 45) and parts["global"].shape == (5, 322)
    back = Motion.from_parts(parts, fps=m.fps, present=m.present, meta=m.meta)
    assert torch.equal(back.data, m.data) and back.meta == m.meta


def test_crop_frames() -> None:
    m = _motion(10, present=layout.dim_mask(["pose_body"]), meta={"gender": "male"})
    c = m.crop(2, 5)
    assert torch.equal(c.data, m.data[2:5]) and c.fps == m.fps and c.meta == m.meta
    assert torch.equal(c.present, m.present)
    assert torch.equal(m.crop(-3).data, m.data[7:])
    assert torch.equal(m.crop(stop=4).data, m.data[:4])
    c.data[0, 0] = 99.0
    assert m.data[2, 0] != 99.0  # crops own their data
    with pytest.raises(ValueError, match="no frames"):
        m.crop(8, 8)
    with pytest.raises(ValueError, match="crop_seconds"):
        m.crop(0.5, 2)  # type: ignore[arg-type]


def test_crop_seconds() -> None:
    m = _motion(90, 30)
    c = m.crop_seconds(1.0, 2.0)
    assert torch.equal(c.data, m.data[30:60])
    assert torch.equal(m.crop_seconds(0.1).data, m.data[3:])  # 0.1 * 30 is 3.0000000000000004
    assert m.crop_seconds(stop=0.5).num_frames == 15
    with pytest.raises(ValueError, match=">= 0"):
        m.crop_seconds(-1.0)


def test_resample_keeps_mask_and_meta() -> None:
    present = layout.dim_mask({"face": False})
    m = _motion(121, 120, present=present, meta={"source": "amass"})
    r = m.resample(30)
    assert r.fps == 30.0 and r.num_frames == 31
    assert torch.equal(r.data, m.data[::4])
    assert torch.equal(r.present, present) and r.meta == {"source": "amass"}
    assert m.fps == 120.0  # the original is untouched


def test_to_and_clone() -> None:
    m = _motion(3)
    moved = m.to("cpu")
    assert moved.device.type == "cpu" and torch.equal(moved.data, m.data)
    c = m.clone()
    c.data.zero_()
    assert m.data.abs().sum() > 0


def test_native_save_load_is_lossless(tmp_path: Path) -> None:
    present = layout.dim_mask({"face_shape": False})
    m = _motion(8, 24.0, present=present, meta={"gender": "female", "seed": 3, "guidance": 2.5, "text": "a wave ü"})
    path = m.save(tmp_path / "clip.npz", "mc")
    back = Motion.load(path)
    assert torch.equal(back.data[:, present], m.data[:, present]) and back.data.dtype == torch.float32
    assert not back.data[:, ~present].any()  # absent values are fill: written as the neutral 0
    assert back.fps == 24.0
    assert torch.equal(back.present, present)
    assert back.meta == m.meta and isinstance(back.meta["seed"], int)
    assert [p.name for p in tmp_path.iterdir()] == ["clip.npz"]  # no temporary left behind


def test_save_refuses_to_overwrite_unless_asked(tmp_path: Path) -> None:
    path = tmp_path / "clip.npz"
    first = _motion(4)
    first.save(path)
    before = path.read_bytes()
    with pytest.raises(OutputExistsError):
        _motion(6).save(path)
    assert path.read_bytes() == before
    _motion(6).save(path, overwrite=True)
    assert Motion.load(path).num_frames == 6


def test_neutralized_sets_every_absent_value_to_the_neutral_value() -> None:
    data = torch.randn(5, layout.FRAME_DIM)
    present = layout.dim_mask(("pose_body", "trans"))
    motion = Motion(data, present=present, meta={"source": "x"})
    neutral = motion.neutralized()
    assert torch.equal(neutral.data[:, present], data[:, present])
    assert torch.equal(neutral.data[:, ~present], torch.full((5, int((~present).sum())), layout.NEUTRAL_VALUE))
    assert torch.equal(neutral.present, present) and neutral.meta == motion.meta and neutral.fps == motion.fps
    assert torch.equal(motion.data, data)  # a new motion; the old one is unchanged
