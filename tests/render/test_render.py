"""render_motion end to end on tiny clips: streams, frame counts, styles, validation and atomic failure."""

from __future__ import annotations

import math

import imageio.v3 as iio
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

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


def _real_layout_amass_standing(path, frames: int = 12):
    """An npz with every key of an AMASS SMPL-X ``*_stageii.npz`` (SMPL-X N release): a person standing
    upright in AMASS's Z-up world (root_orient (pi/2, 0, 0), pelvis ~0.95 m above the floor z = 0), turning
    slowly about the vertical so that the front camera follows a real heading."""
    rng = np.random.default_rng(0)
    poses = np.zeros((frames, 165))
    yaw = np.linspace(0.0, 0.3, frames)  # about the world's +Z: R = Rz(yaw) @ Rx(pi/2)
    upright = Rotation.from_rotvec([math.pi / 2, 0, 0])
    poses[:, 0:3] = (Rotation.from_rotvec(np.c_[0 * yaw, 0 * yaw, yaw]) * upright).as_rotvec()
    poses[:, 3:66] = rng.normal(scale=0.03, size=(frames, 63))
    trans = np.c_[np.linspace(0, 0.5, frames), np.zeros(frames), np.full(frames, 0.95)]
    np.savez(
        path,
        gender=np.array("neutral"),
        surface_model_type=np.array("smplx"),
        mocap_frame_rate=np.array(120.0),
        mocap_time_length=np.array(frames / 120),
        markers_latent=np.zeros((53, 3)),
        latent_labels=np.array(["C7"] * 53),
        markers_latent_vids=np.zeros(53, np.int64),
        trans=trans,
        poses=poses,
        betas=rng.normal(scale=0.5, size=16),
        num_betas=np.array(16),
        root_orient=poses[:, 0:3],
        pose_body=poses[:, 3:66],
        pose_hand=poses[:, 75:165],
        pose_jaw=poses[:, 66:69],
        pose_eye=poses[:, 69:75],
    )
    return path


def test_a_real_layout_amass_file_renders_upright(tmp_path):
    from motioncraft.motion import Motion

    motion = Motion.load(_real_layout_amass_standing(tmp_path / "stand_stageii.npz"))  # as `motioncraft render` reads
    scene = build_scene(motion, size=SIZE)
    head, feet = scene.joints[:, 15], scene.joints[:, [10, 11]].mean(axis=1)
    assert (head[:, 1] - feet[:, 1] > 1.3).all()  # posed joints: head above the feet along the render's up
    assert abs(scene.floor_y - feet[:, 1].min()) < 0.1  # the floor is under the soles, not beside the body
    for camera in scene.cameras:  # on screen, every frame: head near the top, feet near the bottom
        for frame in range(motion.num_frames):
            (hx, hy), (fx, fy) = camera.project(np.stack([head[frame], feet[frame]]), frame)[0]
            assert fy - hy > 0.5 * SIZE[1] and abs(fx - hx) < 0.15 * SIZE[1]
