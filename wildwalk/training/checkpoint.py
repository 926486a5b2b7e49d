"""Learner checkpoints: the learner's full state plus the run's counters, written atomically, newest wins.

Why msgpack (flax.serialization): the learner's ``state_dict()`` is a nested dict of NumPy arrays, which msgpack
stores compactly and exactly without pickle (a checkpoint can never execute code when loaded). Why atomic
(temp file → fsync → rename → fsync dir): a SIGKILL mid-write must leave the previous checkpoint intact; a
damaged newest file is skipped with a warning and the one before it is used.
"""

from __future__ import annotations

import logging
import os
import re
import warnings
from pathlib import Path
from typing import Any

from flax import serialization

from wildwalk.replay.durable import atomic_write

log = logging.getLogger(__name__)

_NAME = re.compile(r"^ckpt-(\d{10})\.msgpack$")


class CorruptCheckpointWarning(UserWarning):
    """A checkpoint file could not be read; an older one is used (the message names it)."""




class CheckpointDir:
    """``RUN/checkpoints/ckpt-<sgd steps>.msgpack``; keeps the newest ``keep`` files (0: every one).

    Why keeping all can matter: successive checkpoints of one run evaluate very differently (a walker's 10-episode
    evaluations went 0.175, 0.306, 0.139 m/s five minutes apart, docs/learning.md), so the policy worth shipping is
    chosen by evaluating many of them afterwards. A blind checkpoint is ~5 MB: 12 an hour."""

    def __init__(self, directory: str | os.PathLike, keep: int = 3):
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.keep = keep

    def paths(self) -> list[Path]:
        """Checkpoint files, oldest first."""
        found = [(int(m.group(1)), p) for p in self.directory.iterdir() if (m := _NAME.match(p.name))]
        return [p for _, p in sorted(found)]

    def save(self, state: dict[str, Any], step: int) -> Path:
        path = self.directory / f"ckpt-{int(step):010d}.msgpack"
        atomic_write(path, serialization.msgpack_serialize(state))
        if self.keep > 0:
            for old in self.paths()[: -self.keep]:
                if old != path:
                    old.unlink(missing_ok=True)
        return path

    def load_latest(self) -> tuple[dict[str, Any], Path] | None:
        """The newest readable checkpoint and its path, or None if there is none."""
        for path in reversed(self.paths()):
            try:
                return serialization.msgpack_restore(path.read_bytes()), path
            except Exception as exc:  # noqa: BLE001 — any damage: fall back to the previous checkpoint
                message = f"skipping corrupt checkpoint {path}: {type(exc).__name__}: {exc}"
                log.warning(message)
                warnings.warn(message, CorruptCheckpointWarning, stacklevel=2)
        return None
