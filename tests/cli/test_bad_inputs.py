"""Every subcommand against broken inputs, run as a real process (``python -m motioncraft.cli.main``).

A user error must end with exit code 2 and exactly one stderr line ``motioncraft: error: ...`` naming the
file, with no traceback (unless ``--debug``) and nothing left behind: no output and no ``*.partial*``
temporary next to it. Paths with spaces and non-ASCII names must work.

Huge audio: a sparse WAV header declaring 2 h of 8 kHz PCM16 (115 MB on paper, a few kB on disk).
``generate`` refuses audio over the 2-hour limit from the header alone (nothing is decoded); ``render``
accepts a 2-hour soundtrack and decodes only the motion's length of it, so its memory stays bounded.
"""

from __future__ import annotations

import os
import re
import shutil
import struct
import subprocess
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
import torch
import yaml

from motioncraft.motion import layout
from motioncraft.motion.motion import Motion

REPO_ROOT = Path(__file__).resolve().parents[2]
HOURS_2 = 2 * 60 * 60
#: lines Lightning logs to stderr before a recipe's data is opened; a fit/validate/test error comes after them
LIGHTNING_PRELUDE = re.compile(
    r"^(Seed set to \d+|[GTHI]PU available: |💡 Tip: |LOCAL_RANK: |You are using a CUDA device|Using .* precision)"
)


# ------------------------------------------------------------------------------------------- running
@dataclass(frozen=True)
class Result:
    code: int
    stdout: str
    stderr: str
    max_rss_mb: float

    def error_lines(self, *, prelude: bool = False) -> list[str]:
        lines = [line for line in self.stderr.splitlines() if line.strip()]
        return [line for line in lines if not LIGHTNING_PRELUDE.match(line)] if prelude else lines


def run_cli(*args: str | Path, cwd: Path, timeout: float = 300, env: dict[str, str] | None = None) -> Result:
    """``motioncraft ARGS`` in a fresh interpreter; returns its exit code, output and peak memory."""
    cwd.mkdir(parents=True, exist_ok=True)
    out_path, err_path = cwd / ".stdout.txt", cwd / ".stderr.txt"
    environment = {**os.environ, "OMP_NUM_THREADS": "1", "COLUMNS": "200", **(env or {})}
    environment.pop("MOTIONCRAFT_DEBUG", None)
    with open(out_path, "wb") as out, open(err_path, "wb") as err:
        proc = subprocess.Popen(
            [sys.executable, "-m", "motioncraft.cli.main", *map(str, args)],
            stdout=out,
            stderr=err,
            stdin=subprocess.DEVNULL,
            cwd=cwd,
            env=environment,
        )
        timer = threading.Timer(timeout, proc.kill)
        timer.start()
        try:
            _, status, usage = os.wait4(proc.pid, 0)  # wait4: the peak RSS of this child alone
        finally:
            timer.cancel()
    proc.returncode = os.waitstatus_to_exitcode(status)
    stdout, stderr = out_path.read_text("utf-8", "replace"), err_path.read_text("utf-8", "replace")
    out_path.unlink()
    err_path.unlink()
    return Result(proc.returncode, stdout, stderr, usage.ru_maxrss / 1024)


def assert_user_error(result: Result, *names: str, prelude: bool = False) -> str:
    """Exit code 2 and one line ``motioncraft: error: ...`` that contains every one of ``names``."""
    assert result.code == 2, f"exit code {result.code}\n{result.stderr[-3000:]}"
    assert "Traceback" not in result.stderr, result.stderr[-3000:]
    lines = result.error_lines(prelude=prelude)
    assert len(lines) == 1, f"expected one stderr line, got {len(lines)}:\n" + "\n".join(lines[-20:])
    line = lines[0]
    assert line.startswith("motioncraft: error: ") and len(line) > len("motioncraft: error: ") + 5, line
    for name in names:
        assert name in line, f"{name!r} not named in: {line}"
    return line


def assert_nothing_left(out: Path) -> None:
    assert not out.exists(), f"{out} was written"
    if out.parent.is_dir():
        leftovers = [p.name for p in out.parent.iterdir() if ".partial" in p.name]
        assert not leftovers, f"temporaries left next to {out}: {leftovers}"


