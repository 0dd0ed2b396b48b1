from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
import torch

import motioncraft
from motioncraft.errors import ConfigError, InputFileError
from motioncraft.generation import MotionCraft
from motioncraft.motion import Motion
from motioncraft.motion.cleanup import cleanup_floor

STEPS = 3


@pytest.fixture(scope="module")
def pipe(model_dir, branch_dirs) -> MotionCraft:
    return motioncraft.load(model_dir, branches=[branch_dirs["speech"], branch_dirs["music"]], device="cpu")


def test_text_generation_has_the_requested_length_and_is_reproducible(pipe):
    a = pipe.generate("a person waves with the right hand", seconds=1.5, seed=3, steps=STEPS)
    b = pipe.generate("a person waves with the right hand", seconds=1.5, seed=3, steps=STEPS)
    c = pipe.generate("a person waves with the right hand", seconds=1.5, seed=4, steps=STEPS)
    assert isinstance(a, Motion) and a.fps == 30 and a.num_frames == 45
    assert torch.equal(a.data, b.data)
    assert not torch.equal(a.data, c.data)
    provenance = json.loads(a.meta["generation"])
    assert provenance["timeline"] == [{"at": 0.0, "text": "a person waves with the right hand"}]
    assert a.meta["seed"] == 3 and a.meta["steps"] == STEPS


def test_dpmpp_sampler_is_reproducible_recorded_and_outpaints_long_motions(pipe):
    a = pipe.generate("a person walks", seconds=5.0, seed=3, steps=STEPS, sampler="dpmpp")  # three windows
    b = pipe.generate("a person walks", seconds=5.0, seed=3, steps=STEPS, sampler="dpmpp")
    ddim = pipe.generate("a person walks", seconds=5.0, seed=3, steps=STEPS, sampler="ddim")
    assert a.num_frames == 150 and torch.isfinite(a.data).all() and torch.equal(a.data, b.data)
    assert a.meta["sampler"] == "dpmpp" and not torch.equal(a.data, ddim.data)
    batch = pipe.generate_batch(["a person walks", "a person jumps"], seconds=1.0, seed=3, steps=STEPS, sampler="dpmpp")
    assert [m.meta["sampler"] for m in batch] == ["dpmpp", "dpmpp"]


def test_every_named_sampler_builds_over_the_requested_steps(pipe):
    from motioncraft.diffusion import DEFAULT_SAMPLER, DEFAULT_STEPS, SAMPLERS

    motion = pipe.generate("a person walks", seconds=0.5, seed=0)
    assert (motion.meta["sampler"], motion.meta["steps"]) == (DEFAULT_SAMPLER, DEFAULT_STEPS)

    assert {"ddim", "ddpm", "dpmpp"} <= set(SAMPLERS)
    for name, cls in SAMPLERS.items():
        sampler = pipe._sampler(name, 7)
        assert type(sampler) is cls and sampler.num_steps == 7


def test_bf16_autocast_gives_fp32_motion_close_to_fp32(pipe):
    fp32 = pipe.generate("a person waves with the right hand", seconds=1.0, seed=3, steps=STEPS)
    bf16 = pipe.generate("a person waves with the right hand", seconds=1.0, seed=3, steps=STEPS, precision="bf16")
    assert bf16.data.dtype == torch.float32 and bf16.meta["precision"] == "bf16" and fp32.meta["precision"] == "fp32"
    assert torch.isfinite(bf16.data).all() and not torch.equal(bf16.data, fp32.data)
    # same noise, same model: bf16 rounding moves the result, it does not make another motion
    scale = fp32.data.abs().max()
    assert (bf16.data - fp32.data).abs().max() < 0.25 * scale


def test_motion_longer_than_the_window_is_generated_in_windows(pipe):
    # max_frames is 64: 5 s = 150 frames needs three windows with outpainting
    motion = pipe.generate("a person walks", seconds=5.0, seed=0, steps=STEPS)
    assert motion.num_frames == 150 and torch.isfinite(motion.data).all()


def test_prompt_timeline_gives_one_continuous_motion(pipe):
    motion = pipe.generate(["a person walks forward", "then sits down"], at=[0, 1.0], seconds=2.5, seed=0, steps=STEPS)
    assert motion.num_frames == 75
    texts = [s["text"] for s in json.loads(motion.meta["generation"])["timeline"]]
    assert texts == ["a person walks forward", "then sits down"]


def test_speech_from_an_array_sets_the_length_and_changes_the_motion(pipe):
    sr = 16000
    t = np.arange(int(1.2 * sr)) / sr
    audio = (0.3 * np.sin(2 * np.pi * 180 * t) * (0.5 + 0.5 * np.sin(2 * np.pi * 4 * t))).astype(np.float32)
    with_speech = pipe.generate(speech=(audio, sr), seed=0, steps=STEPS)
    assert abs(with_speech.num_frames - 36) <= 1
    again = pipe.generate(speech=(audio, sr), seed=0, steps=STEPS)
    assert torch.equal(with_speech.data, again.data)
    quiet = pipe.generate(speech=(audio * np.linspace(1, 0.01, audio.size, dtype=np.float32), sr), seed=0, steps=STEPS)
    assert not torch.equal(with_speech.data, quiet.data)
    assert json.loads(with_speech.meta["generation"])["conditions"]["speech"]["kind"] == "array"


