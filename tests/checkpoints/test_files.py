"""Saved config + weights folders: the shared reader/writer and the exact messages of each folder format."""

from __future__ import annotations

import json

import pytest
import torch
from safetensors import safe_open
from torch import nn

from motioncraft.checkpoints.branch import BRANCH_FOLDER
from motioncraft.checkpoints.bundle import MODEL_FOLDER
from motioncraft.checkpoints.files import FolderFormat, read_json_config, read_weights, write_folder
from motioncraft.errors import InputFileError
from motioncraft.evaluation.evaluator import EVALUATOR_FOLDER

#: format -> (folder noun, part prefix, config kind) as the messages have always read
WORDS = {
    MODEL_FOLDER: ("model", "model", "text-to-motion model"),
    BRANCH_FOLDER: ("control branch", "branch", "control branch"),
    EVALUATOR_FOLDER: ("evaluator", "evaluator", "evaluator"),
}
FORMATS = pytest.mark.parametrize("fmt", list(WORDS), ids=lambda f: f.format)


def write_config(folder, fmt: FolderFormat, **fields) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    config = {"format": fmt.format, "format_version": fmt.version, **fields}
    (folder / fmt.config_file).write_text(json.dumps(config), encoding="utf-8")


@FORMATS
def test_reads_the_folder_or_its_config_file(tmp_path, fmt: FolderFormat) -> None:
    write_config(tmp_path / "x", fmt, extra=[1, 2])
    for path in (tmp_path / "x", tmp_path / "x" / fmt.config_file, str(tmp_path / "x")):
        folder, config = read_json_config(path, fmt)
        assert folder == tmp_path / "x" and config["extra"] == [1, 2]


@FORMATS
def test_every_bad_config_is_one_input_file_error_naming_the_file(tmp_path, fmt: FolderFormat) -> None:
    noun, short, kind = WORDS[fmt]
    folder, config_path = tmp_path / "x", tmp_path / "x" / fmt.config_file
    cases = [
        (lambda: None, f"{noun} not found", folder),
        (lambda: folder.mkdir(), f"not a MotionCraft {noun} folder (no {fmt.config_file})", folder),
        (lambda: config_path.write_text("{", encoding="utf-8"), f"{short} config is not valid JSON (", config_path),
        (lambda: config_path.write_bytes(b"\xff\xfe{}"), f"{short} config is not valid JSON (", config_path),
        (lambda: config_path.write_text("[]", encoding="utf-8"), f"not a MotionCraft {kind} config", config_path),
        (lambda: write_config(folder, fmt, format="x"), f"not a MotionCraft {kind} config (format != ", config_path),
        (
            lambda: write_config(folder, fmt, format_version=99),
            f"{short} format version 99 is not supported (expected {fmt.version})",
            config_path,
        ),
    ]
    for make, message, where in cases:
        make()
        with pytest.raises(InputFileError) as info:
            read_json_config(folder, fmt)
        assert info.value.reason.startswith(message) and info.value.path == where, info.value


@FORMATS
def test_written_folders_read_back_with_their_metadata(tmp_path, fmt: FolderFormat) -> None:
    torch.manual_seed(0)
    module = nn.Linear(3, 2)
    text = json.dumps({"format": fmt.format, "format_version": fmt.version}) + "\n"
    out = write_folder(tmp_path / "deep" / "x", fmt, module, text, {"tag": "t"})
    assert out == tmp_path / "deep" / "x" and sorted(p.name for p in out.iterdir()) == sorted(
        [fmt.config_file, fmt.weights_file]
    )
    assert read_json_config(out, fmt)[1] == {"format": fmt.format, "format_version": fmt.version}
    state = read_weights(out, fmt)
    assert state.keys() == module.state_dict().keys()
    assert all(torch.equal(state[k], v) for k, v in module.state_dict().items())
    with safe_open(str(out / fmt.weights_file), "pt") as f:
        assert f.metadata() == {"format": fmt.format, "tag": "t"}


@FORMATS
def test_missing_or_broken_weights_are_input_file_errors(tmp_path, fmt: FolderFormat) -> None:
    _, short, _ = WORDS[fmt]
    tmp_path.joinpath("x").mkdir()
    with pytest.raises(InputFileError, match=rf"{short} weights missing \({fmt.weights_file}\)") as info:
        read_weights(tmp_path / "x", fmt)
    assert info.value.path == tmp_path / "x"
    (tmp_path / "x" / fmt.weights_file).write_bytes(b"not safetensors")
    with pytest.raises(InputFileError, match="cannot read weights") as info:
        read_weights(tmp_path / "x", fmt)
    assert info.value.path == tmp_path / "x" / fmt.weights_file
