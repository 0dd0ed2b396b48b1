"""``motioncraft stream`` on a tiny model: chunk files and JSON lines from a file and from stdin PCM; bad inputs."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
import soundfile as sf

from motioncraft.cli.main import main as cli_main
from motioncraft.cli.stream import main
from motioncraft.errors import ConfigError, InputFileError, OutputExistsError
from motioncraft.motion import Motion

SR = 16000


def voice(seconds: float) -> np.ndarray:
    t = np.arange(int(seconds * SR)) / SR
    return (0.3 * np.sin(2 * np.pi * 180 * t) * np.clip(np.sin(2 * np.pi * 3 * t), 0.05, None)).astype(np.float32)


@pytest.fixture
def args(model_dir, branch_dirs):
    return ["--model", str(model_dir), "--branch", str(branch_dirs["speech"]), "--steps", "1", "--device", "cpu"]


def records(capsys) -> list[dict]:
    return [json.loads(line) for line in capsys.readouterr().out.splitlines()]


def test_a_file_streams_into_chunk_files_and_json_lines(args, tmp_path, capsys):
    audio = tmp_path / "talk.wav"
    sf.write(audio, voice(2.5), SR)
    out = tmp_path / "live"
    assert main([*args, "--input", str(audio), "--hop", "30", "--lookahead", "pad", "--out", str(out)]) == 0
    lines = records(capsys)
    chunks, done = lines[:-1], lines[-1]
    assert done == {"done": True, "chunks": len(chunks), "frames": 75, "audio_seconds": 2.5}
    assert [c["frames"] for c in chunks] == [30, 30, 15]  # one per second of audio, then the rest
    assert [c["start_frame"] for c in chunks] == [0, 30, 60]
    assert all(c["latency_seconds"] >= 0 and c["compute_seconds"] > 0 for c in chunks)
    assert sorted(p.name for p in out.iterdir()) == [c["file"] for c in chunks]  # nothing half-written left
    assert sum(Motion.load(out / c["file"]).num_frames for c in chunks) == 75


def test_stdin_pcm_streams(args, tmp_path, capsys, monkeypatch):
    pcm = np.round(voice(2.0) * 32767).astype("<i2").tobytes()
    monkeypatch.setattr("sys.stdin", io.TextIOWrapper(io.BytesIO(pcm)))
    out = tmp_path / "live"
    assert main([*args, "--input", "-", "--sample-rate", str(SR), "--chunk-seconds", "0.5", "--out", str(out)]) == 0
    done = records(capsys)[-1]
    assert done["frames"] == 60 and done["audio_seconds"] == 2.0


@pytest.mark.parametrize(
    ("extra", "stdin", "error", "message"),
    [
        (["--input", "-"], b"\x01\x02\x03", InputFileError, "odd number of bytes"),
        (["--input", "-"], b"", InputFileError, "empty"),
        (["--input", "-", "--sample-rate", "0"], b"", ConfigError, "--sample-rate must be a positive number"),
        (["--input", "-", "--chunk-seconds", "0"], b"", ConfigError, "--chunk-seconds must be positive"),
        (["--input", "missing.wav"], b"", InputFileError, "missing.wav"),
        (["--input", "talk.wav", "--sample-rate", "22050"], b"", ConfigError, "the file is 16000 Hz"),
    ],
)
def test_bad_inputs_are_errors(args, tmp_path, monkeypatch, extra, stdin, error, message):
    sf.write(tmp_path / "talk.wav", voice(1.0), SR)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr("sys.stdin", io.TextIOWrapper(io.BytesIO(stdin)))
    with pytest.raises(error, match=message):
        main([*args, *extra, "--out", str(tmp_path / "out")])


def test_an_existing_output_folder_is_refused(args, tmp_path):
    (tmp_path / "out").mkdir()
    with pytest.raises(OutputExistsError):
        main([*args, "--input", "-", "--out", str(tmp_path / "out")])


def test_the_command_reports_one_line_and_exit_2(args, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("sys.stdin", io.TextIOWrapper(io.BytesIO(b"\x01")))
    assert cli_main(["stream", *args, "--input", "-", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "odd number of bytes" in err and "\n" not in err and "Traceback" not in err


def test_help_names_the_latency_options(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    assert "--hop" in text and "--lookahead" in text and "--realtime" in text
