"""Fixtures shared by the synthetic-dataset tests: generated once per session, small."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from motioncraft.data.synth.actions import ACTION_NAMES, followers, make_clip
from motioncraft.data.synth.body import rest_skeleton
from motioncraft.data.synth.build import generate, skeletons
from motioncraft.data.synth.tracks import to_frames_batch

CLIPS_PER_ACTION = 6


@pytest.fixture(scope="session")
def one_thread():
    previous = torch.get_num_threads()
    torch.set_num_threads(1)  # the synth tensors are small; see build._one_torch_thread
    yield
    torch.set_num_threads(previous)


@pytest.fixture(scope="session")
def skeleton():
    return rest_skeleton(np.zeros(10))


@pytest.fixture(scope="session")
def bodies():
    return skeletons()


@pytest.fixture(scope="session")
def action_clips(one_thread, skeleton):
    """``CLIPS_PER_ACTION`` clips of every action (every third one followed by a second action), with frames."""
    clips = []
    for a, name in enumerate(ACTION_NAMES):
        for i in range(CLIPS_PER_ACTION):
            rng = np.random.default_rng([7, a, i])
            options = followers(name)
            second = options[i % len(options)] if i % 3 == 2 else None
            clips.append(make_clip(rng, name, second=second))
    frames = to_frames_batch([(c.tracks, c.num_frames, skeleton) for c in clips])
    return list(zip(clips, frames, strict=True))


@pytest.fixture(scope="session")
def speech_seqs(one_thread, bodies):
    return generate("speech", range(4), seed=3, bodies=bodies)


@pytest.fixture(scope="session")
def music_seqs(one_thread, bodies):
    return generate("music", range(6), seed=3, bodies=bodies)  # one of each genre
