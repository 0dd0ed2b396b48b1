"""Cleanups: jitter low-passed away, the body stood on the floor by one shift, sliding removed by leg IK, everything
else left alone."""

from __future__ import annotations

import math

import pytest
import torch

import motioncraft
from motioncraft.errors import ConfigError
from motioncraft.evaluation.metrics.sanity import foot_skating, sole_heights
from motioncraft.geometry.rotations import axis_angle_to_matrix
from motioncraft.motion import Motion
from motioncraft.motion.cleanup import (
    LEG_JOINTS,
    apply_cleanups,
    cleanup_feet,
    cleanup_feet_data,
    cleanup_floor,
    cleanup_names,
    cleanup_smooth,
    low_pass,
    toe_contacts,
)
from motioncraft.motion.layout import SLICES, dim_mask, joint_dims
from motioncraft.motion.representation import HEIGHT_DIM
from motioncraft.skeleton import JOINT_INDEX, joint_positions
from motioncraft.skeleton.contact import sole_floor_height

FRAMES = 90
_OTHER = [j for j in range(55) if j not in LEG_JOINTS]
_LEG_DIMS = [
    d
    for side in ("left", "right")
    for n in ("hip", "knee", "ankle", "foot")
    for d in range(joint_dims(JOINT_INDEX[f"{side}_{n}"]).start, joint_dims(JOINT_INDEX[f"{side}_{n}"]).stop)
]


def _set(data: torch.Tensor, joint: str, x: float | torch.Tensor, frames=slice(None)) -> None:
    data[frames, joint_dims(JOINT_INDEX[joint]).start] = x


def _sliding_walk(lift: bool = True) -> torch.Tensor:
    """Knees a little bent, soles on y = 0, the body swaying 4 cm back and forth at 4 Hz (up to 1 m/s): both planted
    feet slide; with ``lift`` the left leg swings up between frames 40 and 60 (a step)."""
    data = torch.zeros(FRAMES, 322)
    for side in ("left", "right"):
        _set(data, f"{side}_hip", -0.25)
        _set(data, f"{side}_knee", 0.5)
        _set(data, f"{side}_ankle", -0.25)
    if lift:
        phase = torch.sin(torch.linspace(0, math.pi, 20))
        _set(data, "left_hip", -0.25 - 0.8 * phase, slice(40, 60))
        _set(data, "left_knee", 0.5 + 1.2 * phase, slice(40, 60))
    t = torch.arange(FRAMES) / 30.0
    data[:, SLICES["trans"].start + 2] = 0.04 * torch.sin(2 * math.pi * 4.0 * t)
    joints = joint_positions(data.double())
    heights = sole_heights(data.double()[None], joints[None])[0]
    data[:, SLICES["trans"].start + 1] -= float(heights[:, [1, 3]].min())  # the lowest sole on the floor
    return data


def _skating(data: torch.Tensor) -> float:
    motion = data.double()[None]
    joints = joint_positions(motion)
    skating, valid = foot_skating(joints, sole_heights(motion, joints))
    return float(skating.sum() / valid.sum())


def test_sliding_feet_are_pinned_and_nothing_else_moves():
    data = _sliding_walk()
    cleaned, contacts = cleanup_feet_data(data)
    before, after = _skating(data), _skating(cleaned)
    assert before > 0.3  # the swaying body drags both planted feet
    assert after <= 0.1 * before
    # the lifted left foot is not in contact mid-swing; the right one stays planted throughout
    assert not contacts[45:55, 0].any() and contacts[:, 1].all()
    j0, j1 = joint_positions(data.double()), joint_positions(cleaned.double())
    assert (j1[:, _OTHER] - j0[:, _OTHER]).abs().max() <= 1e-6
    # only leg rotations change: root orientation, translation and everything else are bit-identical
    unchanged = [d for d in range(322) if d not in _LEG_DIMS]
    assert torch.equal(cleaned[:, unchanged], data[:, unchanged])
    # the pinned toe barely moves on the ground plane (creep 0.1 m/s at most), where it slid at up to 1 m/s
    toe = j1[:, JOINT_INDEX["right_foot"], [0, 2]]
    assert float((toe[1:] - toe[:-1]).norm(dim=-1).max() * 30) <= 0.1 + 1e-3
    # the soles stay where they were in height
    assert torch.allclose(j1[:, JOINT_INDEX["right_foot"], 1], j0[:, JOINT_INDEX["right_foot"], 1], atol=1e-4)


def test_legs_outside_contacts_and_their_blend_are_untouched():
    data = _sliding_walk()
    cleaned, contacts = cleanup_feet_data(data, blend=2)
    left = contacts[:, 0]
    near = left.clone()
    for shift in (1, 2):  # the two blend frames on each side of a contact
        near[shift:] |= left[:-shift]
        near[:-shift] |= left[shift:]
    free = ~near
    assert free.any()
    dims = [
        d
        for n in ("hip", "knee", "ankle")
        for d in range(joint_dims(JOINT_INDEX[f"left_{n}"]).start, joint_dims(JOINT_INDEX[f"left_{n}"]).stop)
    ]
    assert torch.equal(cleaned[free][:, dims], data[free][:, dims])
    assert not torch.equal(cleaned[near][:, dims], data[near][:, dims])


