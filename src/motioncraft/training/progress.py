"""What a training run prints: a step counter a person understands, and none of Lightning's noise.

Recipes stop training after ``trainer.max_steps`` optimizer steps, not after a number of epochs. Lightning's
progress bars count epochs and restart at every one, so a step-bounded run shows ``Epoch 3/-2`` (there is
no last epoch) and a bar that fills many times. :class:`StepProgressBar` shows one bar for the whole run,
``step 120/400``, with the losses and the time left. ``motioncraft fit|validate|test`` uses it in place of
Lightning's ``RichProgressBar`` in any recipe (same arguments); a run bounded by epochs keeps the epoch bar.

:func:`quiet_lightning` silences, while a run lasts, what a user can do nothing about: deprecation
warnings raised inside Lightning (about its own use of torch), its advertisement for a cloud logger, and
its warning that modules are in eval mode (MotionCraft keeps the frozen text encoder in eval mode on purpose).
"""

from __future__ import annotations

import contextlib
import logging
import warnings
from collections.abc import Iterator
from typing import Any

from lightning.pytorch.callbacks import RichProgressBar

__all__ = ["LIGHTNING_LOGGERS", "StepProgressBar", "quiet_lightning"]

#: the loggers Lightning's ``rank_zero_info`` messages go through
LIGHTNING_LOGGERS = (
    "lightning.pytorch.utilities.rank_zero",
    "lightning.fabric.utilities.rank_zero",
    "lightning_utilities.core.rank_zero",
)
_LIGHTNING_MODULES = r"(lightning|lightning_fabric|lightning_utilities|pytorch_lightning)(\.|$)"


class StepProgressBar(RichProgressBar):
    """Lightning's rich progress bar, counting optimizer steps when ``max_steps`` bounds the run.

    One bar for the whole run (``step 120/400``, resumed runs start where they stopped) instead of one per
    epoch; without ``max_steps`` (training bounded by ``max_epochs``) it is the plain ``RichProgressBar``.
    Lightning's experiment version (``v_num``) is left out of the metrics.
    """

    @property
    def counts_steps(self) -> bool:
        trainer = self.trainer
        return trainer.max_steps is not None and trainer.max_steps > 0 and trainer.max_epochs in (None, -1)

    @property
    def total_train_batches(self) -> int | float:
        return self.trainer.max_steps if self.counts_steps else super().total_train_batches

    def on_train_epoch_start(self, trainer: Any, pl_module: Any) -> None:
        if self.counts_steps and self.train_progress_bar_id is not None:
            return  # the run's one bar keeps counting across epochs
        super().on_train_epoch_start(trainer, pl_module)

    def on_train_batch_end(self, trainer: Any, pl_module: Any, outputs: Any, batch: Any, batch_idx: int) -> None:
        if not self.counts_steps:
            return super().on_train_batch_end(trainer, pl_module, outputs, batch, batch_idx)
        if not self.is_disabled and self.train_progress_bar_id is None:
            self._initialize_train_progress_bar_id()
        self._update(self.train_progress_bar_id, trainer.global_step)
        self._update_metrics(trainer, pl_module)
        self.refresh()

    def _get_train_description(self, current_epoch: int) -> str:
        if not self.counts_steps:
            return super()._get_train_description(current_epoch)
        # padded like Lightning's so the bar does not jump when "Validation" shows
        return f"{'step':{len(self.validation_description)}}"

    def get_metrics(self, trainer: Any, pl_module: Any) -> dict[str, Any]:
        metrics = super().get_metrics(trainer, pl_module)
        metrics.pop("v_num", None)
        return metrics


class _DropTips(logging.Filter):
    """Lightning's "💡 Tip: ... try installing litlogger ..." line."""

    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        return not (message.startswith("💡 Tip") or "litlogger" in message)


@contextlib.contextmanager
def quiet_lightning() -> Iterator[None]:
    """While the block runs: no deprecation warnings from inside Lightning, no tips, no eval-mode warning.

    Warnings from MotionCraft or the user's own code, and Lightning's warnings about the user's settings,
    still show.
    """
    drop = _DropTips()
    loggers = [logging.getLogger(name) for name in LIGHTNING_LOGGERS]
    with warnings.catch_warnings():
        for category in (DeprecationWarning, FutureWarning, PendingDeprecationWarning):
            warnings.filterwarnings("ignore", category=category, module=_LIGHTNING_MODULES)
        warnings.filterwarnings("ignore", message=r"Found \d+ module\(s\) in eval mode at the start of training")
        for logger in loggers:
            logger.addFilter(drop)
        try:
            yield
        finally:
            for logger in loggers:
                logger.removeFilter(drop)
