"""``motioncraft render``: MP4 with sound and GIF, and bad input as a one-line error (exit 2) naming the file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
import torch

from motioncraft.cli.errors import run_guarded
from motioncraft.cli.render import main
from motioncraft.motion import layout
from motioncraft.motion.motion import Motion
from motioncraft.render import probe_video


@pytest.fixture
def motion_file(tmp_path: Path) -> Path:
    frames = 12
    data = torch.zeros(frames, layout.FRAME_DIM)
    data[:, 3] = 0.5 * torch.sin(torch.arange(frames) / 3.0)  # left hip swings
    data[:, layout.SLICES["trans"]] = torch.tensor([0.0, 1.0, 0.0])
    return Motion(data, 30.0).save(tmp_path / "in.npz")


@pytest.fixture
def wav(tmp_path: Path) -> Path:
    rate = 16000
    t = np.arange(rate) / rate
    path = tmp_path / "speech.wav"
    sf.write(path, 0.3 * np.sin(2 * np.pi * 220 * t), rate)
    return path


def _guarded(argv: list[str], capsys) -> tuple[int, str]:
    code = run_guarded(main, argv)
    return code, capsys.readouterr().err.strip()


def test_mp4_with_audio(tmp_path, motion_file, wav, capsys):
    out = tmp_path / "clip.mp4"
    argv = [str(motion_file), "--out", str(out), "--audio", str(wav), "--size", "160x90", "--no-progress"]
    assert main(argv) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    info = probe_video(out)
    assert (info.num_frames, info.width, info.height, info.has_audio) == (12, 160, 90, True)


def test_gif_one_view_mannequin(tmp_path, motion_file):
    out = tmp_path / "clip.gif"
    argv = [
        str(motion_file),
        "--out",
        str(out),
        "--size",
        "96x64",
        "--views",
        "front",
        "--style",
        "mannequin",
        "--fps",
        "10",
        "--title",
        "",
    ]
    assert main(argv) == 0
    assert probe_video(out).num_frames == len(Motion.load(motion_file).resample(10))


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--style", "toon"], "unknown render style 'toon'"),
        (["--views", "front,top"], "'top'"),
        (["--size", "big"], "WIDTHxHEIGHT"),
        (["--size", "161x90"], "even"),
        (["--fps", "0"], "fps"),
    ],
)
def test_bad_options(tmp_path, motion_file, args, match, capsys):
    out = tmp_path / "o.mp4"
    code, err = _guarded([str(motion_file), "--out", str(out), "--size", "160x90", *args], capsys)
    assert code == 2 and match in err and "\n" not in err
    assert not out.exists()


def test_bad_files_name_the_file_and_write_nothing(tmp_path, motion_file, capsys):
    bad_audio = tmp_path / "voice.wav"
    bad_audio.write_bytes(b"definitely not audio" * 20)
    out = tmp_path / "o.mp4"
    code, err = _guarded([str(motion_file), "--out", str(out), "--audio", str(bad_audio), "--size", "160x90"], capsys)
    assert code == 2 and "voice.wav" in err
    code, err = _guarded([str(motion_file), "--out", str(out), "--audio", str(tmp_path / "gone.wav")], capsys)
    assert code == 2 and "gone.wav" in err
    code, err = _guarded([str(tmp_path / "missing.npz"), "--out", str(out)], capsys)
    assert code == 2 and "missing.npz" in err
    text_file = tmp_path / "notes.npz"
    text_file.write_text("hello")
    code, err = _guarded([str(text_file), "--out", str(out)], capsys)
    assert code == 2 and "notes.npz" in err
    code, err = _guarded([str(motion_file), "--out", str(tmp_path / "o.avi")], capsys)
    assert code == 2 and ".mp4 or .gif" in err
    existing = tmp_path / "old.gif"
    existing.write_bytes(b"keep")
    code, err = _guarded([str(motion_file), "--out", str(existing)], capsys)
    assert code == 2 and "old.gif" in err and existing.read_bytes() == b"keep"
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if ".partial" in p.name]


def test_works_through_the_dispatcher(tmp_path, motion_file):
    """The integrator registers ``render`` in ``motioncraft.cli.main.COMMANDS``; the module fits that table."""
    from motioncraft.cli.main import COMMANDS, dispatch

    commands = {**COMMANDS, "render": ("motioncraft.cli.render", "render a preview")}
    out = tmp_path / "d.gif"
    assert (
        dispatch(["render", str(motion_file), "--out", str(out), "--size", "64x48", "--views", "side"], commands) == 0
    )
    assert probe_video(out).width == 64
