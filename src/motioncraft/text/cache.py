"""Per-caption cache of frozen text-backend outputs, so training does not re-encode every step.

A caption's states are computed alone (not batched with the other new captions), so they do not depend on
which captions it happened to arrive with.

Each caption's valid token states ``(L_i, D)`` are kept in a bounded in-memory LRU (by entry
count) and, optionally, in a user-given directory as one safetensors file per caption, written
atomically. Disk entries are keyed by the backend's :attr:`~motioncraft.text.backends.TextBackend.identity`
and the caption, so a different backend never reads another's features; an unreadable or
mismatching file is ignored (with a warning) and rewritten. Each DataLoader worker has its own
memory cache; the disk cache is shared safely (writes are atomic renames).
"""

from __future__ import annotations

import hashlib
import warnings
from collections import OrderedDict
from pathlib import Path

import torch
from safetensors import SafetensorError, safe_open
from safetensors.torch import load_file, save_file
from torch import Tensor
from torch.nn.utils.rnn import pad_sequence

from motioncraft.errors import ConfigError
from motioncraft.io.atomic import atomic_path
from motioncraft.text.backends import Captions, TextBackend, check_captions

_FORMAT = "motioncraft-text-features-1"


class TextFeatureCache:
    """Wraps a :class:`TextBackend` with the same call contract: ``cache(captions) -> (states, mask)``.

    ``max_entries`` bounds the in-memory LRU (0 disables it); ``directory`` enables the disk cache.
    Cached entries live on the CPU and are collated on the backend's device. ``hits``/``misses``
    count distinct captions per call found in / missing from the caches.
    """

    def __init__(self, backend: TextBackend, max_entries: int = 1024, directory: str | Path | None = None) -> None:
        if not isinstance(max_entries, int) or max_entries < 0:
            raise ConfigError(f"text cache size must be a non-negative integer, got {max_entries!r}")
        self.backend = backend
        self.max_entries = max_entries
        self.directory = None if directory is None else Path(directory).expanduser()
        if self.directory is not None and self.directory.exists() and not self.directory.is_dir():
            raise ConfigError("the text feature cache directory is a file", path=self.directory)
        self._memory: OrderedDict[str, Tensor] = OrderedDict()
        self.hits = 0
        self.misses = 0

    def __len__(self) -> int:
        return len(self._memory)

    def clear(self) -> None:
        """Forget the in-memory entries (the disk cache is left alone)."""
        self._memory.clear()

    def __call__(self, captions: str | Captions) -> tuple[Tensor, Tensor]:
        captions = check_captions(captions)
        found: dict[str, Tensor] = {}
        missing: list[str] = []
        for caption in dict.fromkeys(c for c in captions if c is not None):
            entry = self._lookup(caption)
            if entry is None:
                missing.append(caption)
            else:
                found[caption] = entry
        self.hits += len(found)
        self.misses += len(missing)
        # one caption per forward pass: batched with whatever else is new, its states would depend on the
        # batch's padded length in the last bit, and a resumed run would not reproduce an uninterrupted one
        for caption in missing:
            states, mask = self.backend([caption])
            entry = states[0, mask[0]].detach().to("cpu", copy=True).contiguous()
            found[caption] = entry
            self._remember(caption, entry)
            self._write(caption, entry)
        return self._collate(captions, found)

    # ------------------------------------------------------------------------------- internals
    def _lookup(self, caption: str) -> Tensor | None:
        entry = self._memory.get(caption)
        if entry is not None:
            self._memory.move_to_end(caption)
            return entry
        entry = self._read(caption)
        if entry is not None:
            self._remember(caption, entry)
        return entry

    def _remember(self, caption: str, entry: Tensor) -> None:
        if self.max_entries == 0:
            return
        self._memory[caption] = entry
        self._memory.move_to_end(caption)
        while len(self._memory) > self.max_entries:
            self._memory.popitem(last=False)

    def _file(self, caption: str) -> Path:
        assert self.directory is not None
        digest = hashlib.sha256(f"{self.backend.identity}\0{caption}".encode()).hexdigest()
        return self.directory / self.backend.identity / digest[:2] / f"{digest}.safetensors"

    def _read(self, caption: str) -> Tensor | None:
        if self.directory is None:
            return None
        path = self._file(caption)
        if not path.is_file():
            return None
        try:
            with safe_open(str(path), framework="pt") as fh:
                meta = fh.metadata() or {}
            states = load_file(str(path))["states"]
        except (OSError, SafetensorError, KeyError, ValueError) as exc:
            warnings.warn(
                f"{path}: ignoring an unreadable text cache entry ({exc}); it will be rewritten", stacklevel=4
            )
            return None
        if (
            meta.get("format") != _FORMAT
            or meta.get("caption") != caption
            or meta.get("backend") != self.backend.identity
            or states.dim() != 2
            or states.shape[1] != self.backend.dim
        ):
            warnings.warn(
                f"{path}: ignoring a text cache entry that does not match its caption; it will be rewritten",
                stacklevel=4,
            )
            return None
        return states

    def _write(self, caption: str, entry: Tensor) -> None:
        if self.directory is None:
            return
        path = self._file(caption)
        meta = {"format": _FORMAT, "caption": caption, "backend": self.backend.identity}
        try:
            with atomic_path(path, overwrite=True) as tmp:
                save_file({"states": entry}, str(tmp), metadata=meta)
        except OSError as exc:
            raise ConfigError(f"cannot write the text feature cache: {exc.strerror or exc}", path=path) from exc

    def _collate(self, captions: list[str | None], found: dict[str, Tensor]) -> tuple[Tensor, Tensor]:
        empty = torch.zeros(0, self.backend.dim)
        rows = [found[c] if c is not None else empty for c in captions]
        lengths = torch.tensor([r.shape[0] for r in rows])
        states = pad_sequence([*rows, torch.zeros(1, self.backend.dim)], batch_first=True)[:-1]
        mask = torch.arange(states.shape[1]) < lengths[:, None]
        device = self.backend.device
        return states.to(device, non_blocking=True), mask.to(device, non_blocking=True)
