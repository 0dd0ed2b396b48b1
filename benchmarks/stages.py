"""Resumable benchmark stages: each is one ``motioncraft`` command, skipped when its output already exists."""

from __future__ import annotations

import shlex
import subprocess
import sys
import time
from pathlib import Path


class Stages:
    """Runs ``motioncraft COMMAND`` stages with their output logged to ``work/logs/NAME.log``.

    A stage whose output exists is skipped (a stopped benchmark resumes); ``dry_run`` prints the commands only.
    A failing stage exits with its log's path. ``timings`` holds ``(name, seconds)`` of the stages that ran.
    """

    def __init__(self, work: Path, *, dry_run: bool = False) -> None:
        self.work, self.dry_run = work, dry_run
        self.exe = [sys.executable, "-m", "motioncraft.cli.main"]
        self.timings: list[tuple[str, float]] = []

    def __call__(self, name: str, output: Path, command: list[str]) -> None:
        if output.exists():
            print(f"[skip] {name}: {output} exists")
            return
        print(f"[run ] {name}: motioncraft {shlex.join(command)}", flush=True)
        if self.dry_run:
            return
        start = time.perf_counter()
        log = self.work / "logs" / f"{name}.log"
        log.parent.mkdir(parents=True, exist_ok=True)
        with log.open("w") as handle:
            done = subprocess.run([*self.exe, *command], stdout=handle, stderr=subprocess.STDOUT)
        if done.returncode:
            sys.exit(f"{name} failed (exit {done.returncode}); see {log}")
        self.timings.append((name, time.perf_counter() - start))
        print(f"       {self.timings[-1][1]:.0f} s", flush=True)
