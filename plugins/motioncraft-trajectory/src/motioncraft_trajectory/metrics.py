"""An example plugin metric of the trajectory modality.

:class:`SignalSpeedCorrelation`: how closely the speed of the body follows how fast the signal changes.
``motioncraft eval --modality trajectory``
adds a column for every class the spec's ``metric_refs`` names. The core constructs it without arguments and,
per test batch, calls ``update(motion, batch)``: ``motion`` the ``(B, F, 322)`` raw motions scored (generated
ones, or the ground truth for the GT row) and ``batch`` the collated test batch (``motion``, ``frame_mask``,
``present``, ``cond``, ``cond_mask``, ``rate``). ``compute()`` returns the figure, or a dict with it under
``key`` and integer sample counts. ``key`` is its results.json key, ``label`` its column title,
``higher_is_better`` its direction.
"""

from __future__ import annotations

from typing import Any

import torch
from motioncraft.motion.layout import FPS, SLICES
from torchmetrics import Metric

from motioncraft_trajectory.spec import NAME


class SignalSpeedCorrelation(Metric):
    """Mean over windows of the Pearson correlation between the body's pose speed and the signal's change."""

    key = "signal_corr"
    label = "Signal corr"
    higher_is_better = True
    full_state_update = False

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.add_state("total", default=torch.zeros((), dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("num_samples", default=torch.zeros((), dtype=torch.long), dist_reduce_fx="sum")

    def update(self, motion: torch.Tensor, batch: dict[str, Any]) -> None:
        rate = float(batch["rate"][NAME])
        for i in range(motion.shape[0]):  # windows differ in length
            n = int(batch["frame_mask"][i].sum())
            features = batch["cond"][NAME][i][batch["cond_mask"][NAME][i]].double()
            if n < 3 or features.shape[0] < 2:
                continue
            speed = motion[i, :n, SLICES["pose_body"]].double().diff(dim=0).norm(dim=-1)
            change = features.diff(dim=0).norm(dim=-1)
            at = (torch.arange(1, n) * rate / FPS).round().long().clamp(1, change.shape[0]) - 1
            pair = torch.stack([speed, change[at]])
            if bool((pair.std(dim=1) > 0).all()):
                self.total += torch.corrcoef(pair)[0, 1]
                self.num_samples += 1

    def compute(self) -> dict[str, torch.Tensor]:
        if int(self.num_samples) == 0:
            raise ValueError("no window had both a moving body and a changing signal")
        return {self.key: self.total / self.num_samples, "num_samples": self.num_samples}
