"""analyze_in_chunks: a chunked frame-wise analysis equals the same analysis of the whole signal."""

from __future__ import annotations

import numpy as np
import pytest

from motioncraft.audio.analysis import analyze_in_chunks
from motioncraft.testing.numerics import assert_close_ulps

SR, HOP, CONTEXT = 1000, 10, 3


def centre_and_flux(samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The sample at each frame centre ``(frames,)`` and its rise from the previous frame, twice ``(2, frames)``."""
    centres = samples[::HOP].astype(np.float64)
    rise = np.diff(centres, prepend=0.0)
    return centres, np.stack([rise, 2 * rise])


@pytest.mark.parametrize("chunk_frames", [1, 7, 40, 1000])
def test_chunks_join_into_the_whole_signal_analysis(chunk_frames: int) -> None:
    ramp = (np.arange(1234, dtype=np.float32) + 1) / 2000  # sample i holds (i + 1) / 2000
    centres, rises = analyze_in_chunks(
        ramp, SR, centre_and_flux, target_sr=SR, hop_length=HOP, context_frames=CONTEXT, chunk_frames=chunk_frames
    )
    frames = round(1234 / HOP)
    expected = (np.arange(frames) * HOP + 1) / 2000
    assert centres.shape == (frames,) and rises.shape == (2, frames)
    np.testing.assert_allclose(centres, expected, rtol=1e-6)
    # the first frame's rise compares against the zero padding before the signal, as in one piece
    whole = centre_and_flux(np.concatenate([np.zeros(CONTEXT * HOP, np.float32), ramp]))[1][:, CONTEXT:]
    # the same frames computed on other slices (vectorised numpy loops round by position): rises are differences
    # of the analysed values, so rounding scales with the largest of those, not with each (tiny) difference
    assert_close_ulps(rises, whole[:, :frames], ulps=16, scale=np.abs(whole[:, :frames]).max())


def test_a_result_of_one_array_is_a_one_tuple() -> None:
    (out,) = analyze_in_chunks(
        np.ones(500, np.float32), SR, lambda s: [s[None, ::HOP]], target_sr=SR, hop_length=HOP, context_frames=0
    )
    assert out.shape == (1, 50) and (out == 1).all()
