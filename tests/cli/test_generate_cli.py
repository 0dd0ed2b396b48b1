"""``motioncraft generate`` end to end on a tiny model: files, sidecar, and every bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from motioncraft.cli.generate import main
from motioncraft.errors import ConfigError, InputFileError, OutputExistsError
from motioncraft.motion import Motion


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory) -> Path:
    import torch

    from motioncraft.checkpoints import save_model
    from motioncraft.models.config import BackboneConfig
    from motioncraft.models.text_to_motion import TextToMotionModel

    torch.manual_seed(0)
    config = BackboneConfig.named(
        "tiny", num_layers=1, part_dim=16, ff_dim=32, num_heads=2, moe_placement="none", max_frames=64
    )
    text = {"backend": {"name": "minilm"}, "width": 32, "num_layers": 1, "num_heads": 2, "dropout": 0.0, "ff_dim": 64}
    return save_model(TextToMotionModel(config, text), tmp_path_factory.mktemp("m") / "model")


def _speech(path: Path, seconds: float = 1.0, sr: int = 16000, amplitude: float = 0.3) -> Path:
    t = np.arange(int(seconds * sr)) / sr
    sf.write(
        path, (amplitude * np.sin(2 * np.pi * 220 * t) * (0.6 + 0.4 * np.sin(2 * np.pi * 5 * t))).astype(np.float32), sr
    )
    return path


def _write(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


def test_generate_writes_every_format_and_a_reproducible_sidecar(tiny_model, tmp_path):
    out = tmp_path / "out dir é"  # spaces and non-ASCII in the path
    args = [
        "--model",
        str(tiny_model),
        "--text",
        "a person waves",
        "--seconds",
        "1",
        "--steps",
        "2",
        "--format",
        "npz,bvh,mp4,gif",
        "--out",
        str(out),
        "--no-progress",
    ]
    assert main(args) == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "motion.bvh",
        "motion.gif",
        "motion.json",
        "motion.mp4",
        "motion.npz",
    ]
    sidecar = json.loads((out / "motion.json").read_text())
    assert sidecar["seed"] == 0 and sidecar["steps"] == 2 and sidecar["frames"] == 30
    assert sidecar["checkpoints"]["backbone_id"] and sidecar["versions"]["torch"]
    motion = Motion.load(out / "motion.npz")
    assert motion.num_frames == 30
    again = tmp_path / "again"
    assert main([*args[:-3], "--out", str(again), "--no-progress"]) == 0
    assert np.array_equal(np.load(out / "motion.npz")["poses"], np.load(again / "motion.npz")["poses"])


def test_generate_sampler_flag_reaches_the_motion_and_the_sidecar(tiny_model, tmp_path, capsys):
    base = ["--model", str(tiny_model), "--text", "a person waves", "--seconds", "1", "--steps", "3", "--no-progress"]
    assert main([*base, "--sampler", "dpmpp", "--out", str(tmp_path / "dpmpp")]) == 0
    assert main([*base, "--sampler", "ddim", "--out", str(tmp_path / "ddim")]) == 0
    assert json.loads((tmp_path / "dpmpp" / "motion.json").read_text())["sampler"] == "dpmpp"
    from motioncraft.diffusion.samplers import DEFAULT_SAMPLER, DEFAULT_STEPS

    assert main([*base[:-3], "--no-progress", "--out", str(tmp_path / "default")]) == 0  # no --steps, no --sampler
    sidecar = json.loads((tmp_path / "default" / "motion.json").read_text())
    assert (sidecar["sampler"], sidecar["steps"]) == (DEFAULT_SAMPLER, DEFAULT_STEPS)
    a, b = (np.load(tmp_path / name / "motion.npz")["poses"] for name in ("dpmpp", "ddim"))
    assert np.isfinite(a).all() and not np.array_equal(a, b)
    with pytest.raises(SystemExit):
        main([*base, "--sampler", "euler", "--out", str(tmp_path / "bad")])
    assert "dpmpp" in capsys.readouterr().err


def test_timeline_and_batched_prompts(tiny_model, tmp_path):
    out = tmp_path / "timeline"
    assert (
        main(
            [
                "--model",
                str(tiny_model),
                "--text",
                "a person walks forward",
                "--text",
                "then sits down",
                "--at",
                "0,1",
                "--seconds",
                "2",
                "--steps",
                "1",
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 0
    )
    assert [s["text"] for s in json.loads((out / "motion.json").read_text())["timeline"]] == [
        "a person walks forward",
        "then sits down",
    ]
    prompts = tmp_path / "prompts.txt"
    prompts.write_text("a person jumps\n# a comment\na person bows\n")
    batch = tmp_path / "batch"
    assert (
        main(
            [
                "--model",
                str(tiny_model),
                "--prompts",
                str(prompts),
                "--seconds",
                "1",
                "--steps",
                "1",
                "--out",
                str(batch),
                "--no-progress",
            ]
        )
        == 0
    )
    assert sorted(p.name for p in batch.glob("*.npz")) == ["000_a-person-jumps.npz", "001_a-person-bows.npz"]


@pytest.mark.parametrize(
    ("make", "error", "match"),
    [
        (lambda d: d / "missing.wav", InputFileError, "not found"),
        (lambda d: _write(d / "empty.wav", b""), InputFileError, "empty.wav"),
        (lambda d: _write(d / "text.wav", b"hello, not audio"), InputFileError, "text.wav"),
        (lambda d: _speech(d / "silent.wav", amplitude=0.0), InputFileError, "silent"),
        (lambda d: _speech(d / "short.wav", seconds=0.05), InputFileError, "short"),
    ],
)
def test_bad_audio_is_one_clear_error_and_nothing_is_written(model_dir, branch_dirs, tmp_path, make, error, match):
    audio = make(tmp_path)
    out = tmp_path / "out"
    with pytest.raises(error, match=match):
        main(
            [
                "--model",
                str(model_dir),
                "--branch",
                str(branch_dirs["speech"]),
                "--speech",
                str(audio),
                "--steps",
                "1",
                "--out",
                str(out),
                "--no-progress",
            ]
        )
    assert not out.exists() and not list(tmp_path.glob(".out.*"))


def test_truncated_audio_is_refused(model_dir, branch_dirs, tmp_path):
    whole = _speech(tmp_path / "whole.wav", seconds=2.0)
    cut = tmp_path / "cut.wav"
    cut.write_bytes(whole.read_bytes()[: whole.stat().st_size // 3])
    with pytest.raises(InputFileError, match="cut.wav"):
        main(
            [
                "--model",
                str(model_dir),
                "--branch",
                str(branch_dirs["speech"]),
                "--speech",
                str(cut),
                "--steps",
                "1",
                "--out",
                str(tmp_path / "o"),
            ]
        )


def test_mp4_with_speech_has_an_audio_stream_of_the_right_duration(model_dir, branch_dirs, tmp_path):
    from motioncraft.render.video import probe_video

    audio = _speech(tmp_path / "talk.wav", seconds=1.5)
    out = tmp_path / "talk"
    assert (
        main(
            [
                "--model",
                str(model_dir),
                "--branch",
                str(branch_dirs["speech"]),
                "--speech",
                str(audio),
                "--steps",
                "1",
                "--format",
                "mp4,npz",
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 0
    )
    info = probe_video(out / "motion.mp4")
    assert info.has_audio and abs(info.seconds - 1.5) < 0.1
    sidecar = json.loads((out / "motion.json").read_text())
    assert len(sidecar["inputs"]["speech"]["sha256"]) == 64


@pytest.mark.parametrize("suffix", ["m4a", "webm", "mp4", "mov"])
def test_phone_browser_and_video_audio_gives_motion_of_its_length(
    model_dir, branch_dirs, tmp_path, suffix, encode_media
):
    from motioncraft.audio import load_audio

    media = encode_media(_speech(tmp_path / "talk.wav", seconds=1.7, sr=44100), tmp_path / f"talk.{suffix}")
    samples, sr = load_audio(media, target_sr=16000)
    out = tmp_path / "out"
    assert (
        main(
            [
                "--model",
                str(model_dir),
                "--branch",
                str(branch_dirs["speech"]),
                "--speech",
                str(media),
                "--steps",
                "1",
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 0
    )
    motion = Motion.load(out / "motion.npz")
    assert abs(motion.num_frames - len(samples) / sr * 30) <= 1 and abs(motion.num_frames - 1.7 * 30) <= 1


def test_a_video_without_sound_is_one_clear_error(model_dir, branch_dirs, tmp_path, encode_media):
    video = encode_media(None, tmp_path / "screen.mp4", audio=False)
    out = tmp_path / "out"
    with pytest.raises(InputFileError, match="screen.mp4: is a video without a sound track") as err:
        main(
            [
                "--model",
                str(model_dir),
                "--branch",
                str(branch_dirs["speech"]),
                "--speech",
                str(video),
                "--steps",
                "1",
                "--out",
                str(out),
                "--no-progress",
            ]
        )
    assert "\n" not in str(err.value) and not out.exists()


def test_the_default_npz_opens_upright_in_a_z_up_tool(tiny_model, tmp_path, monkeypatch):
    """``generate`` writes AMASS (Z-up) by default: a standing frame has its head above its feet along +Z, read
    with numpy and scipy only (rest skeleton turned by the file's root_orient)."""
    import torch
    from scipy.spatial.transform import Rotation

    from motioncraft.generation.pipeline import MotionCraft
    from motioncraft.motion import layout
    from motioncraft.skeleton.rest_pose import rest_joints

    standing = torch.zeros(30, layout.FRAME_DIM)  # our Y-up world: zero pose stands upright, soles at y = 0
    standing[:, layout.SLICES["trans"]] = torch.tensor([0.0, 1.3, 0.0])
    monkeypatch.setattr(MotionCraft, "generate", lambda self, *a, **k: Motion(standing.clone()))
    out = tmp_path / "out"
    assert (
        main(["--model", str(tiny_model), "--text", "a person stands still", "--out", str(out), "--no-progress"]) == 0
    )
    with np.load(out / "motion.npz", allow_pickle=False) as z:
        root, trans, betas, body = z["root_orient"][0], z["trans"][0], z["betas"], z["pose_body"][0]
    assert not body.any()
    rest = rest_joints(torch.from_numpy(betas), dtype=torch.float64).numpy()
    world = Rotation.from_rotvec(root).apply(rest - rest[0]) + rest[0] + trans
    head, feet = world[15], world[[10, 11]].mean(axis=0)
    assert head[2] - feet[2] > 1.3 and np.hypot(*(head[:2] - feet[:2])) < 0.1


def test_speech_without_a_speech_branch_names_it(tiny_model, tmp_path):
    audio = _speech(tmp_path / "talk.wav")
    with pytest.raises(ConfigError, match="no speech branch"):
        main(["--model", str(tiny_model), "--speech", str(audio), "--steps", "1", "--out", str(tmp_path / "o")])


def test_unknown_format_and_existing_output(tiny_model, tmp_path):
    with pytest.raises(ConfigError, match="unknown --format"):
        main(["--model", str(tiny_model), "--text", "x", "--format", "npz,fbx", "--out", str(tmp_path / "o")])
    existing = tmp_path / "exists"
    existing.mkdir()
    (existing / "keep.txt").write_text("mine")
    with pytest.raises(OutputExistsError, match="--overwrite"):
        main(["--model", str(tiny_model), "--text", "x", "--out", str(existing)])
    assert (existing / "keep.txt").read_text() == "mine"
    assert (
        main(
            [
                "--model",
                str(tiny_model),
                "--text",
                "x",
                "--seconds",
                "1",
                "--steps",
                "1",
                "--out",
                str(existing),
                "--overwrite",
                "--no-progress",
            ]
        )
        == 0
    )
    assert not (existing / "keep.txt").exists() and (existing / "motion.npz").exists()


def test_the_console_command_prints_one_line_and_exits_2(tiny_model, tmp_path):
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "motioncraft.cli.main",
            "generate",
            "--model",
            str(tmp_path / "nope"),
            "--text",
            "x",
            "--out",
            str(tmp_path / "o"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "nope" in lines[0] and "Traceback" not in result.stderr


def test_text_generation_to_npz_skips_the_heavy_imports(tiny_model, tmp_path):
    """The cold path of `generate` stays lean (benchmarks/bench_generate.py): transformers' model stack,
    torch._dynamo (imported by roma, by a meta-device build, by torch.compile), scipy.spatial and scipy.signal (the
    smooth cleanup's filter) each cost about a second; the training and audio stacks are not needed either."""
    script = (
        "import sys\n"
        "from motioncraft.cli.main import main\n"
        f"code = main(['generate', '--model', {str(tiny_model)!r}, '--text', 'a person walks', '--seconds', '1',"
        f" '--steps', '1', '--no-progress', '--out', {str(tmp_path / 'out')!r}])\n"
        "heavy = sorted(m for m in ('transformers', 'torch._dynamo', 'lightning', 'roma', 'scipy.spatial',"
        " 'scipy.signal', 'torchmetrics', 'jsonargparse', 'librosa') if m in sys.modules)\n"
        "print('HEAVY', ','.join(heavy))\n"
        "sys.exit(code)\n"
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert "HEAVY \n" in result.stdout + "\n", result.stdout
    assert (tmp_path / "out" / "motion.npz").is_file()


def test_guidance_form_flag_reaches_the_sampler_and_the_sidecar(model_dir, branch_dirs, tmp_path):
    speech = _speech(tmp_path / "talk.wav")
    base = [
        "--model",
        str(model_dir),
        "--branch",
        str(branch_dirs["speech"]),
        "--speech",
        str(speech),
        "--text",
        "a person talks",
        "--steps",
        "1",
        "--no-progress",
    ]
    from motioncraft.diffusion.guidance import DEFAULT_GUIDANCE_FORM, GUIDANCE_FORMS

    other = next(f for f in GUIDANCE_FORMS if f != DEFAULT_GUIDANCE_FORM)
    assert main([*base, "--out", str(tmp_path / "default")]) == 0
    assert main([*base, "--guidance-form", other, "--out", str(tmp_path / "other")]) == 0
    forms = [
        json.loads((tmp_path / name / "motion.json").read_text())["guidance_form"] for name in ("default", "other")
    ]
    assert forms == [DEFAULT_GUIDANCE_FORM, other]
    a, b = (np.load(tmp_path / name / "motion.npz")["poses"] for name in ("default", "other"))
    assert not np.array_equal(a, b)
    with pytest.raises(SystemExit):
        main([*base, "--guidance-form", "joint", "--out", str(tmp_path / "bad")])


def test_a_timeline_prompt_without_frames_is_one_error(tiny_model, tmp_path):
    with pytest.raises(ConfigError, match=r"prompt 2 \('then sits down'\) would get no frames"):
        main(
            [
                "--model",
                str(tiny_model),
                "--text",
                "a person walks",
                "--text",
                "then sits down",
                "--at",
                "0,1.99",
                "--seconds",
                "2",
                "--steps",
                "1",
                "--out",
                str(tmp_path / "o"),
                "--no-progress",
            ]
        )
    assert not (tmp_path / "o").exists()


def test_cleanup_flags_are_applied_and_recorded(tiny_model, tmp_path):
    base = ["--model", str(tiny_model), "--text", "a person walks", "--seconds", "1", "--steps", "1", "--no-progress"]
    base += ["--npz-convention", "mc"]
    assert main([*base, "--out", str(tmp_path / "raw")]) == 0
    assert main([*base, "--cleanup", "feet", "--out", str(tmp_path / "clean")]) == 0
    records = [json.loads((tmp_path / name / "motion.json").read_text()) for name in ("raw", "clean")]
    assert [r["cleanup"] for r in records] == [None, "feet"]
    from motioncraft import cleanup_feet

    raw, clean = (Motion.load(tmp_path / name / "motion.npz") for name in ("raw", "clean"))
    assert np.allclose(clean.data.numpy(), cleanup_feet(raw).data.numpy(), atol=1e-5)
    both = ["--cleanup", "feet", "--cleanup", "floor"]
    assert main([*base, *both, "--out", str(tmp_path / "both")]) == 0
    assert json.loads((tmp_path / "both" / "motion.json").read_text())["cleanup"] == "floor,feet"
    from motioncraft.motion.cleanup import cleanup_floor

    floored = Motion.load(tmp_path / "both" / "motion.npz")
    assert np.allclose(floored.data.numpy(), cleanup_feet(cleanup_floor(raw)).data.numpy(), atol=1e-5)
    with pytest.raises(SystemExit):
        main([*base, "--cleanup", "hands", "--out", str(tmp_path / "bad")])
