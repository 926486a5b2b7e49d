"""Crash-safe file writes, shared by the episode store, checkpoints and anything else that must not lose data.

``atomic_write``: temp file in the same directory → write → fsync → ``os.replace`` → fsync(directory). A reader
(or a process restarted after SIGKILL or a power cut) then sees the old file or the whole new one, never a part;
the directory fsync makes the new *name* durable too, not only the bytes.

Why a fresh, randomly named temp file (``tempfile.mkstemp``: ``O_CREAT | O_EXCL``) rather than a fixed name: a
file or symlink someone left at a fixed name would be opened instead — keeping its permissions (a secret written
world-readable) or redirecting the data elsewhere. Why the temp file is removed on any failure: a full disk must
not stay full of half-written temp files.
"""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from pathlib import Path

from wildwalk.errors import WildwalkError

TMP_PREFIX = ".tmp-"
PUBLIC_MODE = 0o644  # episodes, checkpoints, configs: the run's owner writes, others on the machine may read
PRIVATE_MODE = 0o600  # keys and tokens: the owner only


class WriteFailed(WildwalkError, OSError):
    """A durable write failed (disk full, read-only, permissions); nothing was half-written. Names the file."""


def fsync_dir(directory: str | os.PathLike) -> None:
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write(path: str | os.PathLike, data: bytes, mode: int = PUBLIC_MODE) -> None:
    """Write ``data`` to ``path`` all-or-nothing, with permissions ``mode`` whatever existed before.

    Raises :class:`WriteFailed` (naming the file and the cause) if the disk is full, read-only or not writable;
    no temp file is left behind then."""
    path = Path(path)
    tmp: str | None = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=f"{TMP_PREFIX}{path.name}.", dir=path.parent)
        with os.fdopen(fd, "wb") as f:
            os.fchmod(f.fileno(), mode)
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
        tmp = None
        fsync_dir(path.parent)
    except OSError as exc:
        hint = {errno.ENOSPC: " (disk full: free space, then --resume)", errno.EROFS: " (read-only file system)",
                errno.EACCES: " (permission denied)", errno.EDQUOT: " (disk quota exceeded)"}.get(exc.errno, "")
        failed = WriteFailed(f"cannot write {path}: {exc.strerror or exc}{hint}")
        failed.errno = exc.errno
        raise failed from exc
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
