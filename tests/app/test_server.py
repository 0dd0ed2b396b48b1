"""``motioncraft serve`` over HTTP (no browser): queued concurrent requests and where uploads are stored."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("gradio")
from gradio_client import Client, handle_file  # noqa: E402  (installed with gradio)

#: ten positional inputs of /generate: text, timeline, speech, seconds, seed, steps, guidance text/speech,
#: speech scale, style
REQUESTS = 8
RESULT_TIMEOUT = 600.0  # seconds for all 8 queued requests on a busy 2-core machine


def _args(text: str, *, speech=None, seconds: float | None = 0.5, seed: int = 0) -> list:
    return [text, "", speech, seconds, seed, 2, "", "", 1.0, "skeleton"]


@pytest.fixture(scope="module")
def client(server):
    # results stay on the server (their paths are checked); generous HTTP timeouts for a busy machine
    return Client(
        server.url,
        verbose=False,
        analytics_enabled=False,
        max_workers=REQUESTS,
        download_files=False,
        httpx_kwargs={"timeout": 120},
    )


def _server_path(value) -> Path:
    """The server-side path of a file output (a FileData dict; a video's is nested under "video")."""
    if isinstance(value, dict):
        return Path(value["video"]["path"] if "video" in value else value["path"])
    return Path(value)


def test_concurrent_requests_queue_and_all_complete(server, client):
    jobs = [client.submit(*_args(f"a person walks, take {i}", seed=i), api_name="/generate") for i in range(REQUESTS)]
    ranks: list[int] = []
    done = threading.Event()

    def watch() -> None:  # bounded: stops when every job is done or after the timeout
        deadline = time.monotonic() + RESULT_TIMEOUT
        while not done.is_set() and time.monotonic() < deadline:
            for job in jobs:
                rank = job.status().rank
                if rank is not None:
                    ranks.append(rank)
            time.sleep(0.2)

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    try:
        results = [job.result(timeout=RESULT_TIMEOUT) for job in jobs]
    finally:
        done.set()
        watcher.join(timeout=5)
    statuses = [r[3] for r in results]
    assert all(s.startswith("Generated 0.50 s (15 frames") for s in statuses), statuses
    videos = [_server_path(r[1]).resolve() for r in results]
    assert len({v.parent for v in videos}) == REQUESTS  # each request its own video
    assert all(v.is_relative_to(server.workdir.resolve()) for v in videos)
    assert max(ranks, default=0) >= 1, "no request was ever seen waiting in the queue"
    assert "Traceback" not in server.log_text()


def test_uploads_stay_in_the_apps_folder(server, client, wav, tmp_path):
    import httpx

    payload = wav.read_bytes()
    with httpx.Client(timeout=60) as http:
        response = http.post(f"{server.url}gradio_api/upload", files=[("files", ("../../x.wav", payload, "audio/wav"))])
    response.raise_for_status()
    (stored,) = response.json()
    assert Path(stored).resolve().is_relative_to(server.workdir.resolve())
    for folder in (server.workdir.parent, server.workdir.parent.parent, Path(stored).parent.parent.parent):
        assert not (folder / "x.wav").exists()
    # generating from it: the app copies it into its own upload folder under a sanitised name
    result = client.predict(*_args("a person talks", speech=handle_file(str(wav)), seconds=None), api_name="/generate")
    assert result[3].startswith("Generated 1.50 s"), result[3]
    kept = [p.resolve() for p in (server.workdir / "uploads").rglob("*.wav")]
    assert kept and all(p.is_relative_to(server.workdir.resolve()) for p in kept)


def test_bad_upload_is_a_short_message(server, client, tmp_path):
    bad = tmp_path / "bad.wav"
    bad.write_text("definitely not audio")
    result = client.predict(*_args("hi", speech=handle_file(str(bad))), api_name="/generate")
    status = result[3]
    assert status.startswith('<span class="mc-error">Error: ') and "bad.wav" in status
    assert "Traceback" not in status and str(server.workdir) not in status
    assert client.predict(*_args("a person waves"), api_name="/generate")[3].startswith("Generated")