# ------------------------------------------------------------------------------------------- inputs
def sparse_wav(path: Path, seconds: float, rate: int = 8000, tone_seconds: float = 1.0) -> Path:
    """A mono PCM16 WAV declaring ``seconds`` of audio: a short tone, then a hole (sparse zeros)."""
    data_bytes = int(seconds * rate) * 2
    header = b"RIFF" + struct.pack("<I", 36 + data_bytes) + b"WAVE"
    header += b"fmt " + struct.pack("<IHHIIHH", 16, 1, 1, rate, rate * 2, 2, 16)
    header += b"data" + struct.pack("<I", data_bytes)
    t = np.arange(int(tone_seconds * rate)) / rate
    with open(path, "wb") as fh:
        fh.write(header)
        fh.write((0.3 * 32767 * np.sin(2 * np.pi * 220 * t)).astype("<i2").tobytes())
        fh.truncate(len(header) + data_bytes)
    return path


def speech_wav(path: Path, seconds: float = 1.0, sr: int = 16000) -> Path:
    t = np.arange(int(seconds * sr)) / sr
    sf.write(path, (0.3 * np.sin(2 * np.pi * 220 * t) * (0.6 + 0.4 * np.sin(2 * np.pi * 5 * t))).astype(np.float32), sr)
    return path


def motion_npz(path: Path, frames: int = 12) -> Path:
    g = torch.Generator().manual_seed(0)
    data = torch.zeros(frames, layout.FRAME_DIM)
    data[:, :66] = 0.3 * torch.randn(frames, 66, generator=g)
    data[:, layout.SLICES["trans"]] = torch.tensor([0.0, 0.9, 0.0])
    return Motion(data, 30.0).save(path)


def amass_npz(path: Path, *, pose_width: int = 165, nan_at: int | None = None, frames: int = 10) -> Path:
    poses = np.zeros((frames, pose_width))
    if nan_at is not None:
        poses[nan_at, 4] = np.nan
    np.savez(path, poses=poses, trans=np.zeros((frames, 3)), betas=np.zeros(16), mocap_frame_rate=np.float64(30))
    return path


def recipe_file(path: Path, **changes: object) -> Path:
    """The shipped ``t2m/tiny-synth`` recipe with top-level sections updated (``data={...}`` merges init_args)."""
    from motioncraft.recipes import find_recipe, read_yaml_mapping

    recipe = read_yaml_mapping(find_recipe("t2m/tiny-synth"))
    for section, value in changes.items():
        if section in ("model", "data"):
            recipe[section]["init_args"].update(value)
        elif section == "trainer":
            recipe["trainer"].update(value)
        else:
            recipe[section] = value
    path.write_text(yaml.safe_dump(recipe, sort_keys=False), encoding="utf-8")
    return path


def tiny_dataset(out: Path, num: int = 8) -> Path:
    from motioncraft.data.store import DatasetWriter

    present = np.ones(layout.FRAME_DIM, dtype=bool)
    present[layout.SLICES["face_expr"].start : layout.SLICES["face_shape"].stop] = False
    with DatasetWriter(out, name="tiny", licence="CC0-1.0") as writer:
        for i in range(num):
            t = np.linspace(0, 2 * np.pi, 48)[:, None]
            motion = (0.3 * np.sin(t * (1 + i % 3) + np.arange(layout.FRAME_DIM)[None] * 0.05)).astype(np.float32)
            motion[:, ~present] = 0
            split = "train" if i < num - 2 else ("val" if i == num - 2 else "test")
            writer.add(f"s{i}", motion=motion, present=present, split=split, captions=[f"a person does move {i % 3}"])
    return out


