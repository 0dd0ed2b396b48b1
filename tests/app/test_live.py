"""The app's live microphone stream: browser chunks in, a bounded view of the newest motion out, and the page's
``/live`` handler driven as Gradio calls it."""

from __future__ import annotations

import json
import re
import urllib.parse

import numpy as np
import pytest

import motioncraft
from motioncraft.app.live import LiveSession, mono
from motioncraft.app.session import Studio
from motioncraft.errors import ConfigError, InputFileError

RATE = 48000  # what browsers record at


def talk(seconds: float, rate: int = RATE, channels: int = 2) -> np.ndarray:
    """Int16 PCM as a browser's microphone sends it: ``(samples, channels)``, a voiced tone with syllables."""
    t = np.arange(int(seconds * rate)) / rate
    y = 0.3 * np.sin(2 * np.pi * 180 * t) * (0.5 + 0.5 * np.sin(2 * np.pi * 3 * t)) ** 2
    pcm = (y * 32767).astype(np.int16)
    return np.repeat(pcm[:, None], channels, axis=1)


@pytest.fixture(scope="module")
def studio(model_dir, branch_dirs, tmp_path_factory):
    pipeline = motioncraft.load(model_dir, branches=[branch_dirs["speech"]], device="cpu")
    studio = Studio(pipeline, root=tmp_path_factory.mktemp("live"), max_seconds=4, max_steps=10)
    yield studio
    studio.close()


def _payload(viewer: str) -> dict:
    match = re.search(r'data-motion="([^"]*)"', viewer)
    assert match, viewer[:200]
    import html

    return json.loads(html.unescape(match.group(1)))


def test_mono_downmixes_and_scales_what_a_browser_sends():
    stereo = np.array([[32767, -32768], [16384, 16384]], np.int16)
    np.testing.assert_allclose(mono(stereo), [(32767 - 32768) / 2 / 32768, 0.5], atol=1e-6)
    np.testing.assert_allclose(mono(np.array([0.25, -0.5], np.float64)), [0.25, -0.5])
    assert mono(np.zeros((3, 2), np.float32)).shape == (3,)
    with pytest.raises(InputFileError, match="expected float or int16/int32 PCM"):
        mono(np.array(["a"]))
    with pytest.raises(InputFileError, match=r"must be 1-D or \(samples, channels\)"):
        mono(np.zeros((2, 2, 2), np.float32))


def test_each_second_of_audio_gives_its_second_of_motion_and_the_view_starts_at_it(studio):
    live = studio.open_live(RATE, text="a person talks", steps=2)
    assert studio.live_modality == "speech"
    out = []
    for _ in range(4):
        out.append(live.push(talk(1.0), sample_rate=RATE))
    # hop 30 frames with padded look-ahead: every whole second completes one chunk of 30 frames
    assert [u.new_frames for u in out] == [30, 30, 30, 30]
    assert [u.frames_out for u in out] == [30, 60, 90, 120]
    assert all(u.latency is not None and u.latency > 0 for u in out)
    assert out[-1].seconds_in == pytest.approx(4.0)
    data = _payload(out[-1].viewer)
    # the view holds the last 4 s (the server's max_seconds) and plays from the newest chunk
    assert data["frames"] == 120 and data["start"] == 90
    assert "4.0 s of audio in, 4.0 s of motion out" in out[-1].status()


def test_a_half_chunk_gives_nothing_until_its_second_is_complete(studio):
    assert studio.open_live(RATE).stream.steps == 10  # a plain model streams with 10 steps, not generate's 50
    live = studio.open_live(RATE, steps=1)
    first = live.push(talk(0.5), sample_rate=RATE)
    assert first.viewer is None and first.new_frames == 0 and first.latency is None
    assert "0.5 s of audio in, 0.0 s of motion out" in first.status()
    second = live.push(talk(0.5), sample_rate=RATE)
    assert second.new_frames == 30
    end = live.finish()
    assert end.frames_out == 30 and end.new_frames == 0


def test_memory_stays_flat_over_a_long_session(studio):
    live = studio.open_live(RATE, steps=1)
    sizes = []
    for _ in range(12):
        live.push(talk(1.0, channels=1)[:, 0], sample_rate=RATE)
        sizes.append(live.state_sizes())
    assert live.frames_out == 360
    assert sizes[-1]["view_frames"] <= 120 and live.recent_motion().num_frames == 120
    # nothing grows once the window and the view are full (the feature and sample buffers wobble by a frame)
    for key in sizes[0]:
        assert max(s[key] for s in sizes[8:]) <= 1.1 * max(s[key] for s in sizes[4:8]) + 2, key
    assert live.recent_motion().meta["stream_start"] == 240


def test_bad_live_input_is_one_line(studio):
    live = studio.open_live(RATE, steps=1)
    with pytest.raises(InputFileError, match="changed sample rate from 48000 to 44100 Hz"):
        live.push(talk(0.1, rate=44100), sample_rate=44100)
    with pytest.raises(ConfigError, match="steps must be between 1 and 10 on this server"):
        studio.open_live(RATE, steps=50)
    with pytest.raises(ConfigError, match="view_seconds must be positive"):
        LiveSession(studio.pipeline, sample_rate=RATE, view_seconds=0)
    with pytest.raises(ConfigError, match="sample_rate must be a positive integer"):
        studio.open_live(0)


def test_a_server_without_a_streamable_branch_has_no_live_tab(model_dir, branch_dirs, tmp_path):
    pytest.importorskip("gradio")
    from motioncraft.app.page import build_page

    pipeline = motioncraft.load(model_dir, branches=[branch_dirs["music"]], device="cpu")
    studio = Studio(pipeline, root=tmp_path / "app")
    assert studio.live_modality is None
    with pytest.raises(ConfigError, match="live motion needs exactly one loaded branch whose plugin can stream"):
        studio.open_live(RATE)
    page = build_page(studio, default_steps=2)
    assert "live" not in {fn.api_name for fn in page.fns.values()}


def test_the_pages_live_handler_streams_and_stops(studio):
    pytest.importorskip("gradio")
    from motioncraft.app.page import build_page

    page = build_page(studio, default_steps=2)
    fns = {fn.api_name: fn for fn in page.fns.values()}
    assert {"generate", "live", "live_end"} <= set(fns)
    # generation and live chunks queue on the same worker: they share the model
    assert fns["live"].concurrency_id == fns["generate"].concurrency_id == fns["live_end"].concurrency_id
    push, end = fns["live"].fn, fns["live_end"].fn
    view, status, state = push((RATE, talk(1.0)), "", 0, 2, None)
    assert isinstance(state, LiveSession) and "1.0 s of motion out" in status
    assert _payload(view)["frames"] == 30
    view, status, state = push((RATE, talk(0.5)), "", 0, 2, state)
    assert "1.5 s of audio in, 1.0 s of motion out" in status
    view, status, state = end(state)
    assert state is None and status.startswith("Stopped.") and "1.5 s of motion out" in status
    # a bad chunk is one line on the page and resets the session
    _, status, state = push((RATE, np.array(["x"])), "", 0, 2, None)
    assert state is None and "expected float or int16/int32 PCM" in status and "Traceback" not in status
    _, status, _ = push((RATE, talk(0.2)), "", 0, 99, None)
    assert "steps must be between 1 and 10" in urllib.parse.unquote(status)
