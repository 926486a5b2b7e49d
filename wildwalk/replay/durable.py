"""Crash-safe file writes, shared by the episode store, checkpoints and anything else that must not lose data.

``atomic_write``: temp file in the same directory → write → fsync → ``os.replace`` → fsync(directory). A reader
(or a process restarted after SIGKILL or a power cut) then sees the old file or the whole new one, never a part;
the directory fsync makes the new *name* durable too, not only the bytes.
"""

from __future__ import annotations

import os
from pathlib import Path

TMP_PREFIX = ".tmp-"


def fsync_dir(directory: str | os.PathLike) -> None:
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write(path: str | os.PathLike, data: bytes) -> None:
    path = Path(path)
    tmp = path.with_name(f"{TMP_PREFIX}{path.name}")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    fsync_dir(path.parent)
