"""``motioncraft serve`` / ``push`` command lines: help without heavy imports, bad flags as one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap


def _run(code: str, tmp_path) -> dict:
    done = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, cwd=tmp_path, timeout=300
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_help_and_import_load_no_heavy_module(tmp_path):
    result = _run(
        """
        import contextlib, io, json, sys
        import motioncraft, motioncraft.app
        from motioncraft.cli.main import main
        out = io.StringIO()
        codes = []
        with contextlib.redirect_stdout(out):
            for argv in (["serve", "--help"], ["push", "--help"]):
                codes.append(main(argv))
        heavy = sorted({m.split(".")[0] for m in sys.modules} & {"torch", "gradio", "huggingface_hub", "pygltflib"})
        print(json.dumps({"codes": codes, "help": out.getvalue(), "heavy": heavy}))
        """,
        tmp_path,
    )
    assert result["codes"] == [0, 0] and result["heavy"] == []
    assert "--max-queue" in result["help"] and "--repo ORG/NAME" in result["help"]


def test_bad_serve_arguments_are_one_line(tmp_path):
    for argv, message in (
        (["--model", "m", "--max-queue", "0"], "--max-queue"),
        (["--model", str(tmp_path / "nowhere")], "nowhere"),
    ):
        done = subprocess.run(
            [sys.executable, "-m", "motioncraft.cli.main", "serve", *argv],
            capture_output=True,
            text=True,
            cwd=tmp_path,
            timeout=300,
        )
        assert done.returncode == 2, done.stderr
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("motioncraft: error:") and message in lines[0]
