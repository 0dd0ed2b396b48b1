"""Training-free constraints on a tiny model: every type honoured, across windows, and every bad one refused."""

from __future__ import annotations

import json
import math

import pytest
import torch

from motioncraft.diffusion import GaussianDiffusion
from motioncraft.errors import ConfigError
from motioncraft.generation import MotionCraft
from motioncraft.generation.constraints import (
    BatchCorrection,
    Inbetween,
    JointTarget,
    KeepParts,
    Keyframes,
    OverlapFade,
    RootPath,
    compile_constraints,
    fade_residual,
)
from motioncraft.motion.layout import FRAME_DIM, SLICES, parts_dims
from motioncraft.motion.motion import Motion
from motioncraft.motion.representation import MotionRepresentation
from motioncraft.skeleton.fk import joint_positions
from motioncraft.skeleton.kinematic_tree import JOINT_INDEX

STEPS = 4
TX, TZ = SLICES["trans"].start, SLICES["trans"].start + 2


@pytest.fixture(scope="module")
def pipe() -> MotionCraft:
    """A tiny random model with the default representation (canonical windows, root velocity) and real stats."""
    from motioncraft.models.config import BackboneConfig
    from motioncraft.models.text_to_motion import TextToMotionModel

    torch.manual_seed(0)
    config = BackboneConfig.named(
        "tiny", num_layers=1, part_dim=16, ff_dim=32, num_heads=2, moe_placement="none", max_frames=32
    )
    text = {"backend": {"name": "minilm"}, "width": 32, "num_layers": 1, "num_heads": 2, "dropout": 0.0, "ff_dim": 64}
    model = TextToMotionModel(config, text, MotionRepresentation(canonical=True, root="velocity"))
    std = torch.full((FRAME_DIM,), 0.3)
    std[[TX, TZ]] = 0.02
    model.set_statistics(torch.zeros(FRAME_DIM), std)
    return MotionCraft(model, diffusion=GaussianDiffusion(num_steps=100))


def source_motion(frames: int, seed: int = 0) -> Motion:
    """A smooth walk somewhere off the origin, turned, with moving limbs."""
    g = torch.Generator().manual_seed(seed)
    t = torch.arange(frames, dtype=torch.float32)[:, None] / 30.0
    data = 0.3 * torch.sin(2 * math.pi * 0.7 * t + torch.rand(FRAME_DIM, generator=g) * 6.0)
    data[:, SLICES["root_orient"]] = torch.tensor([0.0, 1.0, 0.0]) + 0.05 * data[:, SLICES["root_orient"]]
    data[:, TX] = 1.5 + 0.8 * t[:, 0]
    data[:, TX + 1] = 0.9 + 0.02 * data[:, TX + 1]
    data[:, TZ] = -2.0 + 0.3 * t[:, 0]
    data[:, SLICES["betas"]] = 0.0
    return Motion(data)


def test_keyframes_hold_at_their_frames_also_in_the_third_window(pipe):
    source = source_motion(90)
    frames = [0, 40, 75]  # window 32, overlap 8: frame 75 lies in the third window
    out = pipe.generate(
        "a person walks",
        seconds=3.0,
        steps=STEPS,
        window=32,
        overlap=8,
        constraints=[Keyframes.from_motion(source, frames)],
    )
    err = (joint_positions(out.data[frames]) - joint_positions(source.data[frames])).norm(dim=-1)
    assert float(err.max()) < 1e-4
    assert float(out.meta["constraints_written_back"]) < 1e-3  # the sampler met them; writing back is rounding
    free = (joint_positions(out.data[[20, 60]]) - joint_positions(source.data[[20, 60]])).norm(dim=-1)
    assert float(free.mean()) > 1e-2  # the frames between are generated, not copied
    assert json.loads(out.meta["constraints"])[0]["frames"] == frames


def test_a_lone_keyframe_places_the_root_through_the_steps(pipe):
    source = source_motion(60)
    out = pipe.generate(
        "a person walks",
        seconds=2.0,
        steps=STEPS,
        window=32,
        overlap=8,
        constraints=[Keyframes.from_motion(source, [50])],
    )
    assert float((out.data[50] - source.data[50]).abs().max()) < 1e-5
    assert float(out.meta["constraints_written_back"]) < 1e-3


