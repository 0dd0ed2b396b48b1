"""Known-answer tests of the motion-sanity metrics: motions built here whose true values are known in closed form.

Everything is computed in float64 from exactly representable inputs or closed-form trajectories, so the
tolerances are float64 rounding (rel 1e-9) unless a comment says otherwise.
"""

from __future__ import annotations

import math

import pytest
import torch

from motioncraft.evaluation.metrics.sanity import (
    BodyAngularSpeed,
    FootLift,
    FootSkatingRatio,
    GroundPenetration,
    JointJerk,
    MotionEnergyRatio,
    RootBob,
    RootJitter,
    RootStep,
    RootTravel,
    foot_lifts,
    reference_floor,
    skate_window,
    sole_heights,
)
from motioncraft.motion.layout import FPS, FRAME_DIM, SLICES, joint_dims
from motioncraft.skeleton import floor_height, joint_positions, rest_stature

TRANS = SLICES["trans"]
REL = 1e-9


def still(frames: int, batch: int = 1) -> torch.Tensor:
    """A neutral body standing in the rest pose at the origin."""
    return torch.zeros(batch, frames, FRAME_DIM, dtype=torch.float64)


def seconds(frames: int) -> torch.Tensor:
    return torch.arange(frames, dtype=torch.float64) / FPS


def rest_floor() -> float:
    """Height of the soles of the neutral rest pose at the origin: where a standing body's floor is."""
    return float(rest_stature(dtype=torch.float64).sole)


def walk(frames: int, speed: float, *, lift: float = 0.0) -> torch.Tensor:
    """The rest pose gliding forward (+z) at ``speed`` m/s, ``lift`` metres above its standing height."""
    m = still(frames)
    m[0, :, TRANS.start + 2] = speed * seconds(frames)
    m[0, :, TRANS.start + 1] = lift
    return m


def value(metric, motion, frame_mask=None, key=None):
    metric.update(motion, frame_mask)
    out = metric.compute()
    return out[key or metric.key].item()


# ------------------------------------------------------------------------------------------------ root
def test_a_straight_walk_travels_its_length_with_a_smooth_root():
    motion = walk(91, 1.2)  # 3 s at 1.2 m/s: 3.6 m, 4 cm a frame
    assert value(RootTravel(), motion, key="root_travel") == pytest.approx(3.6, rel=REL)
    assert value(RootStep(), motion) == pytest.approx(4.0, rel=REL)
    assert value(RootJitter(), motion) == pytest.approx(0.0, abs=1e-9)


def test_out_and_back_travels_nothing_but_steps():
    motion = walk(61, 1.0)
    motion[0, 31:, TRANS.start + 2] = motion[0, :30, TRANS.start + 2].flip(0)  # back the same way
    assert value(RootTravel(), motion, key="root_travel") == pytest.approx(0.0, abs=1e-12)
    assert value(RootStep(), motion) == pytest.approx(100.0 / FPS, rel=REL)


def test_travel_is_on_the_ground_plane():
    motion = walk(31, 0.0)
    motion[0, :, TRANS.start + 1] = torch.linspace(0, 2.0, 31)  # rising 2 m: no travel
    motion[0, -1, TRANS.start] = 0.3
    motion[0, -1, TRANS.start + 2] = 0.4
    assert value(RootTravel(), motion, key="root_travel") == pytest.approx(0.5, rel=REL)


def test_a_root_shaking_one_centimetre_each_frame():
    motion = still(61)
    motion[0, :, TRANS.start] = 0.01 * (1 - 2 * (torch.arange(61, dtype=torch.float64) % 2))  # +1, -1, +1, ... cm
    assert value(RootStep(), motion) == pytest.approx(2.0, rel=REL)  # 2 cm from +1 to -1
    assert value(RootJitter(), motion) == pytest.approx(4.0, rel=REL)  # |+1 - 2(-1) + 1| = 4 cm
    assert value(RootTravel(), motion, key="root_travel") == pytest.approx(0.0, abs=1e-12)


def test_the_root_bob_is_the_vertical_part_of_the_root_step():
    motion = walk(61, 1.2)  # 4 cm a frame on the ground: no bob
    assert value(RootBob(), motion) == pytest.approx(0.0, abs=1e-9)
    motion[0, :, TRANS.start + 1] += 0.005 * (1 - 2 * (torch.arange(61, dtype=torch.float64) % 2))  # +-5 mm
    assert value(RootBob(), motion) == pytest.approx(1.0, rel=REL)  # 1 cm from +5 to -5 mm
    assert value(RootStep(), motion) == pytest.approx((4.0**2 + 1.0**2) ** 0.5, rel=REL)


