"""``motioncraft data build|info|list`` (called through ``main`` and as ``python -m motioncraft.cli.data``)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from motioncraft.cli import data as cli
from motioncraft.data import builders
from motioncraft.data.store import MotionStore
from motioncraft.errors import ConfigError, InputFileError

REPO = Path(__file__).resolve().parents[2]


def test_info_text_and_json(tiny_dataset, capsys):
    ds = tiny_dataset(n=6)
    assert cli.main(["info", str(ds)]) == 0
    out = capsys.readouterr().out
    assert "tiny" in out and "train" in out and "speech" in out and "CC0-1.0" in out
    assert "a person does action" in out
    assert cli.main(["info", str(ds), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["counts"]["total"]["sequences"] == 6
    assert summary["present_parts"]["face"] == 0.5


def test_info_on_incomplete_dataset(tiny_dataset):
    ds = tiny_dataset()
    (ds / "manifest.json").unlink()
    with pytest.raises(InputFileError, match="incomplete dataset"):
        cli.main(["info", str(ds)])


def test_build_mix_missing_src_is_one_line_exit_2(tmp_path):
    with pytest.raises(ConfigError, match="--src is required"):
        cli.main(["build", "mix", "--out", str(tmp_path / "m")])
    proc = subprocess.run(
        [sys.executable, "-m", "motioncraft.cli.data", "build", "mix", "--out", str(tmp_path / "m")],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=120,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--src is required" in lines[0] and "Traceback" not in proc.stderr
    assert not (tmp_path / "m").exists()


def test_build_usage_errors_raise_config_errors(tmp_path):
    with pytest.raises(ConfigError, match="--out"):
        cli.main(["build", "mix"])
    with pytest.raises(ConfigError, match="unknown dataset 'nope'"):
        cli.main(["build", "nope", "--out", str(tmp_path / "x")])
    with pytest.raises(InputFileError, match="does not exist"):
        cli.main(["build", "mix", "--src", str(tmp_path / "missing"), "--out", str(tmp_path / "x")])


def test_build_mix_through_the_cli(tmp_path, seq_factory, write_dataset_dir, capsys):
    a = write_dataset_dir(tmp_path / "a", seq_factory(3, seed=1), name="alpha")
    b = write_dataset_dir(tmp_path / "b", seq_factory(2, seed=2), name="beta")
    out = tmp_path / "mix"
    assert cli.main(["build", "mix", "--src", str(a), "--src", str(b), "--out", str(out), "--no-progress"]) == 0
    assert "5 sequences" in capsys.readouterr().out
    assert len(MotionStore.open(out)) == 5
    with pytest.raises(ConfigError, match="takes no --seed"):
        cli.main(["build", "mix", "--src", str(a), "--out", str(out), "--seed", "3", "--overwrite"])


def test_builder_options_come_from_its_signature(tmp_path, monkeypatch, seq_factory, write_dataset_dir):
    calls = []

    def fake(
        out_dir: Path,
        *,
        num_sequences: int = 4,
        speed: float = 1.0,
        fancy: bool = False,
        label: str = "x",
        seed: int = 0,
        overwrite: bool = False,
        progress: bool = True,
    ) -> Path:
        calls.append(
            dict(
                out_dir=out_dir,
                num_sequences=num_sequences,
                speed=speed,
                fancy=fancy,
                label=label,
                seed=seed,
                overwrite=overwrite,
                progress=progress,
            )
        )
        return write_dataset_dir(Path(out_dir), seq_factory(2), overwrite=overwrite)

    monkeypatch.setattr(builders, "load_builder", lambda name: fake)
    argv = [
        "build",
        "fake",
        "--out",
        str(tmp_path / "f"),
        "--num-sequences",
        "7",
        "--speed",
        "0.5",
        "--fancy",
        "--seed",
        "11",
        "--no-progress",
    ]
    assert cli.main(argv) == 0
    assert calls[-1] == dict(
        out_dir=tmp_path / "f",
        num_sequences=7,
        speed=0.5,
        fancy=True,
        label="x",
        seed=11,
        overwrite=False,
        progress=False,
    )
    with pytest.raises(ConfigError, match="takes no --src"):
        cli.main(["build", "fake", "--src", str(tmp_path), "--out", str(tmp_path / "g")])
    with pytest.raises(ConfigError, match="invalid int"):
        cli.main(["build", "fake", "--out", str(tmp_path / "g"), "--num-sequences", "many"])


def test_unavailable_builder_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setattr(builders, "BUILDERS", {"ghost": "motioncraft.data.converters.ghost_dataset:build"})
    with pytest.raises(ConfigError, match="'ghost' dataset builder is not available"):
        cli.main(["build", "ghost", "--src", str(tmp_path), "--out", str(tmp_path / "x")])


def test_list(capsys):
    assert cli.main(["list"]) == 0
    out = capsys.readouterr().out
    assert "mix" in out and "humanml3d" in out
