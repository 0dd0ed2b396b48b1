"""Atomic writes: a failed write (exception, full disk, no permission) leaves the previous file and no temporary."""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

import pytest

from motioncraft.errors import MotionCraftError, OutputExistsError
from motioncraft.io import atomic
from motioncraft.io.atomic import (
    OutputWriteError,
    atomic_path,
    atomic_write_bytes,
    atomic_write_text,
    check_output_path,
)


class Boom(Exception):
    pass


def _temporaries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if ".partial" in p.name)


@pytest.fixture
def old(tmp_path: Path) -> Path:
    path = tmp_path / "result.npz"
    path.write_bytes(b"the previous, good content")
    return path


def test_a_successful_write_replaces_the_file_and_leaves_no_temporary(old):
    with atomic_path(old) as tmp:
        assert tmp.parent == old.parent and tmp.name.endswith(".partial.npz") and tmp != old
        tmp.write_bytes(b"new")
        assert old.read_bytes() == b"the previous, good content"  # nothing visible until the block ends
    assert old.read_bytes() == b"new"
    assert _temporaries(old.parent) == []


@pytest.mark.parametrize("error", [Boom("encoder crashed"), KeyboardInterrupt()])
def test_an_interrupted_write_keeps_the_old_file_and_no_temporary(old, error):
    with pytest.raises(type(error)), atomic_path(old) as tmp:
        tmp.write_bytes(b"half of the new con")
        raise error
    assert old.read_bytes() == b"the previous, good content"
    assert _temporaries(old.parent) == []


def test_an_interrupted_first_write_leaves_nothing(tmp_path):
    target = tmp_path / "sub dir" / "new.bvh"
    with pytest.raises(Boom), atomic_path(target) as tmp:
        tmp.write_text("HIERARCHY")
        raise Boom
    assert not target.exists() and _temporaries(target.parent) == []


def _enospc(*_args, **_kwargs):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_disk_full_at_rename_is_one_clear_error_and_the_old_file_stays(old, monkeypatch):
    monkeypatch.setattr(atomic.os, "replace", _enospc)
    with pytest.raises(MotionCraftError, match="disk full") as info:
        atomic_write_bytes(old, b"new content")
    assert info.value.path == old and "\n" not in str(info.value) and str(old) in str(info.value)
    assert "previous file is unchanged" in str(info.value)
    assert isinstance(info.value, OSError) and info.value.errno == errno.ENOSPC  # `except OSError` still catches it
    assert old.read_bytes() == b"the previous, good content"
    assert _temporaries(old.parent) == []


def test_disk_full_while_writing_the_data_is_reported_the_same_way(old, monkeypatch):
    monkeypatch.setattr(Path, "write_bytes", _enospc)
    with pytest.raises(MotionCraftError, match="disk full"):
        atomic_write_text(old, "new content")
    monkeypatch.undo()
    assert old.read_bytes() == b"the previous, good content"
    assert _temporaries(old.parent) == []


def test_no_permission_for_the_folder_is_a_motioncraft_error(tmp_path, monkeypatch):
    def denied(*_args, **_kwargs):
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES))

    monkeypatch.setattr(atomic.tempfile, "mkstemp", denied)
    target = tmp_path / "out.mp4"
    with pytest.raises(OutputWriteError, match="cannot be written .*ermission denied") as info:
        atomic_write_bytes(target, b"x")
    assert isinstance(info.value, MotionCraftError) and info.value.path == target
    assert not target.exists()


def test_other_errors_of_the_block_pass_through_unchanged(old):
    with pytest.raises(FileNotFoundError), atomic_path(old):
        (old.parent / "an input that is missing").read_bytes()  # about an input, not about writing the output
    assert old.read_bytes() == b"the previous, good content" and _temporaries(old.parent) == []


def test_an_existing_output_is_refused_without_overwrite(old):
    with pytest.raises(OutputExistsError, match="--overwrite"):
        atomic_write_bytes(old, b"new", overwrite=False)
    assert old.read_bytes() == b"the previous, good content" and _temporaries(old.parent) == []


@pytest.mark.parametrize("umask", [0o022, 0o027, 0o077])
def test_permissions_follow_the_umask(tmp_path, umask):
    previous = os.umask(umask)
    try:
        new = atomic_write_text(tmp_path / "new.json", "{}")
        replaced = tmp_path / "old.json"
        replaced.write_text("[]")
        replaced.chmod(0o600)
        atomic_write_text(replaced, "{}")
    finally:
        os.umask(previous)
    for path in (new, replaced):
        assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask, oct(path.stat().st_mode)


def test_replace_dir_swaps_a_folder_and_leaves_no_trash(tmp_path):
    from motioncraft.io.atomic import replace_dir

    target, staging = tmp_path / "out", tmp_path / ".out.partial"
    staging.mkdir()
    (staging / "a.txt").write_text("new")
    assert replace_dir(staging, target) == target and (target / "a.txt").read_text() == "new"
    again = tmp_path / ".out.partial2"
    again.mkdir()
    (again / "b.txt").write_text("newer")
    replace_dir(again, target)
    assert sorted(p.name for p in target.iterdir()) == ["b.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # staging moved, old folder deleted


def test_output_path_checks_name_the_output(tmp_path):
    existing = tmp_path / "e.npz"
    existing.write_bytes(b"old")
    with pytest.raises(OutputExistsError, match="e.npz"):
        check_output_path(existing)
    assert check_output_path(existing, overwrite=True) == existing

    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(MotionCraftError, match="not a directory") as info:
        check_output_path(blocker / "sub" / "m.npz")
    assert "m.npz" in str(info.value)
    with pytest.raises(MotionCraftError, match="is a directory"):
        check_output_path(tmp_path, overwrite=True)
    # missing folders below a writable one are fine (created on write)
    assert check_output_path(tmp_path / "new" / "deeper" / "m.npz").name == "m.npz"
    assert not (tmp_path / "new").exists()