def test_padding_is_ignored_and_sequences_pool_their_frames():
    motion = torch.cat([walk(31, 0.3), walk(31, 0.6)])
    frame_mask = torch.ones(2, 31, dtype=torch.bool)
    frame_mask[1, 11:] = False  # second clip: 11 frames, 10 steps of 2 cm
    motion[1, 11:, TRANS] = 1e3  # padding garbage
    assert value(RootStep(), motion, frame_mask) == pytest.approx((30 * 1.0 + 10 * 2.0) / 40, rel=REL)
    travel = RootTravel()
    travel.update(motion, frame_mask)
    assert travel.travels.tolist() == pytest.approx([0.3, 0.2], rel=REL)
    assert value(RootJitter(), motion, frame_mask) == pytest.approx(0.0, abs=1e-9)


def test_two_halves_merge_like_one_batch():
    motion = torch.cat([walk(31, 0.3), walk(31, 0.9)])
    whole, a, b = RootStep(), RootStep(), RootStep()
    whole.update(motion)
    a.update(motion[:1])
    b.update(motion[1:])
    a.merge_state(b)
    assert a.compute()["root_step"].item() == pytest.approx(whole.compute()["root_step"].item(), rel=REL)


# ------------------------------------------------------------------------------------------------ rotations
def test_a_joint_rotating_at_a_known_rate():
    frames, omega = 61, 2.0
    motion = still(frames)
    elbow = joint_dims(18)  # left elbow
    motion[0, :, elbow.start + 1] = omega * seconds(frames)
    # one of the 21 body joints turns at omega: the mean over joints is omega / 21
    assert value(BodyAngularSpeed(), motion) == pytest.approx(omega / 21, rel=1e-7)


def test_angular_speed_is_geodesic_across_the_axis_angle_wrap():
    """A joint turning at 3 rad/s for 2 s passes pi: its stored axis-angle jumps from +pi to -pi, its speed does not."""
    frames, omega = 61, 3.0
    angle = omega * seconds(frames)
    wrapped = torch.remainder(angle + math.pi, 2 * math.pi) - math.pi  # the shortest-arc value a file stores
    assert (wrapped.diff().abs() > math.pi).any()
    motion = still(frames)
    body = motion[0, :, SLICES["pose_body"]].view(frames, 21, 3)
    axis = torch.tensor([1.0, 2.0, -2.0], dtype=torch.float64) / 3.0
    body[:] = wrapped[:, None, None] * axis  # all 21 joints
    motion[0, :, SLICES["pose_body"]] = body.reshape(frames, 63)
    # acos-free angle of R_f^T R_{f+1} (roma's rotmat_to_rotvec): float64 rounding of sin/cos, rel 1e-7
    assert value(BodyAngularSpeed(), motion) == pytest.approx(omega, rel=1e-7)


# ------------------------------------------------------------------------------------------------ jerk
def test_jerk_of_a_cubic_trajectory():
    frames, jerk = 40, 12.0
    motion = still(frames)
    motion[0, :, TRANS.start] = jerk / 6.0 * seconds(frames) ** 3  # x(t) = j t^3 / 6
    # every joint rides the root: the third difference of t^3 is exact, the rest is float64 rounding of ~1 m
    # positions amplified by fps^3 = 27000: 1e-16 * 8 * 27000 ~ 2e-11 absolute
    assert value(JointJerk(), motion) == pytest.approx(jerk, rel=1e-6)
    assert value(JointJerk(), walk(frames, 1.5)) == pytest.approx(0.0, abs=1e-6)


# ------------------------------------------------------------------------------------------------ feet
@pytest.mark.parametrize(
    ("speed", "lift", "expected"),
    [
        (1.0, 0.0, 1.0),  # sliding on the floor at 1 m/s
        (0.3, 0.0, 0.0),  # slower than 0.5 m/s
        (1.0, 0.04, 1.0),  # 4 cm up: still within the 5 cm contact height
        (1.0, 0.10, 0.0),  # 10 cm up: in the air
        # 0.8 m/s: the zero-padded 7-frame average is 4/7 * 0.8 < 0.5 at the first and last pair only
        (0.8, 0.0, 28 / 30),
    ],
)
def test_a_foot_sliding_on_the_floor(speed, lift, expected):
    assert skate_window(FPS) == 7 and skate_window(20.0) == 5  # GMD's 5 frames at 20 fps, as 0.25 s
    metric = FootSkatingRatio(floor=rest_floor())
    assert value(metric, walk(31, speed, lift=lift)) == pytest.approx(expected, rel=REL)


def test_planted_feet_do_not_skate_while_the_body_turns_in_place():
    motion = still(31)
    motion[0, :, 1] = 1.0 * seconds(31)  # 1 rad/s about the vertical: feet swing ~0.1 m/s
    assert value(FootSkatingRatio(floor=rest_floor()), motion) == 0.0


def test_foot_lift_is_the_height_difference_of_each_foot_s_lower_sole():
    heights = torch.tensor([[[0.0, 0.1, 0.0, 0.0], [0.2, 0.3, 0.0, 0.05], [0.0, 0.0, 0.4, 0.1]]], dtype=torch.float64)
    lift, valid = foot_lifts(heights)
    assert lift[0].tolist() == pytest.approx([0.0, 0.2, 0.1], rel=REL)
    assert valid.all()
    with pytest.raises(ValueError, match="sole heights"):
        foot_lifts(heights[..., :3])