def test_kept_parts_equal_the_source_after_the_round_trip(pipe):
    source = source_motion(70, seed=1)
    out = pipe.generate(
        "a person waves", steps=STEPS, window=32, overlap=8, constraints=[KeepParts(source, ("lower_body",))]
    )
    assert out.num_frames == 70  # as long as the source
    kept = list(parts_dims(["lower_body"]))
    present = out.present.nonzero()[:, 0].tolist()
    kept = [d for d in kept if d in present]
    assert float((out.data[:, kept] - source.data[:, kept]).abs().max()) <= 1e-5
    arms = list(parts_dims(["arms"]))
    assert float((out.data[:, arms] - source.data[:, arms]).abs().mean()) > 1e-2


def test_inbetweening_keeps_both_clips(pipe):
    source = source_motion(80, seed=2)
    start, end = Motion(source.data[:10].clone()), Motion(source.data[-12:].clone())
    out = pipe.generate(
        "a person walks", seconds=80 / 30, steps=STEPS, window=32, overlap=8, constraints=[Inbetween(start, end)]
    )
    assert float((out.data[:10] - start.data).abs().max()) < 1e-5
    assert float((out.data[-12:] - end.data).abs().max()) < 1e-5


def test_a_sparse_root_path_is_followed_exactly(pipe):
    frames = [0, 15, 30, 45, 59]
    points = torch.tensor([[0.5 * i, 0.2 * i * i] for i in range(len(frames))])
    out = pipe.generate(
        "a person walks", seconds=2.0, steps=STEPS, window=32, overlap=8, constraints=[RootPath(points, frames)]
    )
    assert float((out.data[frames][:, [TX, TZ]] - points).norm(dim=-1).max()) < 1e-4


@pytest.mark.parametrize("canonical", [False, True])
def test_a_root_path_is_followed_exactly_in_the_papers_absolute_root_space_too(canonical):
    # absolute root: a position is a value of its own frame, imputed (not a running sum of steps to project)
    from motioncraft.models.config import BackboneConfig
    from motioncraft.models.text_to_motion import TextToMotionModel

    torch.manual_seed(0)
    config = BackboneConfig.named(
        "tiny", num_layers=1, part_dim=16, ff_dim=32, num_heads=2, moe_placement="none", max_frames=32
    )
    text = {"backend": {"name": "minilm"}, "width": 32, "num_layers": 1, "num_heads": 2, "dropout": 0.0, "ff_dim": 64}
    model = TextToMotionModel(config, text, MotionRepresentation(canonical=canonical, root="absolute"))
    absolute = MotionCraft(model, diffusion=GaussianDiffusion(num_steps=100))
    frames = [0, 15, 30, 45, 59]
    points = torch.tensor([[0.5 * i, 0.2 * i * i] for i in range(len(frames))])
    out = absolute.generate(
        "a person walks", seconds=2.0, steps=STEPS, window=32, overlap=8, constraints=[RootPath(points, frames)]
    )
    assert float((out.data[frames][:, [TX, TZ]] - points).norm(dim=-1).max()) < 1e-4


def test_path_headings_are_met(pipe):
    from motioncraft.motion.representation import heading

    frames, headings = [0, 20, 40], torch.tensor([0.5, 1.5, -2.0])
    points = torch.tensor([[0.0, 0.0], [0.3, 0.5], [0.8, 0.7]])
    out = pipe.generate(
        "a person walks",
        seconds=1.5,
        steps=STEPS,
        window=32,
        overlap=8,
        constraints=[RootPath(points, frames, headings)],
    )
    got = heading(out.data[frames][:, SLICES["root_orient"]])
    diff = torch.remainder(got - headings + math.pi, 2 * math.pi) - math.pi
    assert float(diff.abs().max()) < 1e-3


def test_joint_target_guidance_reduces_the_error(pipe):
    source = source_motion(45, seed=3)
    goal = joint_positions(source.data[30])[JOINT_INDEX["right_wrist"]]
    start = Keyframes.from_motion(source, [0])
    plain = pipe.generate("a person reaches", seconds=1.5, steps=STEPS, seed=1, constraints=[start])
    guided = pipe.generate(
        "a person reaches",
        seconds=1.5,
        steps=STEPS,
        seed=1,
        constraints=[start, JointTarget("right_wrist", 1.0, goal.tolist())],
    )

    def err(m):
        return float((joint_positions(m.data[30])[JOINT_INDEX["right_wrist"]] - goal).norm())

    assert err(guided) < 0.1 and err(guided) < 0.5 * err(plain)


def test_no_constraint_leaves_the_plain_path_unchanged(pipe):
    a = pipe.generate("a person walks", seconds=1.5, steps=STEPS, seed=5, window=32, overlap=8)
    b = pipe.generate("a person walks", seconds=1.5, steps=STEPS, seed=5, window=32, overlap=8, constraints=[])
    assert torch.equal(a.data, b.data) and "constraints" not in a.meta


