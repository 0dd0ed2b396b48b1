"""The action vocabulary: size, lengths, smoothness, grounding, semantics and distinctness."""

from __future__ import annotations

import numpy as np
import pytest
import roma
import torch

from motioncraft.data.synth.actions import ACTION_NAMES, ACTIONS, MAX_FRAMES, MIN_FRAMES, make_clip
from motioncraft.data.synth.body import joint_positions
from motioncraft.data.synth.tracks import to_frames
from motioncraft.motion.layout import SLICES, joint_dims

# per-frame rotation change of any joint, radians (0.6 rad/frame = 18 rad/s, a fast kick)
MAX_STEP = 0.6
ROTATION_JOINTS = list(range(23)) + list(range(25, 55))
PELVIS, L_WRIST, R_WRIST, HEAD = 0, 20, 21, 15


def _positions(frames, skeleton):
    return joint_positions(frames.astype(np.float64), skeleton)


def _first(action_clips, action, **params):
    for clip, frames in action_clips:
        p = clip.steps[0].params
        if (
            clip.steps[0].action == action
            and len(clip.steps) == 1
            and all(getattr(p, k) == v for k, v in params.items())
        ):
            return clip, frames
    pytest.skip(f"no single {action} clip with {params} among the fixtures")


def _make(action, skeleton, seed=0, **params):
    """A single-action clip of ``action`` whose sampled parameters match ``params`` (tries seeds)."""
    for s in range(seed, seed + 400):
        rng = np.random.default_rng(s)
        p = ACTIONS[action].sample(np.random.default_rng(s))
        if all(getattr(p, k) == v for k, v in params.items()):
            clip = make_clip(rng, action)
            if all(getattr(clip.steps[0].params, k) == v for k, v in params.items()):
                return clip, to_frames(clip.tracks, clip.num_frames, skeleton)
    raise AssertionError(f"could not draw {action} with {params}")


def test_vocabulary_has_at_least_twenty_parameterised_actions():
    assert len(ACTION_NAMES) >= 20
    parameterised = [a for a in ACTIONS.values() if a.sides or a.directions or len(a.speeds) > 1 or a.reps[1] > 1]
    assert len(parameterised) == len(ACTIONS)


def test_lengths_finite_and_layout(action_clips):
    for clip, frames in action_clips:
        assert MIN_FRAMES <= clip.num_frames <= MAX_FRAMES
        assert frames.shape == (clip.num_frames, 322) and frames.dtype == np.float32
        assert np.isfinite(frames).all()
        assert not frames[:, SLICES["face_shape"]].any()  # neutral where absent
        assert np.allclose(frames[:, SLICES["betas"]], frames[:1, SLICES["betas"]])  # one body shape per clip


def test_motion_is_smooth(action_clips):
    worst = 0.0
    for clip, frames in action_clips:
        rv = torch.from_numpy(np.stack([frames[:, joint_dims(j)] for j in ROTATION_JOINTS], axis=1).astype(np.float64))
        step = roma.rotvec_geodesic_distance(rv[1:], rv[:-1]).max().item()
        worst = max(worst, step)
        assert step < MAX_STEP, f"{[s.action for s in clip.steps]} turns a joint {step:.2f} rad in one frame"
        trans_step = np.linalg.norm(np.diff(frames[:, SLICES["trans"]], axis=0), axis=1).max()
        assert trans_step < 0.15, f"{[s.action for s in clip.steps]} jumps {trans_step:.2f} m in one frame"
    assert worst > 0.05  # the check can fail: something does move


def test_feet_stay_on_the_floor(action_clips, skeleton):
    for clip, frames in action_clips:
        pos = _positions(frames, skeleton)
        lowest = pos[..., 1].min(axis=1)
        assert lowest.min() > -0.01, f"{clip.steps[0].action} goes through the floor"
        lift = clip.tracks.get("lift", np.zeros(clip.num_frames))
        assert lowest[lift < 1e-4].max() < 0.04, f"{clip.steps[0].action} floats above the floor"
        assert 0.85 < pos[0, PELVIS, 1] < 1.05 or clip.steps[0].action == "stand_up"


def test_same_rng_same_clip_and_different_rng_different():
    a = make_clip(np.random.default_rng(5), "wave")
    b = make_clip(np.random.default_rng(5), "wave")
    c = make_clip(np.random.default_rng(6), "wave")
    assert a.steps == b.steps and a.tracks.keys() == b.tracks.keys()
    assert all(np.array_equal(a.tracks[k], b.tracks[k]) for k in a.tracks)
    assert a.num_frames != c.num_frames or any(not np.array_equal(a.tracks[k], c.tracks[k]) for k in a.tracks)


