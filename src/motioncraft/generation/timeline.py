"""Prompt timelines: several captions, each from a start time on, generated as one continuous motion.

``--text "a person walks forward" --text "then sits down" --at 0,4`` or a timeline file, either
YAML/JSON (``[{at: 0, text: ...}, ...]``, or ``{timeline: [...], constraints: [...]}`` with the constraints
``motioncraft generate`` reads, README "Edit and constrain") or plain text with one ``SECONDS<TAB or space>caption`` per line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from motioncraft.errors import ConfigError, InputFileError
from motioncraft.io.text import parse_json_or_yaml, read_text_file


@dataclass(frozen=True)
class Segment:
    """Caption ``text`` (None = no text) from ``start`` to ``end`` seconds."""

    text: str | None
    start: float
    end: float

    def frames(self, fps: float) -> tuple[int, int]:
        return round(self.start * fps), round(self.end * fps)


def build_timeline(texts: list[str | None], starts: list[float] | None, seconds: float) -> list[Segment]:
    """Segments covering ``[0, seconds)``; prompt ``i`` runs from ``starts[i]`` to the next start."""
    if not texts:
        texts = [None]
    if starts is None:  # no times given: split the duration evenly
        starts = [seconds * i / len(texts) for i in range(len(texts))]
    if len(starts) != len(texts):
        raise ConfigError(f"--at gives {len(starts)} start time(s) for {len(texts)} prompt(s)")
    if (
        any(not math.isfinite(s) for s in starts)
        or starts[0] != 0
        or any(b <= a for a, b in zip(starts, starts[1:], strict=False))
    ):
        raise ConfigError(f"prompt start times must begin at 0 and increase strictly, got {starts}")
    if starts[-1] >= seconds:
        raise ConfigError(f"the last prompt starts at {starts[-1]} s, at or after the end of the motion ({seconds} s)")
    for i, text in enumerate(texts):
        if text is not None and not text.strip():
            raise ConfigError(f"prompt {i + 1} is empty")
    ends = [*starts[1:], seconds]
    return [Segment(t, s, e) for t, s, e in zip(texts, starts, ends, strict=True)]


def frame_spans(segments: list[Segment], num_frames: int, fps: float) -> list[tuple[int, int]]:
    """Frames ``[start, end)`` of each segment in a motion of ``num_frames`` frames, one span per segment.

    Segment ``i`` starts at frame ``round(start_i * fps)``. A prompt that would get no frame — its start
    within half a frame of the next prompt's or of the motion's end — is a :class:`ConfigError` naming it:
    dropping it would silently lose what was asked for, and merging captions would give the model a
    caption nobody wrote.
    """
    bounds = [min(max(round(s.start * fps), 0), num_frames) for s in segments] + [num_frames]
    spans = list(zip(bounds[:-1], bounds[1:], strict=True))
    for i, (segment, (first, end)) in enumerate(zip(segments, spans, strict=True)):
        if end > first:
            continue
        after = (
            f"prompt {i + 2} at {segments[i + 1].start:g} s"
            if i + 1 < len(segments)
            else f"the motion ends at {num_frames / fps:g} s"
        )
        raise ConfigError(
            f"prompt {i + 1} ({segment.text!r}) would get no frames: it starts at {segment.start:g} s and {after}, "
            f"less than half a frame (1/{fps:g} s) later; start prompts at least one frame apart and before the end"
        )
    return spans


def parse_at(value: str) -> list[float]:
    """``"0,4,7.5"`` → ``[0.0, 4.0, 7.5]``."""
    try:
        return [float(v) for v in value.split(",") if v.strip()]
    except ValueError:
        raise ConfigError(f"--at must be comma-separated seconds like 0,4,7.5, got {value!r}") from None


def read_timeline(path: str | Path) -> tuple[list[str], list[float]]:
    """Prompts and their start times from a timeline file (YAML/JSON list or ``SECONDS caption`` lines)."""
    path = Path(path)
    text = read_text_file(path, "timeline file")
    if path.suffix.lower() in {".json", ".yaml", ".yml"}:
        data = parse_json_or_yaml(text, path, "invalid timeline")
        if isinstance(data, dict) and "timeline" in data:  # {timeline: [...], constraints: [...]}
            data = data["timeline"]
        if not isinstance(data, list) or not all(isinstance(d, dict) and {"at", "text"} <= set(d) for d in data):
            raise InputFileError("a timeline must be a list of {at: SECONDS, text: CAPTION} entries", path=path)
        try:
            return [str(d["text"]) for d in data], [float(d["at"]) for d in data]
        except (TypeError, ValueError):
            raise InputFileError("every 'at' must be a number of seconds", path=path) from None
    texts, starts = [], []
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        head, _, caption = line.partition(" ") if "\t" not in line else line.partition("\t")
        try:
            starts.append(float(head))
        except ValueError:
            raise InputFileError(f"line {number}: expected 'SECONDS caption', got {line[:60]!r}", path=path) from None
        texts.append(caption.strip())
    if not texts:
        raise InputFileError("timeline file has no prompts", path=path)
    return texts, starts
