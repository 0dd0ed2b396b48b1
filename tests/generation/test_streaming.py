"""Streaming generation: the chunks joined equal generate, follow the audio as it comes, and stay bounded."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from motioncraft.errors import ConfigError, InputFileError
from motioncraft.generation import MotionCraft
from motioncraft.generation.conditions import load_condition
from motioncraft.generation.streaming import MotionStream

SR = 16000


def voice(seconds: float) -> np.ndarray:
    t = np.arange(int(seconds * SR)) / SR
    return (0.3 * np.sin(2 * np.pi * 180 * t) * np.clip(np.sin(2 * np.pi * 3 * t), 0.05, None)).astype(np.float32)


def chunks(y: np.ndarray, size: int):
    return (y[i : i + size] for i in range(0, len(y), size))


class Replay:
    """A streaming extractor handing out precomputed features as the audio they belong to arrives."""

    def __init__(self, features: np.ndarray, sample_rate: int):
        self.features, self.sample_rate, self.done, self.received = features, sample_rate, 0, 0

    def push(self, samples: np.ndarray) -> np.ndarray:
        self.received += len(samples)
        end = max(self.done, min(len(self.features), self.received * 30 // self.sample_rate - 1))
        out, self.done = self.features[self.done : end], end
        return out

    def pending(self) -> np.ndarray:
        return self.features[self.done : self.done]

    def finish(self) -> np.ndarray:
        out, self.done = self.features[self.done :], len(self.features)
        return out


@pytest.fixture(scope="module")
def pipe(model_dir, branch_dirs) -> MotionCraft:
    return MotionCraft.load(model_dir, branches=[branch_dirs["speech"]], device="cpu")


def test_stream_with_a_full_first_window_equals_generate_bit_for_bit(pipe):
    y = voice(4.3)  # 129 frames: windows of 48 with 12 known, the last reaching back
    condition = load_condition("speech", (y, SR), registry=pipe.registry)
    whole = pipe.generate(conditions={"speech": condition}, seed=3, steps=2)
    stream = MotionStream(
        pipe, sample_rate=SR, seed=3, steps=2, first="window", extractor=Replay(condition.features.numpy(), SR)
    )
    parts = list(stream.run(chunks(y, 1237)))  # chunks that align with no window
    assert len(parts) > 2
    assert [p.meta["stream_start"] for p in parts] == list(np.cumsum([0] + [p.num_frames for p in parts[:-1]]))
    assert torch.equal(torch.cat([p.data for p in parts]), whole.data)


def test_windows_end_on_hop_aligned_chunks_with_padded_lookahead(pipe):
    stream = MotionStream(pipe, sample_rate=SR, steps=1, hop=30, lookahead="pad")
    y = voice(4.0)
    for k, chunk in enumerate(chunks(y, SR)):
        parts = stream.push(chunk)
        assert [p.num_frames for p in parts] == [30]  # this second's motion, at once
        assert stream.frames_out == 30 * (k + 1)
    assert stream.finish() == []


def test_waiting_for_lookahead_holds_the_last_frames_back_until_more_audio(pipe):
    stream = MotionStream(pipe, sample_rate=SR, steps=1, hop=30, lookahead="wait")
    assert stream.push(voice(1.0)) == []  # 16 kHz in: the resampler and the 1-frame look-ahead hold frames back
    assert [p.num_frames for p in stream.push(voice(1.0))] == [30]
    tail = stream.finish()
    assert sum(p.num_frames for p in tail) == 30 and stream.frames_out == 60


def test_real_extractor_stream_is_continuous_and_as_long_as_the_audio(pipe):
    y = voice(3.1)
    parts = list(pipe.stream(chunks(y, 5000), sample_rate=SR, steps=1, hop=20))
    motion = torch.cat([p.data for p in parts])
    assert motion.shape == (round(3.1 * 30), 322)
    assert torch.isfinite(motion).all()
    assert all(p.fps == 30 for p in parts)
    # world space: each chunk continues where the last ended (no jump back to the origin)
    steps = (motion[1:, :3] - motion[:-1, :3]).norm(dim=-1)
    starts = np.cumsum([p.num_frames for p in parts[:-1]])
    assert steps[starts - 1].max() <= 5 * steps.median() + 1e-3


def test_state_stays_bounded_over_many_chunks(pipe):
    stream = MotionStream(pipe, sample_rate=SR, steps=1, hop=40)
    sizes = []
    for chunk in chunks(voice(24.0), 7001):
        stream.push(chunk)
        sizes.append(stream.state_sizes())
    late = sizes[len(sizes) // 4 :]
    assert {s["tail_frames"] for s in late} == {stream.window}
    # features from W frames before the next new frame, up to a hop and a chunk ahead
    assert max(s["feature_frames"] for s in late) <= stream.window + stream.hop + 7001 * 30 // SR + 1
    assert max(s["extractor_samples"] for s in late) <= 4 * 512
    assert stream.frames_out >= 30 * 24 - stream.hop - 2


@pytest.mark.parametrize(
    ("samples", "message"),
    [
        (np.zeros((800, 2), np.float32), "must be mono"),
        (np.array([0.1, np.nan, 0.2], np.float32), "NaN or infinite"),
        (np.array(["a", "b"]), "expected float or int16"),
    ],
)
def test_bad_chunks_are_one_line_errors(pipe, samples, message):
    stream = MotionStream(pipe, sample_rate=SR, steps=1)
    with pytest.raises(InputFileError, match=message) as info:
        stream.push(samples)
    assert "\n" not in str(info.value)


def test_int16_pcm_is_scaled_like_float(pipe):
    pcm = np.round(voice(2.0) * 32767).astype(np.int16)
    as_float = list(pipe.stream([pcm / np.float32(32768)], sample_rate=SR, steps=1, hop=30))
    as_pcm = list(pipe.stream([pcm], sample_rate=SR, steps=1, hop=30))
    assert torch.equal(torch.cat([p.data for p in as_float]), torch.cat([p.data for p in as_pcm]))


def test_an_empty_stream_is_an_error(pipe):
    with pytest.raises(InputFileError, match="empty"):
        list(pipe.stream([], sample_rate=SR))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"sample_rate": 0}, "sample_rate must be a positive integer"),
        ({"sample_rate": 16000.5}, "sample_rate must be a positive integer"),
        ({"sample_rate": SR, "hop": 0}, "hop must be between 1"),
        ({"sample_rate": SR, "hop": 10, "overlap": 5}, "hop or overlap, not both"),
        ({"sample_rate": SR, "lookahead": "peek"}, "unknown lookahead"),
        ({"sample_rate": SR, "first": "half"}, "unknown first"),
        ({"sample_rate": SR, "modality": "music"}, "no music branch is loaded"),
        ({"sample_rate": SR, "steps": 0}, "steps must be between"),
    ],
)
def test_bad_settings_are_one_line_errors(pipe, kwargs, message):
    with pytest.raises(ConfigError, match=message):
        MotionStream(pipe, **kwargs)


def test_a_modality_without_a_streamer_is_refused(model_dir, branch_dirs):
    music = MotionCraft.load(model_dir, branches=[branch_dirs["music"]], device="cpu")
    with pytest.raises(ConfigError, match="cannot be streamed"):
        MotionStream(music, sample_rate=SR, modality="music")


def test_warming_up_changes_nothing_the_stream_outputs(pipe):
    y = voice(3.1)
    cold = list(MotionStream(pipe, sample_rate=SR, seed=5, steps=2, lookahead="pad").run(chunks(y, 4000)))
    stream = MotionStream(pipe, sample_rate=SR, seed=5, steps=2, lookahead="pad")
    fresh = stream.state_sizes()
    assert stream.warm_up() > 0
    assert stream.state_sizes() == fresh and stream.frames_out == 0
    warm = list(stream.run(chunks(y, 4000)))
    assert [m.num_frames for m in warm] == [m.num_frames for m in cold]
    for a, b in zip(warm, cold, strict=True):
        assert torch.equal(a.data, b.data)
    with pytest.raises(ConfigError, match="before the first audio chunk"):
        stream.warm_up()