def test_text_and_music_combine_with_their_own_guidance(pipe):
    sr = 22050
    t = np.arange(int(1.0 * sr)) / sr
    beat = (np.sin(2 * np.pi * 2 * t) > 0.95).astype(np.float32) * 0.8 + 0.05 * np.sin(2 * np.pi * 440 * t)
    a = pipe.generate(
        "a dancer dances", music=(beat.astype(np.float32), sr), seed=1, steps=STEPS, guidance={"music": 1.0}
    )
    b = pipe.generate(
        "a dancer dances", music=(beat.astype(np.float32), sr), seed=1, steps=STEPS, guidance={"music": 4.0}
    )
    assert a.num_frames == b.num_frames == 30
    assert not torch.equal(a.data, b.data)


def test_real_audio_files_give_motion_as_long_as_the_audio(pipe, shared_data):
    for path in [
        shared_data / "audio" / "speech" / "198-209-0000.ogg",
        shared_data / "beat2" / "wave16k" / "2_scott_0_103_103_28s.wav",  # mp3 data in a .wav, 44.1 kHz stereo
    ]:
        from motioncraft.audio import audio_duration

        seconds = audio_duration(path)
        motion = pipe.generate(speech=path, seed=0, steps=1)
        assert abs(motion.num_frames - seconds * 30) <= 1, path


def test_audio_shorter_than_the_motion_is_padded_with_a_warning(pipe):
    sr = 16000
    audio = (0.3 * np.sin(2 * np.pi * 200 * np.arange(sr) / sr)).astype(np.float32)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        motion = pipe.generate(speech=(audio, sr), seconds=2.0, seed=0, steps=1)
    assert motion.num_frames == 60
    assert any("padded" in str(w.message) for w in caught)


def test_input_without_its_branch_names_the_missing_branch(model_dir):
    text_only = MotionCraft.load(model_dir, device="cpu")
    sr = 16000
    with pytest.raises(ConfigError, match="no speech branch is loaded"):
        text_only.generate(speech=(np.ones(sr, np.float32) * 0.1, sr), steps=1)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"seconds": -1}, "positive"),
        ({"steps": 0}, "steps"),
        ({"sampler": "euler"}, "unknown sampler"),
        ({"guidance": {"smell": 2.0}}, "unknown guidance"),
        ({"window": 500}, "window"),
        ({"precision": "fp8"}, "unknown precision"),
    ],
)
def test_bad_options_are_config_errors(pipe, kwargs, match):
    with pytest.raises(ConfigError, match=match):
        pipe.generate("a person jumps", **{"seconds": 1.0, "steps": 1, **kwargs})


def test_bad_audio_files_are_input_errors(pipe, tmp_path):
    junk = tmp_path / "notes.wav"
    junk.write_text("this is not audio")
    with pytest.raises(InputFileError, match="notes.wav"):
        pipe.generate(speech=junk, steps=1)
    with pytest.raises(InputFileError):
        pipe.generate(speech=tmp_path / "missing.wav", steps=1)


def test_batched_prompts_keep_their_own_lengths(pipe):
    motions = pipe.generate_batch(["a person jumps", "a person bows"], seconds=[1.0, 1.5], seed=0, steps=STEPS)
    assert [m.num_frames for m in motions] == [30, 45]
    alone = pipe.generate_batch(["a person bows"], seconds=[1.5], seed=0, steps=STEPS)[0]
    assert alone.num_frames == 45


def test_cleanups_post_process_the_sampled_motion(pipe):
    raw = pipe.generate("a person walks", seconds=1.0, seed=1, steps=STEPS)
    clean = pipe.generate("a person walks", seconds=1.0, seed=1, steps=STEPS, cleanup="feet")
    assert torch.equal(clean.data, motioncraft.cleanup_feet(raw).data)
    assert clean.meta["cleanup"] == "feet" and "cleanup" not in raw.meta
    [batched] = pipe.generate_batch(["a person walks"], seconds=1.0, seed=1, steps=STEPS, cleanup="feet")
    assert batched.meta["cleanup"] == "feet"
    floored = pipe.generate("a person walks", seconds=1.0, seed=1, steps=STEPS, cleanup=["floor", "feet"])
    assert floored.meta["cleanup"] == "floor,feet"
    assert torch.equal(floored.data, motioncraft.cleanup_feet(cleanup_floor(raw)).data)
    with pytest.raises(ConfigError, match="unknown cleanup 'hands'; choose from smooth, floor, feet"):
        pipe.generate("a person walks", seconds=1.0, steps=STEPS, cleanup="hands")