def test_a_body_gliding_on_both_feet_lifts_no_foot_and_one_raising_a_leg_does():
    """The walk prompt's failure the skating ratio missed: travelling with both feet level scores ~0."""
    # the neutral rest pose is left/right symmetric to well under a millimetre
    assert value(FootLift(), walk(31, 1.0)) == pytest.approx(0.0, abs=0.05)
    motion = walk(31, 1.0)
    hip = joint_dims(1)  # left hip: the leg swung out to horizontal for the second half
    motion[0, 15:, hip.start] = -math.pi / 2
    metric = FootLift()
    metric.update(motion)
    lifts = foot_lifts(sole_heights(motion, joint_positions(motion)))[0][0]
    assert float(lifts[:15].max()) < 5e-4
    assert float(lifts[15:].min()) > 0.3  # the left foot a leg's length up, give or take the foot
    assert metric.compute()["foot_lift"].item() == pytest.approx(100 * float(lifts.mean()), rel=REL)


def test_a_body_sunk_three_centimetres_into_the_floor():
    floor = rest_floor()
    motion = walk(30, 0.5, lift=-0.03)
    motion[0, 20:, TRANS.start + 1] = 0.0  # the last 10 frames stand on the floor
    out = GroundPenetration(floor=floor)
    out.update(motion)
    result = out.compute()
    assert result["penetration"].item() == pytest.approx(3.0, rel=1e-7)  # float64 FK of ~1 m positions
    assert result["penetration_frames"].item() == pytest.approx(20 / 30, rel=REL)
    # the motion's own floor estimate sinks with it and would hide the penetration
    sunk = floor_height(joint_positions(motion)[0]) - floor_height(joint_positions(still(30))[0])
    assert float(sunk) == pytest.approx(-0.03, abs=1e-9)
    standing = still(30)
    heights = sole_heights(standing, joint_positions(standing))
    assert float(reference_floor(heights)[0]) == pytest.approx(floor, abs=1e-9)


def test_sole_heights_do_not_depend_on_the_body_shape():
    """Bodies of two shapes, each standing with its soles on y = 0, have their lowest sole at 0."""
    floors, toes = [], []
    for betas in (0.0, 2.0):
        motion = still(5)
        motion[..., SLICES["betas"]] = betas
        joints = joint_positions(motion)
        lift = -float(rest_stature(motion[0, 0, SLICES["betas"]]).sole)  # stand the soles on y = 0
        joints = joints + torch.tensor([0.0, lift, 0.0], dtype=torch.float64)
        floors.append(float(sole_heights(motion, joints)[0, 0].min()))
        toes.append(float(joints[0, 0, 10, 1]))
    assert floors == pytest.approx([0.0, 0.0], abs=1e-9)
    assert abs(toes[0] - toes[1]) > 1e-3  # the toe joints themselves stand at different heights


def test_standing_on_the_floor_does_not_penetrate():
    result = GroundPenetration(floor=rest_floor())
    result.update(walk(30, 1.0))
    out = result.compute()
    assert out["penetration"].item() == 0.0 and out["penetration_frames"].item() == 0.0


# ------------------------------------------------------------------------------------------------ energy
def test_motion_energy_ratio_of_a_twice_as_fast_motion():
    real, generated = walk(31, 0.5), walk(31, 1.0)
    metric = MotionEnergyRatio()
    metric.update(real, real=True)
    metric.update(generated, real=False)
    out = metric.compute()
    assert out["energy_body"].item() == pytest.approx(2.0, rel=REL)
    assert out["speed_body_real"].item() == pytest.approx(0.5, rel=REL)
    assert out["energy_hands"].item() == pytest.approx(2.0, rel=REL)  # the hands ride along


def test_motion_energy_hands_undefined_without_finger_data():
    real, generated = walk(31, 0.5), walk(31, 1.0)
    no_hands = torch.zeros(1, dtype=torch.bool)
    metric = MotionEnergyRatio()
    metric.update(real, real=True, has_hands=no_hands)
    metric.update(generated, real=False, has_hands=no_hands)
    out = metric.compute()
    assert math.isnan(out["energy_hands"].item()) and out["energy_body"].item() == pytest.approx(2.0, rel=REL)


@pytest.mark.filterwarnings("ignore:The ``compute`` method")
def test_bad_shapes_are_refused():
    with pytest.raises(ValueError, match=r"\(B, F, 322\)"):
        RootStep().update(torch.zeros(10, FRAME_DIM))
    with pytest.raises(ValueError, match="frame_mask"):
        RootStep().update(still(5), torch.ones(1, 4, dtype=torch.bool))
    with pytest.raises(ValueError, match="undefined"):
        RootJitter().compute()
