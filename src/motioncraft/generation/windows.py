"""Planning windows for motions longer than the model's window (outpainting, docs/design.md §6).

Each window after the first starts at least ``overlap`` frames before the end of what has been
generated and is sampled with those frames fixed (inpainting in the model's normalised space), so the
motion continues smoothly. A window adds at most ``window - overlap`` new frames; where fewer are left
(the end of the motion or of a prompt) it reaches further back, so that every window after the first
is ``window`` frames long whenever that much motion exists: the model always sees a window of the
length it was trained on, with more known frames, never a short tail of mostly known frames. Windows
never straddle a prompt change: a new prompt starts a new window whose known frames are taken from the
previous prompt's motion, which gives the transition.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Window:
    """Frames ``[start, end)`` of the output; the first ``known`` of them come from earlier windows."""

    start: int
    end: int
    known: int
    segment: int

    @property
    def length(self) -> int:
        return self.end - self.start


def plan_windows(segments: list[tuple[int, int]], window: int, overlap: int) -> list[Window]:
    """Windows covering consecutive frame ranges ``segments`` (one per prompt) with ``overlap`` fixed frames."""
    if window < 2:
        raise ValueError(f"window must be at least 2 frames, got {window}")
    if not 0 <= overlap < window:
        raise ValueError(f"overlap must be in [0, window), got {overlap} for window {window}")
    out: list[Window] = []
    done = 0
    for index, (seg_start, seg_end) in enumerate(segments):
        if seg_start != done or seg_end <= seg_start:
            raise ValueError(f"segments must be consecutive and non-empty, got {segments}")
        while done < seg_end:
            end = min(done - min(overlap, done) + window, seg_end)  # always > done: every window adds frames
            start = max(0, end - window) if done else 0  # full length, reaching back for more known frames
            out.append(Window(start, end, done - start, index))
            done = end
    return out
