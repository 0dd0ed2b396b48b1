"""Error types. Anything a user can cause raises a :class:`MotionCraftError` subclass.

The CLI prints such errors as one line and exits with code 2; any other exception is an
internal error (exit code 1). Both print a traceback only with ``--debug``.
"""

from __future__ import annotations

from pathlib import Path


class MotionCraftError(Exception):
    """A problem the user can fix (bad input, bad config, missing plugin)."""

    exit_code = 2

    def __init__(self, message: str, *, path: str | Path | None = None):
        self.path = None if path is None else Path(path)
        self.reason = message
        super().__init__(f"{self.path}: {message}" if self.path is not None else message)


class InputFileError(MotionCraftError, ValueError):
    """A file given to MotionCraft cannot be read or has the wrong content."""


class ConfigError(MotionCraftError, ValueError):
    """A recipe, override or constructor argument is invalid."""


class PluginError(MotionCraftError, RuntimeError):
    """A modality plugin is missing, broken or incompatible."""


class OutputExistsError(MotionCraftError, FileExistsError):
    """An output already exists and ``overwrite`` was not requested."""
