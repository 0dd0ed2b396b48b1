"""Atomic file writes: write to a temporary sibling, fsync, then rename into place.

A crash, ``kill -9`` or a full disk during a write leaves the previous file (or no file)
behind, never a half-written one that later loads.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from motioncraft.errors import MotionCraftError, OutputExistsError

#: errno values that mean "no room left" (a full disk or an exhausted quota)
_DISK_FULL = frozenset({errno.ENOSPC, errno.EDQUOT})


class OutputWriteError(MotionCraftError, OSError):
    """An output could not be written (disk full, permission denied, read-only file system, ...).

    A :class:`MotionCraftError` (one line, exit code 2 in the CLI) that is also an ``OSError`` carrying the
    original ``errno``, so code that tolerates failed writes with ``except OSError`` keeps working.
    """

    def __init__(self, message: str, *, path: str | Path | None = None, errno_: int | None = None):
        super().__init__(message, path=path)
        self.errno = errno_


def ensure_writable(path: str | Path, *, overwrite: bool = False) -> Path:
    """Return ``path`` as a Path, refusing an existing output unless ``overwrite``."""
    path = Path(path)
    if path.exists() and not overwrite:
        raise OutputExistsError("already exists (pass --overwrite to replace it)", path=path)
    return path


def check_output_path(path: str | Path, *, overwrite: bool = False) -> Path:
    """Refuse, before any work is done, an output that exists (without ``overwrite``) or cannot be written.

    Checks the nearest existing ancestor folder: it must be a writable directory (missing folders
    below it are created when the file is written).
    """
    path = ensure_writable(path, overwrite=overwrite)
    if path.is_dir():
        raise MotionCraftError("is a directory; give a file name for the output", path=path)
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise MotionCraftError(f"cannot create the output: {parent} is not a directory", path=path)
    if not os.access(parent, os.W_OK | os.X_OK):
        raise MotionCraftError(f"cannot write the output: no write permission in {parent}", path=path)
    return path


@contextlib.contextmanager
def atomic_path(path: str | Path, *, overwrite: bool = True) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it onto ``path`` if the block succeeds.

    The temporary name keeps the final suffix so libraries that infer the format from the
    extension (numpy, imageio, safetensors) behave the same.
    """
    path = ensure_writable(path, overwrite=overwrite)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".partial{path.suffix}", dir=path.parent)
    except OSError as exc:
        raise write_error(exc, path) from exc
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
    except BaseException as exc:
        tmp.unlink(missing_ok=True)
        # other OSErrors of the block may concern its inputs, so only "no space left" is worded here
        if isinstance(exc, OSError) and not isinstance(exc, MotionCraftError) and exc.errno in _DISK_FULL:
            raise write_error(exc, path) from exc
        raise
    try:
        if tmp.exists():  # mkstemp makes 0600 files; give the result the usual permissions
            os.chmod(tmp, 0o666 & ~_umask())
        _fsync_file(tmp)
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise write_error(exc, path) from exc
    _fsync_dir(path.parent)


def write_error(exc: OSError, path: str | Path) -> OutputWriteError:
    """The one-line :class:`OutputWriteError` for a failed write of ``path``."""
    kept = "; the previous file is unchanged" if Path(path).exists() else ""
    if exc.errno in _DISK_FULL:
        return OutputWriteError(f"disk full while writing{kept}", path=path, errno_=exc.errno)
    return OutputWriteError(f"cannot be written ({exc.strerror or exc}){kept}", path=path, errno_=exc.errno)


def atomic_write_bytes(path: str | Path, data: bytes, *, overwrite: bool = True) -> Path:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path, overwrite=overwrite) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def atomic_write_text(path: str | Path, text: str, *, overwrite: bool = True) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"), overwrite=overwrite)


def replace_dir(staging: str | Path, target: str | Path) -> Path:
    """Move the finished folder ``staging`` to ``target``, replacing any folder there.

    The old folder is renamed aside first and deleted only after the new one is in place, so a crash in
    between leaves either the old or the new folder at ``target`` (plus a hidden ``.NAME.replaced-PID``).
    Callers check ``overwrite`` themselves, just before calling, since ``target`` may appear meanwhile.
    """
    staging, target = Path(staging), Path(target)
    if target.exists():
        trash = target.with_name(f".{target.name}.replaced-{os.getpid()}")
        os.replace(target, trash)
        os.replace(staging, target)
        shutil.rmtree(trash, ignore_errors=True)
    else:
        os.replace(staging, target)
    _fsync_dir(target.parent)
    return target


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _fsync_file(path: Path) -> None:
    if not path.exists():
        return
    with open(path, "rb") as fh:
        os.fsync(fh.fileno())


def _fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
