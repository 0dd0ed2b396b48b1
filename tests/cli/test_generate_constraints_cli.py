"""``motioncraft generate`` with constraint flags: honoured, recorded in motion.json, and bad ones refused."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from motioncraft.cli.generate import main
from motioncraft.errors import ConfigError, InputFileError
from motioncraft.motion.layout import FRAME_DIM, SLICES
from motioncraft.motion.motion import Motion

REPO_ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory) -> Path:
    from motioncraft.checkpoints import save_model
    from motioncraft.models.config import BackboneConfig
    from motioncraft.models.text_to_motion import TextToMotionModel
    from motioncraft.motion.representation import MotionRepresentation

    torch.manual_seed(0)
    config = BackboneConfig.named(
        "tiny", num_layers=1, part_dim=16, ff_dim=32, num_heads=2, moe_placement="none", max_frames=32
    )
    text = {"backend": {"name": "minilm"}, "width": 32, "num_layers": 1, "num_heads": 2, "dropout": 0.0, "ff_dim": 64}
    model = TextToMotionModel(config, text, MotionRepresentation(canonical=True, root="velocity"))
    return save_model(model, tmp_path_factory.mktemp("m") / "model")


@pytest.fixture(scope="module")
def clip(tmp_path_factory) -> Path:
    g = torch.Generator().manual_seed(0)
    data = 0.2 * torch.randn(40, FRAME_DIM, generator=g)
    data[:, SLICES["trans"].start] = torch.linspace(0.0, 1.0, 40)
    data[:, SLICES["betas"]] = 0.0
    return Motion(data).save(tmp_path_factory.mktemp("clip") / "take.npz", "mc")


def _base(model: Path, out: Path) -> list[str]:
    return ["--model", str(model), "--text", "a person walks", "--steps", "2", "--no-progress", "--out", str(out)]


def test_keyframes_edit_path_and_joint_reach_the_motion_and_the_sidecar(tiny_model, clip, tmp_path):
    path = tmp_path / "path.csv"
    path.write_text("seconds,x,z\n0,0,0\n0.5,0.3,0.1\n1.0,0.6,0.4\n")
    out = tmp_path / "out"
    argv = [
        *_base(tiny_model, out),
        "--edit",
        str(clip),
        "--keep",
        "lower_body",
        "--keyframes",
        f"{clip}@5",
        "--joint",
        "right_wrist@1.2=0.3,1.0,0.5",
        "--seconds",
        "1.3",
        "--format",
        "npz",
        "--npz-convention",
        "mc",
    ]
    assert main(argv) == 0
    record = json.loads((out / "motion.json").read_text())
    kinds = [c["type"] for c in record["constraints"]]
    assert kinds == ["keyframes", "keep_parts", "joint_target"]
    motion = Motion.load(out / "motion.npz")
    source = Motion.load(clip)
    assert float((motion.data[5] - source.data[5]).abs().max()) < 1e-5

    out2 = tmp_path / "out2"
    assert main([*_base(tiny_model, out2), "--path", str(path), "--seconds", "1.2", "--npz-convention", "mc"]) == 0
    moved = Motion.load(out2 / "motion.npz").data[[0, 15, 30]][:, [SLICES["trans"].start, SLICES["trans"].start + 2]]
    assert torch.allclose(moved, torch.tensor([[0.0, 0.0], [0.3, 0.1], [0.6, 0.4]]), atol=1e-4)


def test_inbetween_and_a_timeline_file_carrying_constraints(tiny_model, clip, tmp_path):
    timeline = tmp_path / "plan.yaml"
    timeline.write_text(
        "timeline:\n  - {at: 0, text: a person walks}\n  - {at: 1, text: a person waves}\n"
        "constraints:\n  - {type: keyframes, motion: other.npz, frames: [50]}\n"
    )
    other = Motion.load(clip)
    # saved next to the timeline file: its constraint names it relative to that file
    Motion(torch.cat([other.data, other.data]) + 0.1).save(tmp_path / "other.npz", "mc")
    out = tmp_path / "out"
    argv = [
        "--model",
        str(tiny_model),
        "--timeline",
        str(timeline),
        "--seconds",
        "2.9",
        "--steps",
        "2",
        "--no-progress",
        "--inbetween",
        str(clip),
        str(clip),
        "--out",
        str(out),
        "--npz-convention",
        "mc",
    ]
    with pytest.raises(ConfigError, match="contradictory constraints on frame 50"):
        main(argv)  # in 87 frames the end clip (frames 47..86) and the keyframe both set frame 50, differently
    assert not out.exists()
    argv[argv.index("--seconds") + 1] = "3.5"  # the keyframe now lies between the clips
    assert main(argv) == 0
    record = json.loads((out / "motion.json").read_text())
    assert [c["type"] for c in record["constraints"]] == ["inbetween", "keyframes"]
    assert [s["text"] for s in record["timeline"]] == ["a person walks", "a person waves"]


def _bad(tmp_path: Path, clip: Path, case: str) -> tuple[list[str], type, str]:
    csv = tmp_path / "p.csv"
    if case == "keyframe beyond the end":
        return ["--keyframes", f"{clip}@35", "--seconds", "1"], ConfigError, "beyond the end of the motion"
    if case == "keyframe beyond the file":
        return ["--keyframes", f"{clip}@99"], ConfigError, "beyond the end of"
    if case == "unknown part":
        return ["--edit", str(clip), "--keep", "tentacles"], ConfigError, "unknown body part 'tentacles'"
    if case == "unknown joint":
        return ["--joint", "tail_tip@0.5=0,1,0"], ConfigError, "unknown joint 'tail_tip'"
    if case == "path with NaN":
        csv.write_text("0,0,0\n0.5,nan,1\n")
        return ["--path", str(csv)], InputFileError, "non-finite"
    if case == "path with wrong columns":
        csv.write_text("0,0\n0.5,1\n")
        return ["--path", str(csv)], InputFileError, "expected 3 columns"
    if case == "not a constraint file":
        bad = tmp_path / "c.yaml"
        bad.write_text("just: a mapping\n")
        return ["--constraints", str(bad)], InputFileError, "not a constraint file"
    if case == "keyframe remap half given":
        return ["--keyframes", f"{clip}@0:10,5"], ConfigError, "give every frame as SRC:DST or none"
    if case == "keyframe remapped beyond the end":
        return ["--keyframes", f"{clip}@0:45", "--seconds", "1"], ConfigError, "beyond the end of the motion"
    if case == "contradictory":
        return ["--keyframes", f"{clip}@3", "--path", str(_path(csv))], ConfigError, "contradictory constraints"
    raise AssertionError(case)


def _path(csv: Path) -> Path:
    csv.write_text("0.1,9,9\n")  # frame 3, far from the keyframe's root
    return csv


CASES = [
    "keyframe beyond the end",
    "keyframe beyond the file",
    "unknown part",
    "unknown joint",
    "path with NaN",
    "path with wrong columns",
    "not a constraint file",
    "keyframe remap half given",
    "keyframe remapped beyond the end",
    "contradictory",
]


@pytest.mark.parametrize("case", CASES)
def test_bad_constraint_inputs_are_refused_and_nothing_is_written(tiny_model, clip, tmp_path, case):
    extra, error, match = _bad(tmp_path, clip, case)
    out = tmp_path / "out"
    with pytest.raises(error, match=match):
        main([*_base(tiny_model, out), *extra])
    assert not out.exists() and not list(tmp_path.glob(".out.*"))


def test_a_bad_constraint_is_one_line_and_exit_2(tiny_model, clip, tmp_path):
    out = tmp_path / "out"
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": os.pathsep.join(sys.path)}
    env.pop("MOTIONCRAFT_DEBUG", None)
    done = subprocess.run(
        [sys.executable, "-m", "motioncraft.cli.main", "generate", *_base(tiny_model, out), "--joint", "nose@1=0,0,0"],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=300,
    )
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert done.returncode == 2, done.stderr
    assert len(lines) == 1 and "unknown joint 'nose'" in lines[0]
    assert not out.exists()


def test_help_names_every_constraint_flag():
    from motioncraft.cli.generate import build_parser

    text = build_parser().format_help()
    for flag in ("--keyframes", "--inbetween", "--edit", "--keep", "--path", "--joint", "--constraints"):
        assert flag in text


def test_a_keyframe_can_be_placed_at_another_frame(tiny_model, clip, tmp_path):
    out = tmp_path / "out"
    main([*_base(tiny_model, out), "--keyframes", f"{clip}@0:20,5:29", "--seconds", "1", "--format", "npz"])
    motion = Motion.load(next(out.glob("*.npz")))
    source = Motion.load(clip)
    from motioncraft.skeleton.fk import joint_positions

    err = (joint_positions(motion.data[[20, 29]]) - joint_positions(source.data[[0, 5]])).norm(dim=-1)
    assert float(err.max()) < 1e-3
    record = json.loads((out / "motion.json").read_text())
    assert record["constraints"][0]["frames"] == [20, 29]
