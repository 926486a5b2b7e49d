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
from typing import TYPE_CHECKING, Any

from flax import serialization

from wildwalk.errors import WildwalkError
from wildwalk.replay.durable import atomic_write

if TYPE_CHECKING:
    from wildwalk.config import RunConfig

log = logging.getLogger(__name__)

_NAME = re.compile(r"^ckpt-(\d{10})\.msgpack$")


class CorruptCheckpointWarning(UserWarning):
    """A checkpoint file could not be read; an older one is used (the message names it)."""


# Settings a resumed run must keep: they fix the observation and action spaces or the networks' shapes, so the
# episodes on disk and the checkpoint only fit them. Everything else (steps, ratio, intervals, rates) may change.
RESUME_FIXED_FIELDS = (
    "train.env", "train.agent", "task.history_length", "task.clock_period_s", "task.heading_window_s",
    "dmpo.num_atoms",
    "dmpo.policy_hidden", "dmpo.critic_hidden", "dmpo.critic_layer_norm", "dmpo.critic_batch_renorm",
    "dmpo.num_critics",
    "dmpo.encoder_channels",
    "dmpo.encoder_res_blocks",
    "dmpo.encoder_embedding", "dmpo.encoder_stem", "dmpo.encoder_stem_factor",
)


class NoCheckpointWarning(UserWarning):
    """A resumed run had no checkpoint: a fresh learner continues (the message says from which counts)."""


def check_resume_config(saved: RunConfig, requested: RunConfig, path: Path) -> None:
    """Raise a WildwalkError naming the first of :data:`RESUME_FIXED_FIELDS` that ``requested`` changes."""
    old, new = saved.to_dict(), requested.to_dict()
    for name in RESUME_FIXED_FIELDS:
        section, field = name.split(".")
        before, after = (old.get(section) or {}).get(field), (new.get(section) or {}).get(field)
        if before != after:
            raise WildwalkError(f"--resume: {name} is {before!r} in {path}, not {after!r}: a resumed run keeps it "
                                "(its episodes and checkpoints fit only that); start a new --run-dir instead")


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

    def load(self, name: str | os.PathLike) -> tuple[dict[str, Any], Path]:
        """One checkpoint of this directory by file name (or path): to evaluate a run as it was at that point.
        A missing or damaged file is a clear error naming it and the checkpoints there are."""
        path = Path(name)
        if not path.is_absolute() and path.parent == Path("."):
            path = self.directory / path
        if not path.exists():
            have = ", ".join(p.name for p in self.paths()) or "none"
            raise WildwalkError(f"checkpoint {path} does not exist (checkpoints in {self.directory}: {have})")
        try:
            return serialization.msgpack_restore(path.read_bytes()), path
        except Exception as exc:  # noqa: BLE001 — any damage is this one file's
            raise WildwalkError(f"checkpoint {path} is unreadable: {type(exc).__name__}: {exc}") from exc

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


def checkpoint_env_steps(folder: str | os.PathLike) -> list[tuple[int, str]]:
    """(env steps, file name) of each checkpoint in ``folder`` (RUN/checkpoints), oldest first; none if the folder
    does not exist (it is not created: this only reads). The file name counts SGD steps; what a learning result is
    judged at is env steps, which only the checkpoint's counters hold."""
    if not Path(folder).is_dir():
        return []
    directory = CheckpointDir(folder, keep=0)
    out = []
    for path in directory.paths():
        state, _ = directory.load(path.name)
        out.append((int(state["counters"]["env_steps"]), path.name))
    return out


def first_past_each_multiple(found: list[tuple[int, str]], every: int, total: int) -> list[tuple[int, str]]:
    """The checkpoints to evaluate: for each multiple k·``every`` up to ``total``, the first checkpoint at or past
    it and before the next multiple (``found``: (env steps, name), oldest first). ``wildwalk train
    --checkpoint-every-steps`` writes one just past each multiple; checkpoints written by time (a resumed run, or
    one under load) are skipped, so every agent and seed is evaluated at the same env steps whatever the machine's
    speed. A multiple with no checkpoint in its bucket (a run stopped early) is left out, not filled from the
    next one."""
    points = []
    for k in range(1, total // every + 1):
        hit = next(((s, name) for s, name in found if k * every <= s < (k + 1) * every), None)
        if hit is not None:
            points.append(hit)
    return points
