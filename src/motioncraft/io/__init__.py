"""File-system helpers shared by every writer in the library."""

from motioncraft.io.atomic import (
    atomic_path,
    atomic_write_bytes,
    atomic_write_text,
    check_output_path,
    ensure_writable,
)

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_text", "check_output_path", "ensure_writable"]
