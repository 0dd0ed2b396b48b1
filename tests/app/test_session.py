"""The app's request handling without a browser: files of each format, audio length, bad uploads, upload names."""

from __future__ import annotations

import json

import pytest

import motioncraft
from motioncraft.app.session import Request, Studio
from motioncraft.errors import ConfigError, InputFileError
from motioncraft.export import read_bvh, read_gltf
from motioncraft.motion.motion import Motion
from motioncraft.render import probe_video

FRAME = 1 / 30


@pytest.fixture(scope="module")
def studio(model_dir, branch_dirs, tmp_path_factory):
    pipeline = motioncraft.load(model_dir, branches=[branch_dirs["speech"]], device="cpu")
    studio = Studio(pipeline, root=tmp_path_factory.mktemp("studio"), max_seconds=10, video_size=(160, 96))
    yield studio
    studio.close()


def test_text_request_writes_every_format(studio):
    result = studio.generate(Request(text="a person walks forward", seconds=1.0, steps=2, seed=3))
    assert result.folder.parent == studio.results
    assert result.motion.num_frames == 30
    video = probe_video(result.video)
    assert video.num_frames == 30 and abs(video.seconds - 1.0) <= FRAME
    assert Motion.load(result.downloads["npz"]).num_frames == 30
    assert read_bvh(result.downloads["bvh"]).num_frames == 30
    glb = read_gltf(result.downloads["glb"])
    assert glb.num_frames == 30 and glb.num_joints == 55 and glb.num_vertices > 0  # mannequin included
    record = json.loads(result.downloads["json"].read_text())
    assert record["seed"] == 3 and record["frames"] == 30 and record["files"]["glb"] == "motion.glb"
    assert 'class="mc-viewer"' in result.viewer and "<script" not in result.viewer  # the page has the script


def test_speech_request_lasts_as_long_as_the_audio(studio, wav):
    result = studio.generate(Request(text="a person is giving a speech", inputs={"speech": str(wav)}, steps=2))
    assert abs(result.motion.seconds - 1.5) <= FRAME
    video = probe_video(result.video)
    assert video.has_audio and abs(video.seconds - 1.5) <= 2 * FRAME
    stored = json.loads(result.downloads["json"].read_text())["inputs"]["speech"]
    assert stored["file"] == "talk.wav" and len(stored["sha256"]) == 64


def test_timeline_and_guidance(studio):
    plan = "0 a person walks forward\n0.5 then waves"
    result = studio.generate(Request(timeline=plan, seconds=1.0, steps=2, guidance={"text": 2.0}))
    timeline = json.loads(result.downloads["json"].read_text())["timeline"]
    assert [t["text"] for t in timeline] == ["a person walks forward", "then waves"]


def test_bad_upload_is_one_line_and_the_studio_keeps_working(studio, tmp_path):
    bad = tmp_path / "bad.wav"
    bad.write_text("this is not audio\n")
    with pytest.raises(InputFileError) as info:
        studio.generate(Request(text="hello", inputs={"speech": str(bad)}, steps=2))
    assert "bad.wav" in str(info.value) and "\n" not in str(info.value)
    assert studio.generate(Request(text="a person waves", seconds=0.5, steps=2)).motion.num_frames == 15


@pytest.mark.parametrize(
    "request_, message",
    [
        (Request(), "give a prompt"),
        (Request(text="x", seconds=11), "at most 10 s"),
        (Request(text="x", steps=0), "steps must be between 1 and 200"),
        (Request(text="x", inputs={"music": "m.wav"}), "no branch is loaded for music"),
    ],
)
def test_bad_requests(studio, request_, message, tmp_path):
    if request_.inputs:
        (tmp_path / "m.wav").write_bytes(b"")
        request_ = Request(text="x", inputs={"music": str(tmp_path / "m.wav")})
    with pytest.raises(ConfigError, match=message):
        studio.generate(request_)


def test_upload_names_cannot_escape_the_upload_folder(studio, wav):
    for name in ("../../x.wav", "..\\..\\x.wav", "/etc/passwd", "..", "a b/../../c?.WAV"):
        stored = studio.store_upload(wav, name)
        assert stored.resolve().is_relative_to(studio.uploads), name
        assert stored.read_bytes() == wav.read_bytes()
    assert studio.store_upload(wav, "../../x.wav").name == "x.wav"
    assert not (studio.root.parent / "x.wav").exists() and not (studio.root.parent.parent / "x.wav").exists()
    # a request's input that lies outside the upload folder is copied in before use
    result = studio.generate(Request(text="talk", inputs={"speech": str(wav)}, steps=2))
    assert result.folder.is_relative_to(studio.root)


def test_audio_longer_than_the_servers_limit_is_refused(studio, long_wav):
    with pytest.raises(InputFileError, match=r"long.wav: lasts over 10 s, the longest this server takes"):
        studio.generate(Request(text="a long talk", inputs={"speech": str(long_wav)}, steps=2))


def test_installed_modalities_without_a_loaded_branch_are_named_on_the_page(studio):
    # the shipped music plugin (and any other installed one) has no loaded branch: its input cannot work
    installed = set(studio.pipeline.registry.specs())
    assert studio.modalities == ["speech"] and "music" in installed
    assert studio.unloaded_modalities == sorted(installed - {"speech"})
    pytest.importorskip("gradio")
    from motioncraft.app.page import build_page

    page = build_page(studio)
    texts = [str(c.get("props", {}).get("value", "")) for c in page.config["components"]]
    also = "Also installed: " + ", ".join(studio.unloaded_modalities)
    assert any(also in t and "--branch" in t for t in texts), texts
