"""Planning windows for motions longer than the model's window (outpainting, DESIGN.md §6).

Each window after the first starts ``overlap`` frames before the end of what has been generated and
is sampled with those frames fixed (inpainting in the model's normalised space), so the motion
continues smoothly. Windows never straddle a prompt change: a new prompt starts a new window whose
overlap is taken from the previous prompt's motion, which gives the transition.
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
            known = min(overlap, done)
            start = done - known
            end = min(start + window, seg_end)  # always > done, so every window adds new frames
            out.append(Window(start, end, known, index))
            done = end
    return out
