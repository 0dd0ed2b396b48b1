"""The README's picture of the quick start: a contact sheet of its text, speech and music results.

    python scripts/contact_sheet.py outputs/quickstart/results [--out docs/quickstart-contact-sheet.png]

Reads ``RESULTS/{text,speech,music}/motion.npz`` (and ``motion.json`` for the prompt and the audio file),
renders ``--frames`` frames of each over time with the skeleton renderer plus the root's path from above
(:func:`motioncraft.render.contact_sheet.render_contact_sheet`) and writes one PNG, by default into the
repository's ``docs/`` folder where README.md shows it. ``make contact-sheet`` runs it on ``make demo``'s results.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

DEFAULT_OUT = Path(__file__).resolve().parents[1] / "docs" / "quickstart-contact-sheet.png"
ROWS = ("text", "speech", "music")


def title(name: str, folder: Path, seconds: float) -> str:
    """``text: "a person walks forward ..." (6.0 s)`` from the result's ``motion.json`` (the row name without it)."""
    try:
        record = json.loads((folder / "motion.json").read_text())
    except (OSError, ValueError):
        return f"{name} ({seconds:.1f} s)"
    steps = [step for step in record.get("timeline") or [] if step.get("text")]
    timed = len(steps) > 1  # a prompt timeline: say when each caption starts
    prompts = [f'"{step["text"]}"' + (f" from {step.get('at', 0):g} s" if timed else "") for step in steps]
    parts = [", then ".join(prompts)] if prompts else []
    for modality, given in (record.get("inputs") or {}).items():
        source = given.get("path") or given.get("file") if isinstance(given, dict) else None
        if source:
            parts.append(f"{modality} {Path(source).name}")
    return f"{name}: {' + '.join(parts) or 'no inputs'} ({seconds:.1f} s)"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path, help="the quick start's results folder (…/results)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"PNG to write (default {DEFAULT_OUT})")
    parser.add_argument("--frames", type=int, default=6, help="frames per row (default 6)")
    args = parser.parse_args(argv)

    from motioncraft.cli.errors import run_guarded
    from motioncraft.errors import InputFileError
    from motioncraft.motion.motion import Motion
    from motioncraft.render.contact_sheet import render_contact_sheet

    def run(_: list[str]) -> int:
        rows = []
        for name in ROWS:
            folder = args.results / name
            if (folder / "motion.npz").is_file():
                motion = Motion.load(folder / "motion.npz")
                rows.append((title(name, folder, motion.seconds), motion))
        if not rows:
            found = ", ".join(f"{name}/motion.npz" for name in ROWS)
            raise InputFileError(f"none of {found} is in the results folder", path=args.results)
        path = render_contact_sheet(rows, args.out, frames=args.frames, overwrite=True)
        print(f"wrote {path} ({path.stat().st_size / 1000:.0f} kB, {len(rows)} rows)")
        return 0

    return run_guarded(run, [])


if __name__ == "__main__":
    sys.exit(main())
