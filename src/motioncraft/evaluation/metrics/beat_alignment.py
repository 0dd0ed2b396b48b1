"""Beat Alignment Score (AIST++ / Bailando): how close the motion's kinematic beats fall to the music's beats.

Following Bailando's ``calc_dance_beat`` / ``beat_align_score`` (Li et al. 2022; Siyao et al. 2022):

* kinematic speed ``s[t] = mean_j ‖p_j[t+1] − p_j[t]‖`` over the joints (``F − 1`` values), smoothed by a
  Gaussian of ``smoothing`` = 5 frames (``scipy.ndimage.gaussian_filter`` semantics: reflect at the
  edges, truncated at 4 σ);
* kinematic beats are the strict local minima of the smoothed speed (``argrelextrema(s, np.less)``: the
  first and last values never count);
* the signal's beats (the music's, or the beats a modality plugin's beat reader finds in its condition) are
  the frames ``t < F − 1`` of a beat mask, e.g. from beat times (:func:`beats_from_times`);
* the score of a sequence is the mean over its SIGNAL beats of ``exp(−d² / (2 σ²))``, ``d`` the distance in
  frames to the nearest KINEMATIC beat, ``σ = 3`` frames (Bailando's ``/ 2 / 9``); the metric is the mean
  over sequences. A sequence without signal beats is skipped and counted; one without kinematic beats
  scores 0.

Both ``smoothing`` and ``sigma`` are in motion frames of the data (30 fps here). Bailando's AIST++ code
applies these frame values at its own frame rate; pass other values to match another protocol.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor
from torchmetrics import Metric

from motioncraft.motion.layout import FPS

__all__ = [
    "BODY_JOINTS",
    "BeatAlignmentScore",
    "beat_alignment_scores",
    "beats_from_times",
    "gaussian_smooth",
    "kinematic_beats",
]

#: SMPL-X joints whose speed defines kinematic beats: the 22 body joints (pelvis..wrists), the SMPL-X
#: counterpart of Bailando's 24 SMPL joints without the finger tips, jaw and eyes
BODY_JOINTS: tuple[int, ...] = tuple(range(22))
_FAR = 1e9


def beats_from_times(times: Sequence[Sequence[float]], num_frames: int, fps: float = FPS) -> Tensor:
    """``(B, num_frames)`` bool beats from per-sequence beat times in seconds (rounded to the nearest frame)."""
    out = torch.zeros(len(times), num_frames, dtype=torch.bool)
    for b, seq in enumerate(times):  # one short list per sequence, not per frame
        frames = torch.round(torch.as_tensor(list(seq), dtype=torch.float64) * fps).long()
        frames = frames[(frames >= 0) & (frames < num_frames)]
        out[b, frames] = True
    return out


def gaussian_smooth(x: Tensor, lengths: Tensor, sigma: float, truncate: float = 4.0) -> Tensor:
    """Gaussian filter along the last axis of ``(B, L)`` padded rows of valid length ``lengths`` ``(B,)``.

    Matches ``scipy.ndimage.gaussian_filter1d(row[:n], sigma)`` on each row: mode ``reflect``
    (``d c b a | a b c d | d c b a``) about each row's own end, radius ``int(truncate * sigma + 0.5)``.
    Values past a row's length are 0.
    """
    if sigma <= 0:
        return x.clone()
    radius = int(truncate * float(sigma) + 0.5)
    offsets = torch.arange(-radius, radius + 1, device=x.device)
    kernel = torch.exp(-0.5 * (offsets.to(x.dtype) / sigma) ** 2)
    kernel = kernel / kernel.sum()
    n = lengths.clamp_min(1).to(x.device)[:, None, None]
    index = torch.arange(x.shape[-1], device=x.device)[None, :, None] + offsets[None, None, :]
    period = index.remainder(2 * n)
    index = torch.where(period < n, period, 2 * n - 1 - period).expand(x.shape[0], -1, -1)
    windows = torch.gather(x[:, None, :].expand(-1, x.shape[-1], -1), 2, index)
    out = (windows * kernel).sum(-1)
    valid = torch.arange(x.shape[-1], device=x.device)[None] < lengths.to(x.device)[:, None]
    return out * valid


def kinematic_beats(
    positions: Tensor, frame_mask: Tensor | None = None, smoothing: float = 5.0
) -> tuple[Tensor, Tensor]:
    """Kinematic beats ``(B, F − 1)`` bool and the speed mask ``(B, F − 1)`` of ``(B, F, J, 3)`` joint positions.

    Frame ``t`` of the result is the transition ``t → t + 1``; a sequence of ``n`` valid frames has
    ``n − 1`` valid speeds.
    """
    if positions.dim() != 4 or positions.shape[-1] != 3 or positions.shape[1] < 2:
        raise ValueError(f"expected (B, F >= 2, J, 3) joint positions, got {tuple(positions.shape)}")
    b, f = positions.shape[:2]
    mask = torch.ones(b, f, dtype=torch.bool, device=positions.device) if frame_mask is None else frame_mask.bool()
    lengths = (mask.sum(1) - 1).clamp_min(0)
    speed = (positions[:, 1:] - positions[:, :-1]).to(torch.float64).norm(dim=-1).mean(-1)
    steps = torch.arange(f - 1, device=positions.device)[None]
    valid = steps < lengths[:, None]
    smooth = gaussian_smooth(speed * valid, lengths, smoothing)
    left = torch.nn.functional.pad(smooth[:, :-1], (1, 0))
    right = torch.nn.functional.pad(smooth[:, 1:], (0, 1))
    interior = (steps >= 1) & (steps < lengths[:, None] - 1)
    return interior & (smooth < left) & (smooth < right), valid


def _nearest_distance(beats: Tensor) -> Tensor:
    """``(B, L)`` distance in frames from each frame to the nearest True of its row (``_FAR`` when none)."""
    steps = torch.arange(beats.shape[-1], device=beats.device, dtype=torch.float64).expand_as(beats)
    before = torch.where(beats, steps, torch.full_like(steps, -_FAR)).cummax(-1).values
    after = torch.where(beats, steps, torch.full_like(steps, _FAR)).flip(-1).cummin(-1).values.flip(-1)
    return torch.minimum(steps - before, after - steps)


def beat_alignment_scores(
    positions: Tensor,
    signal_beats: Tensor,
    frame_mask: Tensor | None = None,
    *,
    sigma: float = 3.0,
    smoothing: float = 5.0,
) -> tuple[Tensor, Tensor]:
    """Per-sequence scores ``(B,)`` float64 and whether each was scored ``(B,)`` (False: no signal beat).

    ``positions`` ``(B, F, J, 3)`` (select the joints first, e.g. ``positions[:, :, BODY_JOINTS]``),
    ``signal_beats`` ``(B, F)`` bool on the motion's frames, ``frame_mask`` ``(B, F)``.
    """
    if signal_beats.shape != positions.shape[:2]:
        raise ValueError(
            f"signal beats {tuple(signal_beats.shape)} must match the motion's (B, F) {tuple(positions.shape[:2])}"
        )
    if sigma <= 0:
        raise ValueError(f"sigma must be positive, got {sigma}")
    motion_beats, valid = kinematic_beats(positions, frame_mask, smoothing)
    signal = signal_beats[:, :-1].bool() & valid
    distance = _nearest_distance(motion_beats)
    hits = torch.exp(-(distance**2) / (2.0 * sigma**2)) * signal
    count = signal.sum(-1)
    scored = count > 0
    return hits.sum(-1) / count.clamp_min(1), scored


class BeatAlignmentScore(Metric):
    """Mean Beat Alignment Score over sequences (see the module docstring for the definition).

    ``update(positions (B, F, J, 3), signal_beats (B, F) bool, frame_mask (B, F) | None)``; with ``J = 55``
    (all SMPL-X joints) the ``joints`` subset (default :data:`BODY_JOINTS`) is used, otherwise all given
    joints. ``compute() -> {"beat_align", "num_sequences", "num_skipped"}``.
    """

    is_differentiable = False
    higher_is_better = True
    full_state_update = False

    total: Tensor
    num_sequences: Tensor
    num_skipped: Tensor

    def __init__(
        self, sigma: float = 3.0, smoothing: float = 5.0, joints: Sequence[int] | None = BODY_JOINTS, **kwargs
    ) -> None:
        super().__init__(**kwargs)
        if sigma <= 0 or smoothing < 0:
            raise ValueError(f"need sigma > 0 and smoothing >= 0, got sigma={sigma}, smoothing={smoothing}")
        self.sigma, self.smoothing = float(sigma), float(smoothing)
        self.joints = None if joints is None else tuple(joints)
        self.add_state("total", torch.zeros((), dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("num_sequences", torch.zeros((), dtype=torch.long), dist_reduce_fx="sum")
        self.add_state("num_skipped", torch.zeros((), dtype=torch.long), dist_reduce_fx="sum")

    def update(self, positions: Tensor, signal_beats: Tensor, frame_mask: Tensor | None = None) -> None:
        if self.joints is not None and positions.dim() == 4 and positions.shape[2] == 55:
            positions = positions[:, :, list(self.joints)]
        scores, scored = beat_alignment_scores(
            positions.detach(), signal_beats, frame_mask, sigma=self.sigma, smoothing=self.smoothing
        )
        self.total += scores[scored].sum()
        self.num_sequences += scored.sum()
        self.num_skipped += (~scored).sum()

    def compute(self) -> dict[str, Tensor]:
        if int(self.num_sequences) == 0:
            raise ValueError(
                f"no sequence had a beat of the signal ({int(self.num_skipped)} skipped); the Beat Alignment Score is undefined"
            )
        return {
            "beat_align": self.total / self.num_sequences,
            "num_sequences": self.num_sequences.clone(),
            "num_skipped": self.num_skipped.clone(),
        }
