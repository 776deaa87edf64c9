"""An MCAP file the logs own: written as `<path>.part`, with durable flushes (the writer's and
recovery's one way to open and seal a file)."""
from __future__ import annotations

import os
from contextlib import suppress
from pathlib import Path
from typing import BinaryIO

from mcap.writer import CompressionType, Writer

from .schema import LIBRARY, PART, LogError


def part_path(path: Path) -> Path:
    return path.with_name(path.name + PART)


def _open_for_writing(path: Path) -> BinaryIO:
    """Open `path` for writing, creating its folders; on failure leave nothing behind."""
    created = [d for d in (path.parent, *path.parent.parents) if not d.exists()]
    blocker = next(d for d in (path.parent, *path.parent.parents) if d.exists())
    if not blocker.is_dir():
        raise LogError(f"cannot write {path}: {blocker} is a file, not a folder")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        return open(path, "wb")
    except OSError as e:
        for d in created:  # deepest first
            with suppress(OSError):
                d.rmdir()
        raise LogError(f"cannot write {path}: {e.strerror or e}") from None


class McapFile:
    """An MCAP writer on a file we own, with durable flushes."""

    def __init__(self, path: Path) -> None:
        self.file = _open_for_writing(path)
        self.writer = Writer(self.file, compression=CompressionType.ZSTD, enable_data_crcs=True)
        self.writer.start(library=LIBRARY)

    def durable_flush(self) -> None:
        self.writer.flush()  # ends the open chunk and writes it out
        os.fsync(self.file.fileno())

    def close(self) -> None:
        try:
            self.writer.finish()
            self.file.flush()
            os.fsync(self.file.fileno())
        finally:
            self.file.close()