def test_a_floating_body_is_left_alone():
    data = _sliding_walk(lift=False)
    data[:, SLICES["trans"].start + 1] += 0.3  # hovering 30 cm up: nothing is planted
    cleaned, contacts = cleanup_feet_data(data)
    assert not contacts.any()
    assert torch.equal(cleaned, data)


def test_a_motion_that_does_not_slide_is_left_alone():
    data = _sliding_walk(lift=False)
    data[:, SLICES["trans"]] = data[0, SLICES["trans"]]  # no sway: the feet stand still
    cleaned, contacts = cleanup_feet_data(data)
    assert contacts.all()
    assert (cleaned - data).abs().max() <= 1e-5


def test_cleanup_is_deterministic_and_records_itself():
    motion = Motion(_sliding_walk(), meta={"source": "test"})
    a, b = motioncraft.cleanup_feet(motion), cleanup_feet(motion)
    assert torch.equal(a.data, b.data) and not torch.equal(a.data, motion.data)
    assert a.meta == {"source": "test", "cleanup": "feet"} and motion.meta == {"source": "test"}


def test_contacts_need_hysteresis_and_a_minimum_length():
    toes = torch.zeros(12, 1, 3)
    heights = torch.full((12, 1), 0.2)
    heights[2:4] = 0.0  # two frames on the floor: too short
    heights[6:11] = torch.tensor([0.04, 0.07, 0.07, 0.07, 0.09])[:, None]  # enters under 5 cm, stays under 8 cm
    contact = toe_contacts(toes, heights)[:, 0]
    assert contact.tolist() == [False] * 6 + [True] * 4 + [False] * 2
    with pytest.raises(ValueError, match="expected toes"):
        toe_contacts(toes[0], heights)


def test_the_floor_cleanup_stands_a_sunken_or_floating_body_on_the_floor_by_one_shift():
    data = _sliding_walk()
    data[40:50, HEIGHT_DIM] += 0.3  # a jump: ten frames in the air
    reference = cleanup_floor(Motion(data)).data
    assert abs(sole_floor_height(reference)) < 1e-5
    for offset in (-0.07, 0.12):  # sunk 7 cm, floating 12 cm
        moved = data.clone()
        moved[:, HEIGHT_DIM] += offset
        stood = cleanup_floor(Motion(moved, meta={"source": "test"}))
        assert stood.meta == {"source": "test", "cleanup": "floor"}
        change = stood.data - moved
        # one constant on the root height, the offset undone up to where the 5 % quantile puts the floor, nothing else
        shift = change[:, HEIGHT_DIM]
        assert torch.allclose(shift, shift[0].expand(FRAMES), atol=1e-6)
        assert float(shift[0]) == pytest.approx(-offset, abs=0.005)
        change[:, HEIGHT_DIM] = 0
        assert change.abs().max() == 0
        assert torch.allclose(stood.data, reference, atol=1e-5)
    # the jump still leaves the floor
    assert float(reference[45, HEIGHT_DIM] - reference[30, HEIGHT_DIM]) == pytest.approx(0.3, abs=1e-5)


def test_cleanups_run_smooth_then_floor_then_feet_and_record_what_ran():
    sunk = _sliding_walk()
    sunk[:, HEIGHT_DIM] -= 0.06
    motion = Motion(sunk)
    both = apply_cleanups(motion, ["feet", "floor"])
    assert both.meta["cleanup"] == "floor,feet"
    assert torch.equal(both.data, cleanup_feet(cleanup_floor(motion)).data)
    assert torch.equal(apply_cleanups(motion, "floor, feet").data, both.data)
    every = apply_cleanups(motion, "feet,floor,smooth")
    assert every.meta["cleanup"] == "smooth,floor,feet"
    assert torch.equal(every.data, cleanup_feet(cleanup_floor(cleanup_smooth(motion))).data)
    assert apply_cleanups(motion, None) is motion and apply_cleanups(motion, []) is motion
    assert cleanup_names("feet") == ("feet",) and cleanup_names(("feet", "floor")) == ("floor", "feet")
    with pytest.raises(ConfigError, match="unknown cleanup 'hands'; choose from smooth, floor, feet"):
        cleanup_names("floor,hands")


