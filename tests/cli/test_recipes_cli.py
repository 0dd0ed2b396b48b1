"""``motioncraft recipes ls|show|cp`` against a core recipe root in tmp_path."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import motioncraft.recipes
from motioncraft.cli.main import main

EXAMPLE = "# Tiny text-to-motion run on the synthetic set\ntrainer:\n  max_steps: 10\nmodel: {size: tiny}\n"


@pytest.fixture
def core(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """One example core recipe, ``t2m/tiny-synth``; the installed plugins' (real) recipes stay listed."""
    root = tmp_path / "core"
    (root / "t2m").mkdir(parents=True)
    (root / "t2m" / "tiny-synth.yaml").write_text(EXAMPLE)
    monkeypatch.setattr(motioncraft.recipes, "core_recipe_root", lambda: root)
    monkeypatch.setenv("COLUMNS", "200")
    monkeypatch.delenv("MOTIONCRAFT_DISABLE_PLUGIN_AUTOLOAD", raising=False)
    return root


def test_ls_table_and_json(core: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["recipes", "ls"]) == 0
    row = next(line for line in capsys.readouterr().out.splitlines() if "t2m/tiny-synth" in line)
    assert "core" in row and "Tiny text-to-motion run on the synthetic set" in row
    assert main(["recipes", "ls", "--json"]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert rows["t2m/tiny-synth"] == {
        "name": "t2m/tiny-synth",
        "path": str(core / "t2m" / "tiny-synth.yaml"),
        "source": "core",
        "description": "Tiny text-to-motion run on the synthetic set",
    }


def test_show_prints_the_file_verbatim(core: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["recipes", "show", "t2m/tiny-synth"]) == 0
    assert capsys.readouterr().out == EXAMPLE


def test_cp_refuses_to_overwrite_and_writes_atomically(core: Path, tmp_path: Path, capsys) -> None:
    dest = tmp_path / "out" / "mine.yaml"
    assert main(["recipes", "cp", "t2m/tiny-synth", str(dest)]) == 0
    assert dest.read_text() == EXAMPLE
    dest.write_text("# edited\n")
    capsys.readouterr()
    assert main(["recipes", "cp", "t2m/tiny-synth", str(dest)]) == 2
    err = capsys.readouterr().err
    assert err.splitlines() == [f"motioncraft: error: {dest}: already exists (pass --overwrite to replace it)"]
    assert dest.read_text() == "# edited\n"
    assert main(["recipes", "cp", "t2m/tiny-synth", str(dest), "--overwrite"]) == 0
    assert dest.read_text() == EXAMPLE
    assert main(["recipes", "cp", "t2m/tiny-synth", str(dest.parent)]) == 0  # into a folder
    assert (dest.parent / "tiny-synth.yaml").read_text() == EXAMPLE
    assert main(["recipes", "cp", "t2m/tiny-synth", f"{tmp_path / 'new'}/"]) == 0  # a folder to create
    assert (tmp_path / "new" / "tiny-synth.yaml").read_text() == EXAMPLE
    assert sorted(p.name for p in dest.parent.iterdir()) == ["mine.yaml", "tiny-synth.yaml"]  # no temporaries


def test_unknown_recipe_is_one_line_with_suggestions(core: Path, tmp_path: Path, capsys) -> None:
    assert main(["recipes", "show", "t2m/tiny"]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1
    assert err.startswith("motioncraft: error: unknown recipe 't2m/tiny'; did you mean 't2m/tiny-synth'")
    assert main(["recipes", "cp", "nope", str(tmp_path / "x.yaml")]) == 2
    assert not (tmp_path / "x.yaml").exists()


def test_usage_errors_exit_2(core: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["recipes"]) == 2
    assert main(["recipes", "show"]) == 2
    assert "usage: motioncraft recipes show" in capsys.readouterr().err
