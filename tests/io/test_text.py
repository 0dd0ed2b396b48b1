"""Reading small text inputs: missing, unreadable and malformed files are one-line errors naming the file."""

from __future__ import annotations

import pytest

from motioncraft.errors import InputFileError
from motioncraft.io.text import parse_json_or_yaml, read_text_file


def test_a_file_reads_as_utf8(tmp_path):
    path = tmp_path / "t.txt"
    path.write_text("0 a person waves ✓\n", encoding="utf-8")
    assert read_text_file(path, "timeline file") == "0 a person waves ✓\n"


def test_a_missing_or_undecodable_file_names_what_it_is(tmp_path):
    with pytest.raises(InputFileError, match="prompts file not found") as info:
        read_text_file(tmp_path / "nope.txt", "prompts file")
    assert "nope.txt" in str(info.value)
    bad = tmp_path / "latin1.txt"
    bad.write_bytes(b"caf\xe9\n")
    with pytest.raises(InputFileError, match="cannot read path file"):
        read_text_file(bad, "path file")


def test_json_and_yaml_by_suffix_and_a_syntax_error_is_one_line(tmp_path):
    assert parse_json_or_yaml('[{"at": 0}]', tmp_path / "a.json", "bad") == [{"at": 0}]
    assert parse_json_or_yaml("- at: 0\n", tmp_path / "a.yaml", "bad") == [{"at": 0}]
    with pytest.raises(InputFileError) as info:
        parse_json_or_yaml("[{", tmp_path / "a.json", "not a constraint file")
    message = str(info.value)
    assert "not a constraint file (" in message and "\n" not in message and "a.json" in message
