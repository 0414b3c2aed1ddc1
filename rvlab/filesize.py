"""Reading a file with a size cap, checked before its bytes are in memory.

Why: a limit checked after `read_bytes()` costs what it was meant to prevent (a 1 GB skill file took 1 GB
of memory and 15 s before "at most 200,000 characters"). `read_at_most` reads at most `limit + 1` bytes, so
a file that is too big (or endless, like /dev/zero) costs `limit` bytes at most and says how big it is.
"""

from __future__ import annotations

import os
from pathlib import Path


class FileTooLarge(ValueError):
    """A file is bigger than its kind may be; `size` is its size in bytes when the file system knows it."""

    def __init__(self, path: Path | str, limit: int, size: int | None) -> None:
        self.path, self.limit, self.size = str(path), limit, size
        known = f"{size:,} bytes" if size is not None else "more bytes"
        super().__init__(f"{path}: {known}, more than the {limit:,} bytes allowed")


def read_at_most(path: Path | str, limit: int) -> bytes:
    """The bytes of `path` if there are at most `limit` of them, else FileTooLarge (OSError as `open` raises
    it). The size is checked with fstat first and the read is bounded too (files that grow or have no size)."""
    with open(path, "rb") as fh:
        size = os.fstat(fh.fileno()).st_size
        if size > limit:
            raise FileTooLarge(path, limit, size)
        data = fh.read(limit + 1)
    if len(data) > limit:
        raise FileTooLarge(path, limit, size if size > limit else None)
    return data


__all__ = ["FileTooLarge", "read_at_most"]
