"""Word transcripts from Praat TextGrid files (BEAT2's ``textgrid/*.TextGrid``, tiers ``words`` and ``phones``).

Parsing is done by the MIT-licensed ``textgrid`` library (Kyle Gorman et al.): it reads Praat's long and
short text formats in UTF-8 (with or without BOM) and UTF-16, which covers what Praat and the BEAT2/EMAGE
tools write. (``praat-textgrids`` also reads binary TextGrids but is GPL-3.0, which does not fit an
Apache-2.0 library.)
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from motioncraft.errors import InputFileError

WORDS_TIER = "words"


@dataclass(frozen=True)
class Word:
    """One labelled interval of a tier: ``text`` spoken from ``start`` to ``end`` seconds."""

    text: str
    start: float
    end: float


def read_words(path: str | Path, tier: str = WORDS_TIER) -> list[Word]:
    """The non-empty intervals of ``tier`` in time order; any problem raises :class:`InputFileError`."""
    import textgrid

    path = Path(path)
    if not path.is_file():
        raise InputFileError("TextGrid file does not exist", path=path)
    try:
        grid = textgrid.TextGrid.fromFile(str(path))
    except OSError as exc:
        raise InputFileError(f"cannot be read ({exc.strerror or exc})", path=path) from None
    except Exception as exc:  # the library raises ValueError/IndexError/UnicodeError/its own errors on bad input
        reason = str(exc).splitlines()[0][:160] if str(exc) else "malformed"
        raise InputFileError(f"is not a readable Praat TextGrid ({type(exc).__name__}: {reason})", path=path) from None
    names = [t.name for t in grid]
    if tier not in names:
        found = ", ".join(repr(t) for t in names) or "none"
        raise InputFileError(f"has no {tier!r} tier (tiers: {found})", path=path)
    found_tier = grid.getFirst(tier)
    if not isinstance(found_tier, textgrid.IntervalTier):
        raise InputFileError(f"tier {tier!r} is a point tier, expected an interval tier of words", path=path)
    words = [Word(str(iv.mark or "").strip(), float(iv.minTime), float(iv.maxTime)) for iv in found_tier]
    return sorted((w for w in words if w.text), key=lambda w: w.start)


def transcript(words: list[Word]) -> str:
    """The words joined by single spaces."""
    return " ".join(" ".join(w.text.split()) for w in words)
