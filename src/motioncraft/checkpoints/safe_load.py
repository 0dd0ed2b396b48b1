"""Reading Lightning ``.ckpt`` files without unpickling arbitrary objects."""

from __future__ import annotations

import pickle
import zipfile
from pathlib import Path
from typing import Any

import torch

from motioncraft.errors import InputFileError


def load_lightning_checkpoint(path: str | Path, *, mmap: bool = False) -> dict[str, Any]:
    """``torch.load(path, weights_only=True)`` with one-line errors naming the file.

    A checkpoint that needs anything beyond tensors and plain containers (a pickled class, a
    function) is refused rather than executed. ``mmap=True`` maps the tensors instead of reading
    them (cheap, to check a large checkpoint before handing it to Lightning).
    """
    path = Path(path)
    if not path.is_file():
        raise InputFileError("checkpoint not found", path=path)
    if path.stat().st_size == 0:
        raise InputFileError("checkpoint is empty (0 bytes)", path=path)
    if mmap and not zipfile.is_zipfile(path):  # torch.save has written zip archives since PyTorch 1.6
        raise InputFileError(
            "not a readable PyTorch checkpoint (not a zip archive: truncated or another format)", path=path
        )
    try:
        data = torch.load(path, map_location="cpu", weights_only=True, mmap=mmap)
    except pickle.UnpicklingError as exc:
        reason = str(exc).splitlines()[0] if str(exc) else "unsupported object"
        raise InputFileError(
            f"checkpoint contains pickled objects that weights-only loading refuses ({reason}); "
            "only tensors and plain values are accepted",
            path=path,
        ) from None
    except (RuntimeError, EOFError, zipfile.BadZipFile, ValueError, OSError) as exc:
        raise InputFileError(
            f"not a readable PyTorch checkpoint ({str(exc).splitlines()[0][:200]})", path=path
        ) from None
    if not isinstance(data, dict) or "state_dict" not in data:
        raise InputFileError("not a Lightning checkpoint (no 'state_dict' entry)", path=path)
    return data