@pytest.mark.parametrize(
    ("constraint", "match"),
    [
        (lambda s: Keyframes.from_motion(s, [80]), "beyond the end of the keyframe motion"),
        (lambda s: Keyframes(Motion(s.data[:1].clone()), [70]), "beyond the end of the motion"),
        (lambda s: Keyframes.from_motion(s, [3], parts=("tail",)), "unknown body part 'tail'"),
        (lambda s: KeepParts(s, ("wings",)), "unknown body part 'wings'"),
        (lambda s: JointTarget("left_antenna", 0.5, (0, 1, 0)), "unknown joint 'left_antenna'"),
        (lambda s: JointTarget("left_wrist", 9.0, (0, 1, 0)), "beyond the end"),
        (lambda s: RootPath(torch.tensor([[0.0, float("nan")]]), [3]), "non-finite"),
        (lambda s: RootPath(torch.zeros(2, 3), [3, 4]), r"one \(x, z\) point per frame"),
    ],
)
def test_bad_constraints_are_one_clear_error(constraint, match):
    source = source_motion(60)
    with pytest.raises(ConfigError, match=match):
        compile_constraints([constraint(source)], 60)


def test_contradictory_constraints_on_one_frame_are_refused():
    a, b = source_motion(60, seed=0), source_motion(60, seed=1)
    with pytest.raises(ConfigError, match="contradictory constraints on frame 10"):
        compile_constraints([Keyframes.from_motion(a, [10]), Keyframes.from_motion(b, [10])], 60)
    with pytest.raises(ConfigError, match="contradictory constraints on frame 5"):
        compile_constraints([Keyframes.from_motion(a, [5]), RootPath(torch.tensor([[9.0, 9.0]]), [5])], 60)
    far = (joint_positions(a.data[5])[JOINT_INDEX["left_wrist"]] + 1.0).tolist()
    with pytest.raises(ConfigError, match="contradictory constraints on frame 15"):
        compile_constraints([Keyframes.from_motion(a, [15]), JointTarget("left_wrist", 0.5, far)], 60)
    # the same values twice agree
    compile_constraints([Keyframes.from_motion(a, [10]), Keyframes.from_motion(a, [10])], 60)


def test_part_groups_cover_their_members():
    assert set(parts_dims(["lower_body"])) == set(parts_dims(["left_leg", "right_leg", "root", "trans"]))
    assert set(parts_dims(["upper_body"])).isdisjoint(parts_dims(["lower_body"]))
    with pytest.raises(KeyError, match="lower_body"):
        parts_dims(["nose"])


def test_a_target_just_past_a_window_overlap_is_reached_without_a_jump(pipe):
    # window 32, overlap 8: frame 32 is the first new frame of the second window, whose frames 24..31 are fixed
    out = pipe.generate(
        "a person walks",
        seconds=2.0,
        steps=STEPS,
        window=32,
        overlap=8,
        constraints=[RootPath(torch.tensor([[3.0, 0.0]]), [32])],
    )
    assert float((out.data[32, [TX, TZ]] - torch.tensor([3.0, 0.0])).norm()) < 1e-4
    steps = out.data[1:, [TX, TZ]] - out.data[:-1, [TX, TZ]]
    assert float(steps.norm(dim=-1).max()) < 0.5  # spread over the first window, not one 3 m jump


def test_a_batch_gives_each_prompt_its_own_constraints(pipe):
    source = source_motion(60, seed=4)
    keyed = [0, 45]
    outs = pipe.generate_batch(
        ["a person walks", "a person waves", "a person jumps"],
        seconds=[2.0, 1.5, 2.0],
        steps=STEPS,
        window=32,
        overlap=8,
        constraints=[[Keyframes.from_motion(source, keyed)], None, [KeepParts(source, ("lower_body",))]],
    )
    err = (joint_positions(outs[0].data[keyed]) - joint_positions(source.data[keyed])).norm(dim=-1)
    assert float(err.max()) < 1e-4
    assert "constraints" not in outs[1].meta and outs[1].num_frames == 45
    kept = [d for d in parts_dims(["lower_body"]) if d in outs[2].present.nonzero()[:, 0].tolist()]
    assert float((outs[2].data[:, kept] - source.data[:, kept]).abs().max()) <= 1e-5
    assert json.loads(outs[0].meta["constraints"])[0]["frames"] == keyed


