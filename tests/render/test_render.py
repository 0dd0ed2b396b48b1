"""render_motion end to end on tiny clips: streams, frame counts, styles, validation and atomic failure."""

from __future__ import annotations

import imageio.v3 as iio
import numpy as np
import pytest

from motioncraft.errors import ConfigError, InputFileError, MotionCraftError, OutputExistsError
from motioncraft.render import RENDER_STYLES, build_scene, probe_video, render_motion
from motioncraft.render.skeleton_video import SkeletonRenderer

SIZE = (160, 90)


def test_skeleton_mp4_with_sound(tmp_path, motion, tone):
    path = render_motion(motion, tmp_path / "m.mp4", size=SIZE, audio=tone, title="walk")
    info = probe_video(path)
    assert (info.num_frames, info.width, info.height) == (20, 160, 90)
    assert info.seconds == pytest.approx(motion.seconds, abs=1 / 30)
    assert info.audio_codec == "aac"


def test_gif_uses_a_centisecond_rate_and_resamples(tmp_path, make_motion):
    motion = make_motion(frames=30)  # 1 s at 30 fps -> 25 fps GIF
    path = render_motion(motion, tmp_path / "m.gif", size=SIZE, views=("front",))
    frames = iio.imread(path, index=None)
    assert frames.shape == (len(motion.resample(25)), 90, 160, 3)
    assert iio.immeta(path, index=0)["duration"] == 40


def test_fps_option_resamples_the_motion(tmp_path, motion):
    path = render_motion(motion, tmp_path / "m.mp4", size=SIZE, fps=15)
    assert probe_video(path).num_frames == len(motion.resample(15))


def test_frames_show_the_motion(motion):
    """Frames change as the body moves and draw bones in the side colours in every panel."""
    renderer = SkeletonRenderer(build_scene(motion, size=SIZE))
    frames = list(renderer.frames())
    assert len(frames) == motion.num_frames
    assert np.abs(frames[0].astype(int) - frames[10].astype(int)).sum() > 0
    half = SIZE[0] // 2
    for panel in (frames[5][:, :half], frames[5][:, half:]):
        blue = (panel[..., 2] > 150) & (panel[..., 0] < 100)
        red = (panel[..., 0] > 150) & (panel[..., 2] < 100)
        assert blue.sum() > 5 and red.sum() > 5


def test_mannequin_style(tmp_path, make_motion):
    motion = make_motion(frames=4)
    path = render_motion(motion, tmp_path / "m.gif", size=SIZE, style="mannequin", fps=motion.fps)
    frames = iio.imread(path, index=None)
    assert frames.shape[0] == 4
    wood = (np.abs(frames[..., 0].astype(int) - 181) < 60) & (frames[..., 2] < 90) & (frames[..., 0] > 90)
    half = SIZE[0] // 2
    assert wood[:, :, :half].sum() > 50 and wood[:, :, half:].sum() > 50
    assert set(RENDER_STYLES) == {"skeleton", "mannequin"}


def test_failure_mid_render_leaves_nothing(tmp_path, motion, monkeypatch):
    calls = {"n": 0}
    draw = SkeletonRenderer.draw

    def failing_draw(self, frame):
        calls["n"] += 1
        if calls["n"] > 5:
            raise RuntimeError("injected failure")
        draw(self, frame)

    monkeypatch.setattr(SkeletonRenderer, "draw", failing_draw)
    with pytest.raises(RuntimeError, match="injected"):
        render_motion(motion, tmp_path / "out" / "m.mp4", size=SIZE)
    assert calls["n"] == 6
    assert not any(p.is_file() for p in tmp_path.rglob("*"))


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"style": "cartoon"}, ConfigError, "skeleton, mannequin"),
        ({"views": ("front", "top")}, ConfigError, "'top'"),
        ({"fps": 0}, ConfigError, "fps"),
        ({"size": (161, 90)}, ConfigError, "even"),
        ({"size": (20, 90)}, ConfigError, "too small"),
        ({"fmt": "gif"}, ConfigError, "does not end"),
    ],
)
def test_bad_arguments_fail_before_drawing(tmp_path, motion, kwargs, error, match):
    with pytest.raises(error, match=match):
        render_motion(motion, tmp_path / "m.mp4", **{"size": SIZE, **kwargs})
    assert list(tmp_path.iterdir()) == []


def test_bad_outputs_and_audio(tmp_path, motion):
    existing = tmp_path / "m.mp4"
    existing.write_bytes(b"keep")
    with pytest.raises(OutputExistsError, match="m.mp4"):
        render_motion(motion, existing, size=SIZE)
    assert existing.read_bytes() == b"keep"
    noise = tmp_path / "voice.wav"
    noise.write_bytes(b"\x00garbage" * 10)
    with pytest.raises(InputFileError, match="voice.wav"):
        render_motion(motion, tmp_path / "n.mp4", size=SIZE, audio=noise)
    with pytest.raises(ConfigError, match="sound"):
        render_motion(motion, tmp_path / "n.gif", size=SIZE, audio=noise)
    blocker = tmp_path / "blocker"
    blocker.write_text("")
    with pytest.raises(MotionCraftError, match="not a directory"):
        render_motion(motion, blocker / "n.mp4", size=SIZE)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["blocker", "m.mp4", "voice.wav"]


def test_real_beat2_clip_with_its_speech(tmp_path, shared_data):
    from motioncraft.motion.motion import Motion

    motion_file = shared_data / "beat2" / "smplxflame_30" / "2_scott_0_1_1.npz"
    wav = shared_data / "beat2" / "wave16k" / "2_scott_0_1_1.wav"
    if not (motion_file.exists() and wav.exists()):
        pytest.skip("BEAT2 sample motion/speech not found")
    motion = Motion.load(motion_file).crop(0, 15)
    info = probe_video(render_motion(motion, tmp_path / "b.mp4", size=SIZE, audio=wav))
    assert info.num_frames == 15 and info.has_audio