def test_actions_do_what_they_say(skeleton):
    _, up = _make("raise_arms", skeleton, side="both", direction="up")
    pos = _positions(up, skeleton)
    assert (pos[:, [L_WRIST, R_WRIST], 1].max(axis=0) > pos[:, HEAD, 1].max() + 0.15).all()

    _, left = _make("raise_arms", skeleton, side="left", direction="up")
    pos = _positions(left, skeleton)
    assert pos[:, L_WRIST, 1].max() > pos[:, HEAD, 1].max() > pos[:, R_WRIST, 1].max()

    _, sq = _make("squat", skeleton, amplitude="large")
    pelvis = _positions(sq, skeleton)[:, PELVIS, 1]
    assert pelvis[0] - pelvis.min() > 0.3

    _, jump = _make("jump", skeleton, amplitude="large")
    pelvis = _positions(jump, skeleton)[:, PELVIS, 1]
    assert pelvis.max() - pelvis[0] > 0.15

    for direction, sign in (("forward", 1), ("backward", -1)):
        _, walk = _make("walk", skeleton, direction=direction)
        travel = walk[-1, SLICES["trans"]] - walk[0, SLICES["trans"]]
        assert sign * travel[2] > 0.8 and abs(travel[0]) < 0.3  # facing +z at the start

    for side, sign in (("left", 1), ("right", -1)):
        _, turn = _make("turn", skeleton, side=side, direction="quarter")
        forward = roma.rotvec_to_rotmat(torch.from_numpy(turn[-1, SLICES["root_orient"]].astype(np.float64)))[:, 2]
        heading = np.degrees(np.arctan2(forward[0].item(), forward[2].item()))
        assert abs(heading - sign * 90) < 15

        _, step = _make("side_step", skeleton, side=side)
        assert sign * (step[-1, SLICES["trans"]][0] - step[0, SLICES["trans"]][0]) > 0.3  # the subject's left is +x

    _, sit = _make("sit_down", skeleton)
    pelvis = _positions(sit, skeleton)[:, PELVIS, 1]
    assert 0.4 < pelvis[-1] < 0.75 and pelvis[0] > 0.85

    _, clap = _make("clap", skeleton)
    pos = _positions(clap, skeleton)
    assert np.linalg.norm(pos[:, L_WRIST] - pos[:, R_WRIST], axis=1).min() < 0.1

    _, kick = _make("kick", skeleton, side="right", amplitude="large")
    pos = _positions(kick, skeleton)
    r_ankle, l_ankle = pos[:, 8], pos[:, 7]
    assert (r_ankle[:, 1] - l_ankle[:, 1]).max() > 0.4


def _descriptor(frames, skeleton):
    pos = _positions(frames, skeleton)
    local = pos - pos[:, :1]  # pose relative to the pelvis
    trans = frames[:, SLICES["trans"]].astype(np.float64)
    travel = trans[-1] - trans[0]
    yaw = roma.rotvec_to_rotmat(torch.from_numpy(frames[[0, -1], 0:3].astype(np.float64)))[:, :, 2].numpy()
    return np.concatenate(
        [
            local.mean(0).ravel(),
            local.std(0).ravel(),
            np.abs(np.diff(local, axis=0)).mean(0).ravel() * 10,
            [travel[0], travel[2], trans[:, 1].max() - trans[0, 1], trans[0, 1] - trans[:, 1].min()],
            yaw.ravel(),
        ]
    )


def test_actions_are_distinct_in_joint_space(action_clips, skeleton):
    """Leave-one-out nearest neighbour on simple joint-space statistics names the action of most clips."""
    singles = [(c, f) for c, f in action_clips if len(c.steps) == 1]
    x = np.stack([_descriptor(f, skeleton) for _, f in singles])
    x = (x - x.mean(0)) / (x.std(0) + 1e-6)
    y = np.array([c.steps[0].action for c, _ in singles])
    dist = ((x[:, None] - x[None]) ** 2).sum(-1)
    np.fill_diagonal(dist, np.inf)
    accuracy = (y[dist.argmin(1)] == y).mean()
    assert accuracy >= 0.85, f"nearest-neighbour action accuracy {accuracy:.2f}"