def test_the_fade_continues_a_known_run_at_its_velocity():
    # frames 0-3 known, moving 1 a frame; the network predicts 0 everywhere. Pulling the new frames towards the
    # run's last value would reverse the motion at the seam; pulling them towards its continuation keeps it moving
    n = 30
    known = torch.zeros(n, FRAME_DIM)
    known[:4] = torch.arange(4.0)[:, None]
    mask = torch.zeros(n, FRAME_DIM, dtype=torch.bool)
    mask[:4] = True
    x0 = torch.zeros(n, FRAME_DIM)
    out = x0 + fade_residual(x0, known, mask, taper=10) * ~mask
    out[:4] = known[:4]
    steps = out[1:, 0] - out[:-1, 0]
    # the first new frame keeps the run's velocity (pulled towards the run's last value it would stop: step 0.06)
    assert float(steps[3]) > 0.9
    assert bool((steps[3:6] > 0).all())  # and slows down smoothly, not at once
    torch.testing.assert_close(out[15:], x0[15:])  # and the network's prediction beyond the fade
    # a jump between the run's last two frames (an axis-angle wrapping at pi) is not continued: the value is
    known[3] = 40.0
    out = x0 + fade_residual(x0, known, mask, taper=10) * ~mask
    assert float(out[4:, 0].max()) <= 40.0


def test_the_fade_of_a_lone_key_follows_the_line_through_it():
    # the network predicts a ramp with a bump of 5 on the keyed frame; the key lies on the ramp: the neighbours,
    # already where the key wants them, must not be pulled down by the bump
    n, f = 40, 20
    ramp = torch.arange(float(n))[:, None].expand(n, FRAME_DIM).clone()
    x0 = ramp.clone()
    x0[f] += 5.0
    mask = torch.zeros(n, FRAME_DIM, dtype=torch.bool)
    mask[f] = True
    out = x0 + fade_residual(x0, ramp, mask, taper=10) * ~mask
    out[f] = ramp[f]
    torch.testing.assert_close(out, ramp)
    # a key off the prediction moves the neighbours with it, fully next to it and not at all 11 frames away
    shifted = ramp.clone()
    shifted[f] += 2.0
    out = ramp + fade_residual(ramp, shifted, mask, taper=10) * ~mask
    assert abs(float(out[f + 1, 0] - ramp[f + 1, 0]) - 2.0) < 0.05
    torch.testing.assert_close(out[f + 11 :], ramp[f + 11 :])
    torch.testing.assert_close(out[: f - 10], ramp[: f - 10])
    # the network's own jolt two frames after the key is pulled onto the line through the key; one 12 frames away
    # is the network's to keep
    x0 = torch.zeros(n, FRAME_DIM)
    x0[f + 2] = 1.0
    x0[f + 12] = 1.0
    out = x0 + fade_residual(x0, torch.zeros(n, FRAME_DIM), mask, taper=10) * ~mask
    assert float(out[f + 2].abs().max()) < 0.1
    torch.testing.assert_close(out[f + 12], x0[f + 12])


def test_a_batch_with_the_wrong_number_of_constraint_lists_is_refused(pipe):
    with pytest.raises(ConfigError, match="got 1 constraint lists for 2 prompts"):
        pipe.generate_batch(["a", "b"], steps=STEPS, constraints=[None])


def test_the_overlap_fade_moves_the_new_frames_with_the_known_ones():
    # the window's first 4 frames are known (0); the network predicts 1 everywhere: imputation alone would jump
    # 0 -> 1 at the seam, the fade starts the new frames at the known value and reaches the prediction in 10 frames
    known = torch.zeros(2, 20, FRAME_DIM)
    mask = torch.zeros(2, 20, 1, dtype=torch.bool)
    mask[0, :4] = True  # row 1: a first window, nothing known
    x0 = torch.ones(2, 20, FRAME_DIM)
    out = OverlapFade(known, mask, taper=10)(x0, x0, 0)
    expected = torch.ones(20)
    expected[:4] = 0
    # the known run continued (at rest: 0) minus the prediction, weighted by a raised cosine over 11 frames
    expected[4:14] = 1 - 0.5 * (1 + torch.cos(math.pi * torch.arange(1, 11) / 11))
    torch.testing.assert_close(out[0], expected[:, None].expand(20, FRAME_DIM))
    assert torch.equal(out[1], x0[1])
    # in a batch with constrained windows, an unconstrained row gets the same correction
    fade = OverlapFade(known, mask, taper=10)
    torch.testing.assert_close(BatchCorrection([None, None], [20, 20], fade)(x0, x0, 0), out)
