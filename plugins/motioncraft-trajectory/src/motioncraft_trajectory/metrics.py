"""The trajectory modality's plugin metric: how far the generated root path is from the requested one.

:class:`RootPathError`: per test window, the mean ground-plane distance (m) between the motion's root path and
the requested path, both in the window's own frame (its first frame at the origin facing +Z,
:func:`motioncraft_trajectory.path.window_frame`), averaged over windows. ``motioncraft eval --modality
trajectory`` adds it as a column; the ground-truth row scores the real motion against its own path (0).
"""

from __future__ import annotations

from typing import Any

import torch
from torchmetrics import Metric

from motioncraft_trajectory.path import motion_path, window_frame
from motioncraft_trajectory.spec import NAME


class RootPathError(Metric):
    """Mean over windows of the mean ground-plane distance (m) between the generated and requested root paths."""

    key = "path_error"
    label = "Path error (m)"
    higher_is_better = False
    full_state_update = False
    total: torch.Tensor
    num_samples: torch.Tensor

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.add_state("total", default=torch.zeros((), dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("num_samples", default=torch.zeros((), dtype=torch.long), dist_reduce_fx="sum")

    def update(self, motion: torch.Tensor, batch: dict[str, Any]) -> None:
        for i in range(motion.shape[0]):  # windows differ in length
            n = min(int(batch["frame_mask"][i].sum()), int(batch["cond_mask"][NAME][i].sum()))
            if n < 1:
                continue
            requested = window_frame(batch["cond"][NAME][i, :n].double()[None])[0, :, :2]
            generated = window_frame(torch.from_numpy(motion_path(motion[i, :n].cpu())).double()[None])[0, :, :2]
            self.total += torch.linalg.vector_norm(generated - requested, dim=-1).mean()
            self.num_samples += 1

    def compute(self) -> dict[str, torch.Tensor]:
        if int(self.num_samples) == 0:
            raise ValueError("no window had both motion frames and a path")
        return {self.key: self.total / self.num_samples, "num_samples": self.num_samples}
