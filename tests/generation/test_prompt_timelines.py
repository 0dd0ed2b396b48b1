"""Which caption drives which frames of a prompt timeline, checked with a caption-revealing denoiser."""

from __future__ import annotations

import pytest
import torch

import motioncraft
from motioncraft.errors import ConfigError
from motioncraft.motion.layout import FRAME_DIM
from motioncraft.text.encoder import TextCondition

CAPTIONS = ("a person walks", "a person jumps", "a person sits down")


@pytest.fixture
def oracle(model_dir):
    """The tiny pipeline with a denoiser whose x̂₀ is the caption's number (1, 2, 3) everywhere, 0 without text.

    With DDIM the last step returns x̂₀ itself and text guidance of weight 1 returns the conditional pass, so
    every generated frame holds exactly the number of the caption of the window that produced it, and the
    frames taken over from earlier windows keep theirs.
    """
    pipe = motioncraft.load(model_dir, device="cpu")
    pipe.seam_fade = 0  # the fade blends the previous window's numbers into a new window's first frames
    model = pipe.model

    def encode_text(captions):
        code = torch.tensor([[0.0 if c is None else float(CAPTIONS.index(c) + 1)] for c in captions])
        return TextCondition(
            code[:, :, None].expand(-1, 1, 4).clone(), torch.tensor([[c is not None] for c in captions])
        )

    def forward(x_t, t, text, frame_mask=None, block_residuals=None):
        code = torch.where(text.mask[:, 0], text.tokens[:, 0, 0], torch.zeros(()))
        return code[:, None, None].expand_as(x_t).to(x_t.dtype)

    model.encode_text = encode_text
    model.forward = forward
    return pipe


def _runs(motion) -> list[tuple[int, int, int]]:
    """``[(first frame, end frame, caption number)]`` of the constant runs of a generated motion."""
    data = motion.data
    assert torch.equal(data, data[:, :1].expand(-1, FRAME_DIM)), "a frame mixes captions"
    values = [int(v) for v in data[:, 0].tolist()]
    assert set(values) <= {1, 2, 3} and torch.equal(data[:, 0], torch.tensor(values, dtype=data.dtype))
    runs, start = [], 0
    for f in range(1, len(values) + 1):
        if f == len(values) or values[f] != values[start]:
            runs.append((start, f, values[start]))
            start = f
    return runs


def _generate(pipe, at, seconds, **options):
    options = {"steps": 2, "guidance": {"text": 1.0}, "seed": 0, **options}
    return pipe.generate(list(CAPTIONS[: len(at)]), at=at, seconds=seconds, **options)


def test_each_prompt_drives_the_frames_from_its_start_time(oracle):
    motion = _generate(oracle, [0.0, 1.0, 2.0], 3.0)
    assert _runs(motion) == [(0, 30, 1), (30, 60, 2), (60, 90, 3)]


def test_near_coincident_starts_keep_every_prompt_on_its_own_frames(oracle):
    # "walk" gets exactly one frame (0.04 s * 30 = 1.2 -> frame 1), then "jump" until 1 s
    motion = _generate(oracle, [0.0, 0.04, 1.0], 3.0)
    assert _runs(motion) == [(0, 1, 1), (1, 30, 2), (30, 90, 3)]


def test_a_prompt_that_would_get_no_frame_is_refused_by_name(oracle):
    # 0.01 s is a third of a frame: "walk" would get no frame (7fcffa7 then gave "walk" to "jump"'s frames)
    with pytest.raises(ConfigError, match=r"prompt 1 \('a person walks'\) would get no frames"):
        _generate(oracle, [0.0, 0.01, 1.0], 3.0)


def test_a_last_prompt_within_half_a_frame_of_the_end_is_refused(oracle):
    # 2.99 s rounds to frame 90 of 90 (7fcffa7 dropped the prompt silently)
    with pytest.raises(ConfigError, match=r"prompt 2 \('a person jumps'\) would get no frames"):
        _generate(oracle, [0.0, 2.99], 3.0)


def test_a_last_prompt_near_the_end_gets_its_last_frames(oracle):
    # 2.94 s * 30 = 88.2 -> frame 88: the last two frames are "jump"
    motion = _generate(oracle, [0.0, 2.94], 3.0)
    assert _runs(motion) == [(0, 88, 1), (88, 90, 2)]


def test_prompts_longer_than_a_window_keep_their_caption_across_windows(oracle):
    # max_frames 64: the first prompt spans three windows, the second two
    motion = _generate(oracle, [0.0, 5.0], 8.0, window=48, overlap=12)
    assert _runs(motion) == [(0, 150, 1), (150, 240, 2)]


def test_batched_prompts_each_drive_their_own_motion(oracle):
    motions = oracle.generate_batch(list(CAPTIONS), seconds=[1.0, 4.0, 2.5], steps=2, guidance={"text": 1.0})
    assert [_runs(m) for m in motions] == [[(0, 30, 1)], [(0, 120, 2)], [(0, 75, 3)]]
