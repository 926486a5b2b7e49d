"""The durable episode store: every episode ever collected, one file each, on disk before anyone acknowledges it.

Why one file per episode: a crash can then lose at most the episode being written, never an earlier one, and a
damaged file costs only itself. Why temp file → fsync → rename → fsync(directory): ``rename`` is atomic on POSIX,
so a reader sees either the whole episode or nothing, and the two fsyncs make both the bytes and the new name
survive a power cut, not just a process kill.

File format: an uncompressed or zlib-compressed ``.npz`` (numpy's zip of ``.npy`` arrays — readable without
wildwalk) with members ``obs.<key>``, ``actions``, ``rewards``, ``discounts``, ``info`` (UTF-8 JSON as bytes) and
``extra.<key>`` (per-step arrays not observed, e.g. the reward's inputs; absent in files written before them, which
read as an episode with no extras).
Names are ``ep-<sequence>-<random>.npz``: the zero-padded sequence number keeps the collection order when sorted,
the random suffix keeps two writers that picked the same number (another process) from overwriting each other.
"""

from __future__ import annotations

import io
import json
import logging
import os
import re
import threading
import uuid
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from wildwalk.replay.durable import atomic_write, fsync_dir
from wildwalk.types import Episode

log = logging.getLogger(__name__)

_NAME = re.compile(r"^ep-(\d{10})-([0-9a-f]{8})\.npz$")


class CorruptEpisodeWarning(UserWarning):
    """An episode file could not be read; it was skipped (the message names it)."""




