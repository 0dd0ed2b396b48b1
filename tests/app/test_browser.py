"""``motioncraft serve`` in a real browser: Debian's Chromium driven by Playwright, with the network cut off.

Skips where Chromium or Playwright is absent (CI installs Debian's ``chromium`` with apt-get; Playwright's own
browser download is never used: ``executable_path`` points at the system browser). Every request the page
makes to a host other than 127.0.0.1 is aborted and recorded, so the page must work offline.

``MOTIONCRAFT_SCREENSHOT=docs/images/serve.png`` makes the first test save its full-page screenshot there
(the README's picture); ``MOTIONCRAFT_LIVE_SCREENSHOT=F`` saves the Live tab while it streams.
"""

from __future__ import annotations

import io
import json
import os
import shutil
from pathlib import Path
from urllib.parse import urlparse

import numpy as np
import pytest

playwright = pytest.importorskip("playwright.sync_api")
pytest.importorskip("gradio")
PIL = pytest.importorskip("PIL.Image")

CHROMIUM = os.environ.get("MOTIONCRAFT_CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="Chromium is not installed (apt-get install chromium)")

GENERATE_TIMEOUT_MS = 300_000  # one request on a busy 2-core machine, rendering included
FRAME = 1 / 30
LEFT, RIGHT = (47, 111, 219), (217, 83, 79)  # the viewer's left/right bone colours


@pytest.fixture(scope="module")
def driver():
    """One Playwright per module: its sync API cannot run two at once in a thread."""
    with playwright.sync_playwright() as p:
        yield p


@pytest.fixture(scope="module")
def browser(driver):
    chromium = driver.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox", "--disable-gpu"])
    yield chromium
    chromium.close()


def open_page(browser, url: str, **context_options):
    """A new context and page on ``url``, once the app has rendered; ``page.outside`` lists every request that
    tried to leave 127.0.0.1. (Not "networkidle": the page holds a connection open for its live stream.)"""
    context = browser.new_context(viewport={"width": 1180, "height": 860}, **context_options)
    outside: list[str] = []

    def gate(route):
        url = route.request.url
        if urlparse(url).scheme in ("data", "blob") or urlparse(url).hostname == "127.0.0.1":
            route.continue_()
        else:
            outside.append(url)
            route.abort()

    context.route("**/*", gate)
    page = context.new_page()
    page.outside = outside
    page.goto(url, wait_until="load")
    page.locator("#mc-generate").wait_for(timeout=60_000)
    return context, page


@pytest.fixture
def page(browser, server):
    """A fresh page on the app (:func:`open_page`)."""
    context, page = open_page(browser, server.url, accept_downloads=True)
    yield page
    context.close()


def generate(page, *, prompt: str | None = None, seconds: str | None = None) -> str:
    """Fill the form, press Generate, wait for the request to finish and return the status line."""
    if prompt is not None:
        page.locator("#mc-prompt textarea").fill(prompt)
    if seconds is not None:
        page.locator("#mc-seconds input").fill(seconds)
    page.locator("#mc-generate").click()
    wrapper = "document.querySelector('#mc-status [data-testid=markdown-wrapper]')"
    page.wait_for_function(f"() => {wrapper}.classList.contains('pending')", timeout=60_000)
    page.wait_for_function(f"() => !{wrapper}.classList.contains('pending')", timeout=GENERATE_TIMEOUT_MS)
    return page.locator("#mc-status [data-testid=markdown]").inner_text().strip()


def video_seconds(page) -> float:
    page.wait_for_function(
        "() => { const v = document.querySelector('#mc-video video'); return v && v.readyState >= 1 && isFinite(v.duration) }",
        timeout=60_000,
    )
    return page.evaluate("() => document.querySelector('#mc-video video').duration")


def canvas_pixels(page) -> np.ndarray:
    return np.asarray(PIL.open(io.BytesIO(page.locator("#mc-view canvas").screenshot())).convert("RGB"), dtype=np.int16)


def near(pixels: np.ndarray, colour: tuple[int, int, int], tol: int = 40) -> int:
    return int((np.abs(pixels - np.asarray(colour)).max(-1) <= tol).sum())


def test_text_prompt_gives_video_3d_view_and_downloads_offline(page, server, tmp_path):
    status = generate(page, prompt="a person walks forward and waves", seconds="2")
    assert status.startswith("Generated 2.00 s (60 frames at 30 fps)"), status
    assert abs(video_seconds(page) - 2.0) <= 2 * FRAME  # the MP4 plays as long as asked

    # the 3D view: a drawn skeleton (left and right bones), not a blank canvas; pause, scrub and orbit work
    view = "document.querySelector('#mc-view .mc-viewer').mcViewer"
    page.wait_for_function(f"() => {view} !== undefined")
    assert page.evaluate(f"{view}.numFrames") == 60
    page.evaluate(f"{view}.pause(); {view}.seek(0)")
    first = canvas_pixels(page)
    assert first.reshape(-1, 3).std(0).max() > 5, "the 3D view is blank"
    assert near(first, LEFT) > 30 and near(first, RIGHT) > 30, "no skeleton drawn in the 3D view"
    shot = os.environ.get("MOTIONCRAFT_SCREENSHOT")
    if shot:  # the README's picture, before the camera is dragged around
        page.evaluate(f"{view}.seek(30)")
        image = PIL.open(io.BytesIO(page.screenshot(full_page=True))).convert("RGB")
        image.quantize(colors=128).save(shot, optimize=True)
    page.evaluate(f"{view}.seek(59)")
    assert page.evaluate(f"{view}.frame()") == 59 and not page.evaluate(f"{view}.playing()")
    assert np.abs(canvas_pixels(page) - first).max() > 0, "scrubbing did not change the view"
    box = page.locator("#mc-view canvas").bounding_box()
    before_orbit = canvas_pixels(page)
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    page.mouse.down()
    page.mouse.move(box["x"] + box["width"] / 2 + 120, box["y"] + box["height"] / 2, steps=5)
    page.mouse.up()
    assert np.abs(canvas_pixels(page) - before_orbit).max() > 0, "dragging did not orbit the camera"
    page.evaluate(f"{view}.play()")

    # every download is a valid file of its format
    from motioncraft.export import read_bvh, read_gltf
    from motioncraft.motion.motion import Motion

    links = page.locator("#mc-downloads a[href]")
    files = {}
    for i in range(links.count()):
        href = links.nth(i).get_attribute("href")
        name = Path(urlparse(href).path).name
        response = page.request.get(href)
        assert response.ok, href
        files[name] = tmp_path / name
        files[name].write_bytes(response.body())
    assert set(files) == {"motion.npz", "motion.bvh", "motion.glb", "motion.json"}
    assert Motion.load(files["motion.npz"]).num_frames == 60
    assert read_bvh(files["motion.bvh"]).num_frames == 60
    glb = read_gltf(files["motion.glb"])
    assert (glb.num_frames, glb.num_joints) == (60, 55)
    assert json.loads(files["motion.json"].read_text())["frames"] == 60

    assert page.outside == [], f"the page tried to reach the network: {page.outside}"


@pytest.mark.slow  # two more generations with audio and a server-side decode failure: over a minute
def test_audio_upload_and_a_bad_upload(page, server, wav, tmp_path):
    speech = page.locator("#mc-input-speech")
    speech.locator("input[type=file]").set_input_files(str(wav))
    speech.locator("a[download]").wait_for(timeout=60_000)  # uploaded
    status = generate(page, prompt="a person is giving a speech", seconds="")
    assert status.startswith("Generated 1.50 s (45 frames"), status  # as long as the audio
    assert abs(video_seconds(page) - 1.5) <= 2 * FRAME

    bad = tmp_path / "bad.wav"
    bad.write_text("this is a text file, not audio\n")
    speech.get_by_role("button", name="Clear").click()
    speech.locator("input[type=file]").set_input_files(str(bad))
    speech.locator("a[download]").wait_for(timeout=60_000)
    status = generate(page, prompt="a person is giving a speech", seconds="2")
    assert status.startswith("Error: bad.wav:") and "Traceback" not in status, status
    assert str(server.workdir) not in status

    # the page keeps working: drop the bad file and generate again
    speech.get_by_role("button", name="Clear").click()
    assert generate(page, prompt="a person waves", seconds="1").startswith("Generated 1.00 s")
    assert page.outside == [], f"the page tried to reach the network: {page.outside}"


@pytest.fixture(scope="module")
def fake_microphone(driver, voice_48k):
    """A Chromium whose microphone plays a speech-like wav (Chromium's fake capture device, looped)."""
    args = [
        "--no-sandbox",
        "--disable-gpu",
        "--use-fake-ui-for-media-stream",
        "--use-fake-device-for-media-stream",
        f"--use-file-for-fake-audio-capture={voice_48k}",
    ]
    chromium = driver.chromium.launch(executable_path=CHROMIUM, args=args)
    yield chromium
    chromium.close()


def test_live_tab_follows_the_microphone(fake_microphone, server):
    context, page = open_page(fake_microphone, server.url, permissions=["microphone"])
    try:
        page.get_by_role("tab", name="Live (microphone)").click()
        mic = page.locator("#mc-live-mic")
        mic.get_by_role("button", name="Record").click()
        status = page.locator("#mc-live-status [data-testid=markdown]")
        # a few seconds of the looped voice: motion comes out chunk by chunk while recording goes on
        page.wait_for_function(
            "() => /([2-9]|\\d\\d)\\.0 s of motion out/.test("
            "document.querySelector('#mc-live-status [data-testid=markdown]').innerText)",
            timeout=GENERATE_TIMEOUT_MS,
        )
        view = "document.querySelector('#mc-live-view .mc-viewer').mcViewer"
        page.wait_for_function(f"() => {view} !== undefined && {view}.numFrames >= 60")
        pixels = np.asarray(
            PIL.open(io.BytesIO(page.locator("#mc-live-view canvas").screenshot())).convert("RGB"), dtype=np.int16
        )
        assert near(pixels, LEFT) > 30 and near(pixels, RIGHT) > 30, "no skeleton drawn in the live view"
        shot = os.environ.get("MOTIONCRAFT_LIVE_SCREENSHOT")
        if shot:
            PIL.open(io.BytesIO(page.screenshot(full_page=True))).convert("RGB").save(shot)
        mic.get_by_role("button", name="Stop").click()
        page.wait_for_function(
            "() => document.querySelector('#mc-live-status [data-testid=markdown]').innerText.startsWith('Stopped.')",
            timeout=GENERATE_TIMEOUT_MS,
        )
        assert "Error" not in status.inner_text()
        assert page.outside == [], f"the page tried to reach the network: {page.outside}"
    finally:
        context.close()