@pytest.fixture(scope="module")
def inputs(tmp_path_factory, model_dir, branch_dirs) -> dict[str, Path]:
    """Every broken (and a few good) input file, built once for the module."""
    d = tmp_path_factory.mktemp("inputs")
    good = motion_npz(d / "good.npz")
    files = {"dir": d, "good": good, "model": model_dir, "speech_branch": branch_dirs["speech"]}
    files["missing"] = d / "missing.npz"
    files["empty"] = _put(d / "empty.npz", b"")
    files["truncated"] = _put(d / "truncated.npz", good.read_bytes()[: good.stat().st_size // 2])
    files["text"] = _put(d / "notes.npz", "these are my notes, not a motion\n")
    files["smplh"] = amass_npz(d / "smplh.npz", pose_width=156)
    files["nan"] = amass_npz(d / "nan.npz", nan_at=3)
    files["locked"] = motion_npz(d / "locked.npz")
    files["locked"].chmod(0)
    files["wav_text"] = _put(d / "notes.wav", "not audio at all\n")
    whole = speech_wav(d / "whole.wav", seconds=2.0)
    files["wav_short"] = whole
    files["wav_truncated"] = _put(d / "cut.wav", whole.read_bytes()[: whole.stat().st_size // 3])
    files["wav_over_2h"] = sparse_wav(d / "over-two-hours.wav", HOURS_2 + 1)
    files["wav_2h"] = sparse_wav(d / "two-hours.wav", HOURS_2)
    files["prompts_empty"] = _put(d / "prompts.txt", "# only a comment\n\n")
    broken_model = d / "broken model"
    shutil.copytree(model_dir, broken_model)
    weights = broken_model / "model.safetensors"
    weights.write_bytes(weights.read_bytes()[:1000])
    files["broken_model"] = broken_model
    # datasets: a good one, a folder that is none, and one whose motion array is cut short
    files["dataset"] = tiny_dataset(d / "dataset")
    files["not_dataset"] = d / "just a folder"
    files["not_dataset"].mkdir()
    corrupt = d / "corrupt dataset"
    shutil.copytree(files["dataset"], corrupt)
    motion = corrupt / "motion.npy"
    motion.write_bytes(motion.read_bytes()[:200])
    files["corrupt_dataset"] = corrupt
    # a BEAT2 source copy whose motion file is text
    beat2 = d / "beat2"
    for sub in ("smplxflame_30", "wave16k", "textgrid"):
        (beat2 / sub).mkdir(parents=True)
    (beat2 / "train_test_split.csv").write_text("id,type\n2_scott_0_1_1,train\n")
    (beat2 / "smplxflame_30" / "2_scott_0_1_1.npz").write_text("not a motion\n")
    speech_wav(beat2 / "wave16k" / "2_scott_0_1_1.wav")
    (beat2 / "textgrid" / "2_scott_0_1_1.TextGrid").write_text("not a textgrid\n")
    files["beat2"] = beat2
    # recipes
    files["recipe"] = recipe_file(
        d / "recipe.yaml", data={"data_dir": str(d / "no dataset here")}, trainer={"default_root_dir": str(d / "run")}
    )
    files["recipe_empty"] = _put(d / "empty.yaml", "")
    files["sentinel"] = d / "PWNED"
    payload = f"model: !!python/object/apply:builtins.open [{str(files['sentinel'])!r}, 'w']\n"
    files["recipe_evil"] = _put(d / "evil.yaml", payload)
    files["recipe_os"] = recipe_file(d / "os-system.yaml")
    recipe = yaml.safe_load(files["recipe_os"].read_text())
    recipe["trainer"]["callbacks"].append({"class_path": "subprocess.Popen", "init_args": {"args": ["true"]}})
    files["recipe_os"].write_text(yaml.safe_dump(recipe))
    files["recipe_latin1"] = _put(d / "latin1.yaml", "description: caf\xe9\n".encode("latin-1"))
    files["ckpt_garbage"] = _put(d / "garbage.ckpt", "not a checkpoint\n")
    return files


def _put(path: Path, content: str | bytes) -> Path:
    if isinstance(content, str):
        path.write_text(content, encoding="utf-8")
    else:
        path.write_bytes(content)
    return path


def _skip_if_readable(path: Path) -> None:
    try:
        path.read_bytes()
    except PermissionError:
        return
    pytest.skip("running as root (as in CI containers): chmod 000 does not stop reads")


# ------------------------------------------------------------------------------------------- the matrix
#: case -> (argv builder taking (inputs, out folder), text the error line must contain, output that must not appear)
Build = Callable[[dict[str, Path], Path], tuple[list[str | Path], list[str], Path | None]]


def _export(key: str, *names: str) -> Build:
    return lambda f, o: (["export", f[key], "--out", o / "out.bvh"], [f[key].name, *names], o / "out.bvh")


def _render(key: str, *names: str) -> Build:
    return lambda f, o: (["render", f[key], "--out", o / "out.mp4"], [f[key].name, *names], o / "out.mp4")


def _render_audio(key: str, *names: str) -> Build:
    return lambda f, o: (
        ["render", f["good"], "--audio", f[key], "--out", o / "out.mp4", "--size", "96x64"],
        [f[key].name, *names],
        o / "out.mp4",
    )


def _generate(*extra: str | Callable[[dict[str, Path]], Path], name: Callable[[dict[str, Path]], str]) -> Build:
    def build(f: dict[str, Path], o: Path):
        resolved = [e(f) if callable(e) else e for e in extra]
        argv = ["generate", "--steps", "1", "--seconds", "1", "--no-progress", "--out", o / "gen", *resolved]
        if "--model" not in resolved:
            argv += ["--model", f["model"]]
        return argv, [name(f)], o / "gen"

    return build


def _speech(key: str, *names: str) -> Build:
    return _generate("--branch", lambda f: f["speech_branch"], "--speech", lambda f: f[key], name=lambda f: f[key].name)


CASES: dict[str, Build] = {
    # export: every way an input npz can be wrong
    "export-missing": _export("missing", "does not exist"),
    "export-empty": _export("empty"),
    "export-truncated": _export("truncated", "truncated or corrupt"),
    "export-text-as-npz": _export("text", "not an .npz"),
    "export-smplh-156": _export("smplh", "SMPL-H"),
    "export-nan": _export("nan", "non-finite"),
    # render: wrong shape, broken soundtracks
    "render-smplh-156": _render("smplh", "SMPL-H"),
    "render-audio-text": _render_audio("wav_text"),
    "render-audio-truncated": _render_audio("wav_truncated", "truncated"),
    # generate: model, branch, audio and prompt files
    "generate-model-missing": _generate(
        "--model", lambda f: f["dir"] / "no model", "--text", "a person waves", name=lambda f: "no model"
    ),
    "generate-model-truncated-weights": _generate(
        "--model", lambda f: f["broken_model"], "--text", "a person waves", name=lambda f: "model.safetensors"
    ),
    "generate-branch-missing": _generate(
        "--branch", lambda f: f["dir"] / "no branch", "--text", "a wave", name=lambda f: "no branch"
    ),
    "generate-speech-missing": _speech("missing"),
    "generate-speech-text": _speech("wav_text"),
    "generate-speech-truncated": _speech("wav_truncated"),
    "generate-speech-over-2h": _generate(
        "--branch", lambda f: f["speech_branch"], "--speech", lambda f: f["wav_over_2h"], name=lambda f: "too long"
    ),
    "generate-prompts-empty": _generate("--prompts", lambda f: f["prompts_empty"], name=lambda f: "prompts.txt"),
    # data
    "data-info-missing": lambda f, o: (["data", "info", f["dir"] / "no dataset"], ["no dataset"], None),
    "data-info-not-a-dataset": lambda f, o: (["data", "info", f["not_dataset"]], ["just a folder"], None),
    "data-info-corrupt": lambda f, o: (["data", "info", f["corrupt_dataset"]], ["motion.npy"], None),
    "data-build-src-missing": lambda f, o: (
        ["data", "build", "beat2", "--src", f["dir"] / "no beat2", "--out", o / "ds"],
        ["no beat2"],
        o / "ds",
    ),
    "data-build-broken-source": lambda f, o: (
        ["data", "build", "beat2", "--src", f["beat2"], "--out", o / "ds", "--no-progress"],
        ["2_scott_0_1_1.npz"],
        o / "ds",
    ),
    # recipes
    "recipes-show-missing": lambda f, o: (["recipes", "show", f["dir"] / "missing.yaml"], ["missing.yaml"], None),
    "recipes-show-not-utf8": lambda f, o: (["recipes", "show", f["recipe_latin1"]], ["latin1.yaml", "UTF-8"], None),
    "recipes-cp-not-a-recipe": lambda f, o: (
        ["recipes", "cp", f["text"], o / "copy.yaml"],
        ["notes.npz"],
        o / "copy.yaml",
    ),
    # quickstart: a text timeline that cannot be generated fails before the dataset is built
    "quickstart-timeline-past-the-end": lambda f, o: (
        ["quickstart", "--out", o / "qs", "--text", "a person walks", "--text", "a person sits", "--at", "0,7"],
        ["7.0 s", "6.0 s"],
        o / "qs",
    ),
    # plugins
    "plugins-doctor-unknown": lambda f, o: (["plugins", "doctor", "telepathy"], ["telepathy"], None),
}
#: fit/validate/test: all but the last fail before Lightning starts; the last after Lightning's prelude
TRAIN_CASES: dict[str, Build] = {
    "fit-recipe-missing": lambda f, o: (["fit", "--recipe", f["dir"] / "missing.yaml"], ["missing.yaml"], None),
    "validate-recipe-empty": lambda f, o: (["validate", "--recipe", f["recipe_empty"]], ["empty.yaml", "empty"], None),
    "test-recipe-python-tag": lambda f, o: (["test", "--recipe", f["recipe_evil"]], ["evil.yaml"], None),
    "fit-class-outside-allow-list": lambda f, o: (
        ["fit", "--recipe", f["recipe_os"]],
        ["os-system.yaml", "subprocess.Popen", "--allow-any-class"],
        None,
    ),
    "validate-ckpt-garbage": lambda f, o: (
        ["validate", "--recipe", f["recipe"], "--ckpt_path", f["ckpt_garbage"]],
        ["garbage.ckpt"],
        None,
    ),
    "fit-data-missing": lambda f, o: (["fit", "--recipe", f["recipe"]], ["no dataset here"], None),
}
EVAL_CASES: dict[str, Build] = {
    "eval-model-missing": lambda f, o: (
        ["eval", "--model", f["dir"] / "no model", "--data", f["dataset"], "--out", o / "res", "--no-progress"],
        ["no model"],
        o / "res",
    ),
}


def _check(case: str, build: Build, inputs: dict[str, Path], tmp_path: Path, *, prelude: bool = False) -> str:
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    argv, names, out = build(inputs, out_dir)
    line = assert_user_error(run_cli(*argv, cwd=tmp_path / "cwd"), *names, prelude=prelude)
    if out is not None:
        assert_nothing_left(out)
    return line


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_is_one_line_exit_2_and_leaves_nothing(case, inputs, tmp_path):
    _check(case, CASES[case], inputs, tmp_path)


@pytest.mark.parametrize("case", list(TRAIN_CASES))
def test_bad_training_input_is_one_error_line_exit_2(case, inputs, tmp_path):
    _check(case, TRAIN_CASES[case], inputs, tmp_path, prelude=case == "fit-data-missing")
    assert not inputs["sentinel"].exists(), "a YAML tag executed code"


@pytest.mark.parametrize("case", list(EVAL_CASES))
def test_bad_eval_input_is_one_line_exit_2(case, inputs, tmp_path):
    from motioncraft.cli.main import COMMANDS

    if "eval" not in COMMANDS:
        pytest.skip("'motioncraft eval' is not registered in this build")
    _check(case, EVAL_CASES[case], inputs, tmp_path)


def test_unreadable_file_is_one_line_exit_2(inputs, tmp_path):
    _skip_if_readable(inputs["locked"])
    _check("export-unreadable", _export("locked", "cannot be read"), inputs, tmp_path)


def test_debug_prints_the_traceback_then_the_same_line(inputs, tmp_path):
    out = tmp_path / "out.bvh"
    debug = run_cli("--debug", "export", inputs["missing"], "--out", out, cwd=tmp_path)
    assert debug.code == 2
    assert "Traceback (most recent call last)" in debug.stderr and "InputFileError" in debug.stderr
    assert debug.error_lines()[-1] == f"motioncraft: error: {inputs['missing']}: does not exist"  # as without --debug
    assert_nothing_left(out)


# ------------------------------------------------------------------------------------------- what must work
@pytest.fixture
def odd(tmp_path) -> Path:
    """A folder whose name has spaces and non-ASCII letters."""
    folder = tmp_path / "dossier à traiter – ünïcode ☃"
    folder.mkdir()
    return folder


def test_export_and_render_work_with_spaces_and_non_ascii(odd, tmp_path):
    src = motion_npz(odd / "entrée du mouvement.npz")
    audio = speech_wav(odd / "voix française é.wav")
    bvh, video = odd / "sortie bvh" / "mouvement ü.bvh", odd / "vidéo ñ.mp4"
    exported = run_cli("export", src, "--out", bvh, cwd=tmp_path)
    assert exported.code == 0, exported.stderr
    from motioncraft.export import read_bvh

    assert read_bvh(bvh).num_frames == 12
    rendered = run_cli("render", src, "--audio", audio, "--out", video, "--size", "96x64", cwd=tmp_path)
    assert rendered.code == 0, rendered.stderr
    from motioncraft.render import probe_video

    assert probe_video(video).has_audio


def test_render_with_a_two_hour_soundtrack_decodes_only_the_clip(inputs, tmp_path):
    out = tmp_path / "clip.mp4"
    result = run_cli(
        "render", inputs["good"], "--audio", inputs["wav_2h"], "--out", out, "--size", "96x64", cwd=tmp_path
    )
    assert result.code == 0, result.stderr
    # the same render with a 2 s soundtrack, in the same conditions: the process's own baseline (torch, the
    # renderer and the decoders; it varies with the machine and what earlier tests left in caches)
    short = run_cli(
        "render",
        inputs["good"],
        "--audio",
        inputs["wav_short"],
        "--out",
        tmp_path / "short.mp4",
        "--size",
        "96x64",
        cwd=tmp_path,
    )
    assert short.code == 0, short.stderr
    # the whole file at the 44.1 kHz mux rate would be 7200 s x 44100 x 4 B = 1.27 GB on top of that baseline
    extra = result.max_rss_mb - short.max_rss_mb
    assert extra < 400, f"peak RSS {result.max_rss_mb:.0f} MB, {extra:.0f} MB above a 2 s soundtrack's"
    from motioncraft.render import probe_video

    info = probe_video(out)
    assert info.has_audio and info.seconds == pytest.approx(12 / 30, abs=0.05)


def test_generate_works_with_spaces_and_non_ascii(odd, tmp_path, model_dir, branch_dirs):
    model, branch = odd / "modèle entraîné", odd / "branche parole"
    shutil.copytree(model_dir, model)
    shutil.copytree(branch_dirs["speech"], branch)
    speech = speech_wav(odd / "discours ü.wav")
    out = odd / "résultats é"
    result = run_cli(
        "generate",
        "--model",
        model,
        "--branch",
        branch,
        "--speech",
        speech,
        "--text",
        "un geste",
        "--steps",
        "1",
        "--out",
        out,
        "--no-progress",
        cwd=tmp_path,
    )
    assert result.code == 0, result.stderr
    assert sorted(p.name for p in out.iterdir()) == ["motion.json", "motion.npz"]
    assert Motion.load(out / "motion.npz").num_frames == 30


def test_data_and_recipes_work_with_spaces_and_non_ascii(odd, tmp_path):
    dataset = tiny_dataset(odd / "données é")
    info = run_cli("data", "info", dataset, "--json", cwd=tmp_path)
    assert info.code == 0, info.stderr
    assert '"sequences": 6' in info.stdout
    copy = odd / "mes recettes" / "recette ü.yaml"
    copied = run_cli("recipes", "cp", "t2m/tiny-synth", copy, cwd=tmp_path)
    assert copied.code == 0, copied.stderr
    shown = run_cli("recipes", "show", copy, cwd=tmp_path)
    assert shown.code == 0 and shown.stdout == copy.read_text(encoding="utf-8") != ""


def test_fit_works_with_spaces_and_non_ascii(odd, tmp_path):
    dataset = tiny_dataset(odd / "données é")
    root = odd / "exécution ü"
    recipe = recipe_file(
        odd / "recette é.yaml",
        model={
            "backbone": {
                "num_layers": 1,
                "part_dim": 16,
                "ff_dim": 32,
                "num_heads": 2,
                "moe_placement": "none",
                "max_frames": 64,
            },
            "text_width": 32,
            "text_layers": 1,
            "text_heads": 2,
            "text_ff_dim": 64,
            "warmup_steps": 0,
        },
        data={"data_dir": str(dataset), "batch_size": 4},
        trainer={
            "max_steps": 1,
            "default_root_dir": str(root),
            "val_check_interval": 1,
            "enable_progress_bar": False,
            "logger": False,
            "enable_model_summary": False,
        },
    )
    data = yaml.safe_load(recipe.read_text())
    data["trainer"]["callbacks"] = [
        c
        for c in data["trainer"]["callbacks"]
        if "RichProgressBar" not in c["class_path"] and "LearningRateMonitor" not in c["class_path"]
    ]
    recipe.write_text(yaml.safe_dump(data))
    result = run_cli("fit", "--recipe", recipe, cwd=tmp_path)
    assert result.code == 0, result.stderr[-3000:]
    from motioncraft.checkpoints import load_lightning_checkpoint, load_model

    assert load_lightning_checkpoint(root / "checkpoints" / "last.ckpt")["global_step"] == 1
    load_model(root / "model")