def _json_default(value):
    """NumPy scalars and arrays in an episode's info become plain JSON numbers and lists."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"episode info value {value!r} of type {type(value).__name__} is not JSON-serialisable")


def encode_episode(episode: Episode, compress: bool = True) -> bytes:
    """The episode as ``.npz`` bytes (also what a network gateway would send). A pure codec: it casts actions,
    rewards and discounts to float32 without judging them — :meth:`EpisodeStore.write` validates first, so that no
    cast can hide what was wrong (``"nan"`` → NaN, ``1+1j`` → 1)."""
    arrays = {f"obs.{k}": np.asarray(v) for k, v in episode.observations.items()}
    arrays.update({f"extra.{k}": np.asarray(v) for k, v in episode.extras.items()})
    arrays["actions"] = np.asarray(episode.actions, np.float32)
    arrays["rewards"] = np.asarray(episode.rewards, np.float32)
    arrays["discounts"] = np.asarray(episode.discounts, np.float32)
    arrays["info"] = np.frombuffer(json.dumps(episode.info, sort_keys=True, default=_json_default).encode(),
                                   dtype=np.uint8)
    buf = io.BytesIO()
    (np.savez_compressed if compress else np.savez)(buf, **arrays)
    return buf.getvalue()


def decode_episode(data: bytes | Path | str) -> Episode:
    """Inverse of :func:`encode_episode`; raises ``ValueError`` when the content is inconsistent."""
    source = io.BytesIO(data) if isinstance(data, bytes) else data
    with np.load(source, allow_pickle=False) as z:
        names = set(z.files)
        missing = {"actions", "rewards", "discounts", "info"} - names
        if missing:
            raise ValueError(f"missing members {sorted(missing)}")
        obs = {n[len("obs."):]: z[n] for n in sorted(names) if n.startswith("obs.")}
        extras = {n[len("extra."):]: z[n] for n in sorted(names) if n.startswith("extra.")}
        episode = Episode(
            observations=obs,
            actions=z["actions"],
            rewards=z["rewards"],
            discounts=z["discounts"],
            info=json.loads(z["info"].tobytes().decode()),
            extras=extras,
        )
    validate_episode(episode)
    return episode


# dtype kinds an episode's arrays may have: real numbers (bool, signed, unsigned, float). Anything else — complex,
# strings, bytes, objects, dates — is refused, never cast: a cast turns "nan" into NaN and 1+1j into 1.
_NUMERIC_KINDS = frozenset("biuf")
_FLOAT32_MAX = float(np.finfo(np.float32).max)


def validate_episode(episode: Episode) -> None:
    """Raise ``ValueError`` naming the field unless the arrays have the shapes ``types.Episode`` documents and
    hold real numbers that survive being stored (actions, rewards and discounts as float32)."""
    if not isinstance(episode.info, dict):
        raise ValueError(f"info must be a dict, got {type(episode.info).__name__}")
    if not isinstance(episode.extras, dict):
        raise ValueError(f"extras must be a dict, got {type(episode.extras).__name__}")
    arrays = {"actions": episode.actions, "rewards": episode.rewards, "discounts": episode.discounts,
              **{f"observation {k!r}": v for k, v in episode.observations.items()},
              **{f"extra {k!r}": v for k, v in episode.extras.items()}}
    for name, value in arrays.items():
        if not isinstance(value, np.ndarray):
            raise ValueError(f"{name} must be a NumPy array, got {type(value).__name__}")
        if value.dtype.kind not in _NUMERIC_KINDS:
            raise ValueError(f"{name} has dtype {value.dtype}: only real numbers (bool, int, float) are accepted")
    t = len(episode)
    if episode.actions.ndim != 2:
        raise ValueError(f"actions must be (T, A), got shape {episode.actions.shape}")
    if episode.rewards.shape != (t,) or episode.discounts.shape != (t,):
        raise ValueError(
            f"rewards {episode.rewards.shape} / discounts {episode.discounts.shape} do not match T={t}"
        )
    if not episode.observations:
        raise ValueError("no observations")
    for key, value in episode.observations.items():
        if value.shape[:1] != (t + 1,):
            raise ValueError(f"observation {key!r} has {value.shape[:1]} entries, expected T+1={t + 1}")
    for key, value in episode.extras.items():
        if value.shape[:1] != (t,):
            raise ValueError(f"extra {key!r} has {value.shape[:1]} entries, expected one per step, T={t}")
    for name in ("actions", "rewards", "discounts"):  # stored as float32: a bigger value would become inf
        value = arrays[name]
        if value.dtype.kind == "f" and value.dtype.itemsize > 4 \
                and np.any(np.isfinite(value) & (np.abs(value) > _FLOAT32_MAX)):
            raise ValueError(f"{name} holds finite values beyond float32's range (they would be stored as inf)")


def check_finite(episode: Episode) -> None:
    """Raise ``ValueError`` naming the first array with a NaN or inf. Not part of :func:`validate_episode`: a
    robot's spool must keep what it collected, and an episode ended by a sensor fault (``info.invalid``) may hold
    the non-finite frame that ended it; what may be trained on must pass this."""
    arrays = {"actions": episode.actions, "rewards": episode.rewards, "discounts": episode.discounts,
              **{f"observation {k!r}": v for k, v in episode.observations.items()}}
    for name, value in arrays.items():
        if value.dtype.kind == "f" and not np.all(np.isfinite(value)):
            raise ValueError(f"{name} holds non-finite values (NaN or inf); an episode ended by a sensor fault "
                             "must carry info.invalid=true")


def episode_files(directory: str | os.PathLike) -> list[Path]:
    """The episode files of a directory in collection order, without creating or writing anything (to read another
    run's episodes)."""
    found = [(int(m.group(1)), path) for path in Path(directory).iterdir() if (m := _NAME.match(path.name))]
    return [path for _, path in sorted(found)]


def read_header(path: Path) -> tuple[int, dict]:
    """(number of steps, info) of one episode file, reading only its small members; raises on any damage."""
    with np.load(path, allow_pickle=False) as z:
        length = int(z["rewards"].shape[0])
        info = json.loads(z["info"].tobytes().decode())
    if not isinstance(info, dict):
        raise ValueError(f"info is a JSON {type(info).__name__}, not an object")
    return length, info


class EpisodeStore:
    """A directory of episode files. Thread-safe for writers in one process; safe for several processes."""

    def __init__(self, directory: str | os.PathLike, compress: bool = True):
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.compress = compress
        self._lock = threading.Lock()
        self._next_seq = max((s for s, _ in self._indexed()), default=-1) + 1

    def _indexed(self) -> list[tuple[int, Path]]:
        found = []
        for path in self.directory.iterdir():
            m = _NAME.match(path.name)
            if m:
                found.append((int(m.group(1)), path))
        found.sort()
        return found

    def paths(self) -> list[Path]:
        """Episode files in collection order (temp files of interrupted writes are not episodes)."""
        return episode_files(self.directory)

    def __len__(self) -> int:
        return len(self._indexed())

    def write(self, episode: Episode) -> Path:
        """Store ``episode`` durably and return its path. When this returns, the episode survives a crash.
        Raises ``ValueError`` (nothing written) for an episode :func:`validate_episode` refuses."""
        validate_episode(episode)
        data = encode_episode(episode, self.compress)
        with self._lock:
            seq = self._next_seq
            self._next_seq += 1
        final = self.directory / f"ep-{seq:010d}-{uuid.uuid4().hex[:8]}.npz"
        atomic_write(final, data)
        return final

    def load_all(self) -> Iterator[Episode]:
        """Every readable episode in collection order; each unreadable file is skipped with a warning naming it."""
        for path in self.paths():
            episode = self.load(path)
            if episode is not None:
                yield episode

    def headers(self) -> Iterator[tuple[Path, int, dict]]:
        """(path, number of steps, info) of every readable episode in collection order, reading only the small
        members of each file — so a resumed run can count a long history without loading its images."""
        for path in self.paths():
            try:
                length, info = read_header(path)
            except Exception as exc:  # noqa: BLE001
                self._warn(path, exc)
                continue
            yield path, length, info

    def _warn(self, path: Path, exc: BaseException) -> None:
        message = f"skipping corrupt episode file {path}: {type(exc).__name__}: {exc}"
        log.warning(message)
        warnings.warn(message, CorruptEpisodeWarning, stacklevel=3)

    def load(self, path: Path) -> Episode | None:
        """One episode, or ``None`` (with a :class:`CorruptEpisodeWarning` naming the file) if it is damaged."""
        try:
            episode = decode_episode(path)
        except Exception as exc:  # noqa: BLE001 — any damage (zip, npy header, JSON, shapes) means: skip it
            self._warn(path, exc)
            return None
        episode.info.setdefault("file", path.name)
        return episode