def _wave(frames: int = FRAMES, jitter: float = 0.0) -> torch.Tensor:
    """A walk at 1 m/s, the right elbow bending at 1 Hz and the face at 2 Hz, with a frame-to-frame alternation of
    ``jitter`` (radians, metres, expression units) on every value."""
    t = torch.arange(frames, dtype=torch.float64) / 30.0
    data = torch.zeros(frames, 322, dtype=torch.float64)
    data[:, SLICES["trans"].start + 2] = t
    data[:, SLICES["trans"].start + 1] = 0.9
    data[:, joint_dims(JOINT_INDEX["right_elbow"]).start + 1] = 0.8 * torch.sin(2 * math.pi * t)
    data[:, SLICES["face_expr"].start] = 0.5 * torch.sin(2 * math.pi * 2.0 * t)
    data[:, SLICES["betas"].start] = 1.0
    sign = torch.ones(frames, dtype=torch.float64)
    sign[1::2] = -1
    return (data + jitter * sign[:, None]).float()


def test_the_smooth_cleanup_removes_frame_to_frame_jitter_and_keeps_the_motion():
    clean = _wave()
    smoothed = cleanup_smooth(Motion(_wave(jitter=0.02), meta={"source": "test"}))
    assert smoothed.meta == {"source": "test", "cleanup": "smooth"}
    inner = slice(10, -10)  # the filter's ends are padded by reflection; the interior is the textbook response
    # what the 2nd-order filter run both ways keeps of the 1 Hz elbow and the 2 Hz face (> 99 %), and the walk
    error = (smoothed.data[inner] - clean[inner]).abs()
    assert float(error.max()) < 0.01
    assert float((smoothed.data - clean).abs()[:, SLICES["trans"]].max()) < 0.02
    assert float(smoothed.data[-1, SLICES["trans"].start + 2]) == pytest.approx(
        float(clean[-1, SLICES["trans"].start + 2]), abs=0.02
    )

    # the alternation itself (15 Hz, the Nyquist frequency at 30 fps) is gone: the jerk falls to the clean motion's
    def jerk(x: torch.Tensor) -> float:
        return float(x.double().diff(n=3, dim=0)[inner].abs().mean())

    assert jerk(smoothed.data) < 1.5 * jerk(clean) < 0.05 * jerk(_wave(jitter=0.02))


def test_the_smooth_cleanup_filters_rotations_as_rotations():
    data = torch.zeros(FRAMES, 322)
    # a root turned 179.9 degrees about y, its axis-angle flipping sign every other frame (the same rotations, but a
    # value-wise filter would average them to no rotation at all)
    angle = math.pi - 0.002
    data[0::2, SLICES["root_orient"].start + 1] = angle
    data[1::2, SLICES["root_orient"].start + 1] = -(2 * math.pi - angle)
    smoothed = cleanup_smooth(Motion(data)).data
    turned = axis_angle_to_matrix(smoothed[:, SLICES["root_orient"]].double())
    expected = axis_angle_to_matrix(data[:1, SLICES["root_orient"]].double())
    assert torch.allclose(turned, expected.expand_as(turned), atol=1e-5)
    # every filtered joint rotation is a rotation again
    wave = cleanup_smooth(Motion(_wave(jitter=0.3))).data
    matrices = axis_angle_to_matrix(wave[:, SLICES["pose_body"]].double().unflatten(-1, (21, 3)))
    eye = torch.eye(3, dtype=torch.float64).expand_as(matrices)
    assert torch.allclose(matrices @ matrices.transpose(-1, -2), eye, atol=1e-6)


def test_the_smooth_cleanup_leaves_absent_values_and_short_clips_alone():
    present = dim_mask(["pose_body", "trans"])
    data = _wave(jitter=0.02)
    data[:, ~present] = 0.0
    smoothed = cleanup_smooth(Motion(data, present=present)).data
    assert torch.equal(smoothed[:, ~present], data[:, ~present])
    assert not torch.equal(smoothed[:, present], data[:, present])
    for frames in (1, 2):
        short = _wave(frames, jitter=0.02)
        assert torch.equal(cleanup_smooth(Motion(short)).data, short)
    few = cleanup_smooth(Motion(_wave(5, jitter=0.02))).data  # shorter than the filter's default pad
    assert few.shape == (5, 322) and bool(torch.isfinite(few).all())
    with pytest.raises(ConfigError, match=r"cutoff must be between 0 and half the frame rate \(15 Hz\), got 20"):
        cleanup_smooth(Motion(data), cutoff=20.0)
    with pytest.raises(ConfigError, match="got 0"):
        low_pass(data, 30.0, cutoff=0)


def test_the_floor_cleanup_stands_the_body_files_carry_when_betas_vary_per_frame():
    data = _sliding_walk(lift=False)
    data[:, SLICES["betas"].start] = torch.linspace(-2.0, 2.0, FRAMES)  # sampled betas drift; files keep their mean
    stood = cleanup_floor(Motion(data)).data
    written = stood.clone()
    written[:, SLICES["betas"]] = written[:, SLICES["betas"]].mean(0)
    assert abs(sole_floor_height(written)) < 1e-5
