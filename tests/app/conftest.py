"""Fixtures for the web app: a tiny model with a speech branch, a wav, and ``motioncraft serve`` on 127.0.0.1."""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
import time
import urllib.request
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

#: the server gets this long to import Gradio and torch and load the model (minutes on an overloaded 2-core machine)
START_TIMEOUT = 600.0


def write_wav(path: Path, seconds: float, rate: int = 16000) -> Path:
    """A speech-like test signal: a 180 Hz tone with a 3 Hz syllable envelope."""
    import soundfile

    t = np.arange(int(round(seconds * rate))) / rate
    samples = 0.3 * np.sin(2 * np.pi * 180 * t) * (0.5 + 0.5 * np.sin(2 * np.pi * 3 * t)) ** 2
    soundfile.write(path, samples.astype(np.float32), rate, subtype="PCM_16")
    return path


@pytest.fixture
def wav(tmp_path) -> Path:
    return write_wav(tmp_path / "talk.wav", 1.5)


@pytest.fixture
def long_wav(tmp_path) -> Path:
    return write_wav(tmp_path / "long.wav", 10.5)


@pytest.fixture(scope="module")
def voice_48k(tmp_path_factory) -> Path:
    """3 s of the test signal at a browser microphone's 48 kHz."""
    return write_wav(tmp_path_factory.mktemp("mic") / "voice.wav", 3.0, rate=48000)


@dataclass
class Server:
    url: str
    workdir: Path
    process: subprocess.Popen
    log: Path

    def log_text(self) -> str:
        return self.log.read_text(errors="replace")[-4000:]


def _free_port() -> int:
    with contextlib.closing(socket.socket(socket.AF_INET, socket.SOCK_STREAM)) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="session")
def server(model_dir, branch_dirs, tmp_path_factory) -> Server:
    """``motioncraft serve`` on the tiny model + speech branch, 127.0.0.1 only, 2 sampling steps, small video."""
    pytest.importorskip("gradio")
    root = tmp_path_factory.mktemp("serve")
    workdir = root / "app"
    port = _free_port()
    log = root / "server.log"
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "GRADIO_ANALYTICS_ENABLED": "False", "OMP_NUM_THREADS": "1"}
    cmd = [
        sys.executable,
        "-m",
        "motioncraft.cli.main",
        "serve",
        "--model",
        str(model_dir),
        "--branch",
        str(branch_dirs["speech"]),
        "--host",
        "127.0.0.1",
        "--port",
        str(port),
        "--device",
        "cpu",
        "--steps",
        "2",
        "--max-seconds",
        "10",
        "--video-size",
        "320x180",
        "--workdir",
        str(workdir),
    ]
    with open(log, "wb") as fh:
        process = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, cwd=root, env=env)
    url = f"http://127.0.0.1:{port}/"
    server = Server(url, workdir, process, log)
    deadline = time.monotonic() + START_TIMEOUT
    try:
        while True:
            if process.poll() is not None:
                pytest.fail(f"motioncraft serve exited with {process.returncode}:\n{server.log_text()}")
            try:
                with urllib.request.urlopen(url, timeout=5) as response:
                    if response.status == 200:
                        break
            except OSError:
                pass
            if time.monotonic() > deadline:
                pytest.fail(f"motioncraft serve did not answer within {START_TIMEOUT:.0f} s:\n{server.log_text()}")
            time.sleep(0.5)
        yield server
    finally:
        process.terminate()
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=20)
