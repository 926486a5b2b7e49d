"""The robot side of the gateway: a spool on the robot's disk, an uploader that drains it oldest first with
exponential backoff, a weights source that keeps the last weights when the learner is away, and heartbeats.

Why a spool: the robot must never wait for the network (a robot standing still mid-walk falls) and nothing it
collected may be lost, so every finished episode goes to the robot's own disk first — atomically, with the same
:class:`~wildwalk.replay.EpisodeStore` the learner uses — and a spool file is deleted only after the learner has
acknowledged that the episode is durably on *its* disk. Crash anywhere and the worst case is an upload repeated,
which the learner stores once (uploads are idempotent by episode id).

Why two layers of backoff: gRPC's channel already reconnects with exponential backoff (configured below); the
uploader's own :class:`Backoff` spaces out *attempts* so a robot whose learner is gone for an hour sends a handful
of calls, not thousands. Refusals that retrying cannot fix (a garbled, oversized or wrong-shaped episode) move the
file to ``spool/rejected/`` — kept, never deleted, never blocking the episodes behind it.
"""

from __future__ import annotations

import json
import logging
import os
import random
import threading
import time
from pathlib import Path
from typing import Any

import grpc
import numpy as np

from wildwalk.distributed import codec
from wildwalk.distributed.gateway import gateway_pb2 as pb
from wildwalk.distributed.gateway import gateway_pb2_grpc as pb_grpc
from wildwalk.replay.durable import atomic_write, fsync_dir
from wildwalk.replay.store import EpisodeStore
from wildwalk.types import Episode

log = logging.getLogger(__name__)

# Refusals that a retry cannot fix: the episode itself is wrong.
PERMANENT = {grpc.StatusCode.INVALID_ARGUMENT, grpc.StatusCode.RESOURCE_EXHAUSTED,
             grpc.StatusCode.FAILED_PRECONDITION}


class GatewayError(Exception):
    """A gateway call failed; ``code`` is the gRPC status, the message the learner's explanation."""

    def __init__(self, code: grpc.StatusCode, message: str):
        super().__init__(f"{code.name}: {message}")
        self.code, self.message = code, message

    @property
    def permanent(self) -> bool:
        return self.code in PERMANENT


class Backoff:
    """Exponential backoff with full jitter: after the n-th failure in a row wait U(0, min(cap, base·2^n))."""

    def __init__(self, base_s: float = 0.2, cap_s: float = 30.0, seed: int | None = None):
        self.base_s, self.cap_s = base_s, cap_s
        self.failures = 0
        self._rng = random.Random(seed)
        self.next_try = 0.0  # monotonic time before which no attempt is made

    def failed(self) -> float:
        delay = self._rng.uniform(0, min(self.cap_s, self.base_s * 2 ** self.failures))
        self.failures += 1
        self.next_try = time.monotonic() + delay
        return delay

    def succeeded(self) -> None:
        self.failures, self.next_try = 0, 0.0

    @property
    def ready(self) -> bool:
        return time.monotonic() >= self.next_try


# ---------------------------------------------------------------------------------------------------- the link
class GatewayClient:
    """One TLS channel to the learner, the robot's token on every call, a deadline on every call."""

    def __init__(self, server: str, token: str, ca_cert: bytes, server_name: str | None = None,
                 timeout_s: float = 30.0, max_reconnect_s: float = 10.0):
        self.server, self.timeout_s = server, timeout_s
        credentials = grpc.composite_channel_credentials(
            grpc.ssl_channel_credentials(root_certificates=ca_cert), grpc.access_token_call_credentials(token))
        options = [("grpc.max_receive_message_length", 64 << 20), ("grpc.max_send_message_length", 8 << 20),
                   ("grpc.initial_reconnect_backoff_ms", 200),
                   ("grpc.max_reconnect_backoff_ms", int(max_reconnect_s * 1000))]
        if server_name:
            options.append(("grpc.ssl_target_name_override", server_name))
        self._channel = grpc.secure_channel(server, credentials, options=options)
        self._stub = pb_grpc.GatewayStub(self._channel)

    def close(self) -> None:
        self._channel.close()

    def _call(self, fn, *args, timeout: float | None = None):
        try:
            return fn(*args, timeout=timeout or self.timeout_s)
        except grpc.RpcError as exc:
            raise GatewayError(exc.code(), exc.details() or "") from None

    def upload(self, data: bytes, episode_id: str, timeout: float | None = None) -> pb.UploadReply:
        digest = codec.sha256(data)

        def requests():
            for i, piece in enumerate(codec.chunks(data)):
                yield pb.EpisodeChunk(episode_id=episode_id, total_bytes=len(data),
                                      sha256=digest if i == 0 else b"", data=piece)

        return self._call(self._stub.UploadEpisode, requests(), timeout=timeout)

    def fetch_weights(self, have_version: int = -1, timeout: float | None = None) -> tuple[int, Any] | None:
        """(version, params), or None when ``have_version`` is already the newest."""
        def fetch(request, timeout):
            return list(self._stub.FetchWeights(request, timeout=timeout))

        pieces = self._call(fetch, pb.WeightsRequest(have_version=have_version), timeout=timeout)
        if not pieces:
            return None
        data = b"".join(p.data for p in pieces)
        if len(data) != pieces[0].total_bytes:
            raise GatewayError(grpc.StatusCode.DATA_LOSS, "weights stream ended early")
        return int(pieces[0].version), codec.decode_weights(data)

    def heartbeat(self, timeout: float | None = None, **fields) -> pb.HeartbeatReply:
        return self._call(self._stub.Heartbeat, pb.HeartbeatRequest(**fields), timeout=timeout)

    def run_config(self, timeout: float | None = None) -> str:
        return self._call(self._stub.GetRunConfig, pb.RunConfigRequest(), timeout=timeout).config_json


# ---------------------------------------------------------------------------------------------------- the spool
class Spool:
    """Episodes waiting for the learner, one durable file each, oldest first.

    What the robot has finished is, at every instant and across any crash, ``pending/`` plus ``uploaded.jsonl``
    (plus ``rejected/``): an episode enters ``pending/`` by an atomic rename when it ends, and after the learner's
    acknowledgement its id is appended (fsynced) to ``uploaded.jsonl`` *before* its file is deleted, so no moment
    exists at which a finished episode is in neither. :meth:`finished_ids` is that report.
    """

    def __init__(self, directory: str | os.PathLike, compress: bool = True):
        self.directory = Path(directory)
        self.store = EpisodeStore(self.directory / "pending", compress=compress)
        self.rejected_dir = self.directory / "rejected"
        self.rejected_dir.mkdir(parents=True, exist_ok=True)
        self.uploaded_log = self.directory / "uploaded.jsonl"

    def put(self, episode: Episode) -> Path:
        return self.store.write(episode)

    def pending(self) -> list[Path]:
        return self.store.paths()

    def __len__(self) -> int:
        return len(self.store)

    @staticmethod
    def episode_id(path: Path) -> str:
        with np.load(path, allow_pickle=False) as z:
            return str(json.loads(z["info"].tobytes().decode())["episode_id"])

    def done(self, path: Path, episode_id: str) -> None:
        """The learner acknowledged ``episode_id``: record it, then delete its file."""
        with open(self.uploaded_log, "a") as f:
            f.write(json.dumps({"episode_id": episode_id, "time": time.time()}) + "\n")
            f.flush()
            os.fsync(f.fileno())
        path.unlink(missing_ok=True)
        fsync_dir(path.parent)

    def uploaded_ids(self) -> list[str]:
        if not self.uploaded_log.exists():
            return []
        ids = []
        for line in self.uploaded_log.read_text().splitlines():
            try:
                ids.append(json.loads(line)["episode_id"])
            except (json.JSONDecodeError, KeyError):
                continue  # a line cut short by a crash: its file is still pending, so it is counted there
        return ids

    def finished_ids(self, include_rejected: bool = True) -> set[str]:
        """Every episode this robot finished: acknowledged by the learner, waiting, or (if asked) refused."""
        ids = set(self.uploaded_ids())
        folders = [self.store.paths()] + ([sorted(self.rejected_dir.glob("ep-*.npz"))] if include_rejected else [])
        for paths in folders:
            for path in paths:
                try:
                    ids.add(self.episode_id(path))
                except Exception:  # noqa: BLE001 — unreadable: kept aside by the uploader, has no id to report
                    continue
        return ids

    def reject(self, path: Path, reason: str) -> Path:
        target = self.rejected_dir / path.name
        os.replace(path, target)
        (self.rejected_dir / f"{path.name}.reason.txt").write_text(reason + "\n")
        fsync_dir(self.rejected_dir)
        fsync_dir(path.parent)
        return target


class Uploader:
    """Drains a spool into the gateway: oldest first, one at a time, backing off while the learner is away."""

    def __init__(self, client: GatewayClient, spool: Spool, backoff: Backoff | None = None):
        self.client, self.spool = client, spool
        self.backoff = backoff or Backoff()
        self.uploaded: list[str] = []  # episode ids acknowledged by the learner, in order
        self.duplicates = 0
        self.rejected: list[tuple[str, str]] = []  # (episode id, reason)
        self.last_error: GatewayError | None = None
        self.learner_env_steps = 0  # the learner's env-step count in its last reply
        self._wake = threading.Event()

    def wake(self) -> None:
        """A new episode is spooled: try now unless backing off."""
        self._wake.set()

    def step(self) -> bool:
        """Try to upload the oldest spooled episode. True if the spool shrank."""
        pending = self.spool.pending()
        if not pending:
            return False
        path = pending[0]
        try:
            episode_id = self.spool.episode_id(path)
        except Exception as exc:  # noqa: BLE001 — a damaged spool file is kept aside, not retried forever
            self.rejected.append((path.name, f"unreadable spool file: {exc}"))
            self.spool.reject(path, f"unreadable spool file: {exc}")
            return True
        try:
            reply = self.client.upload(path.read_bytes(), episode_id)
        except GatewayError as exc:
            self.last_error = exc
            if exc.permanent:
                log.error("learner refused episode %s for good (%s); kept in %s", episode_id, exc,
                          self.spool.rejected_dir)
                self.rejected.append((episode_id, str(exc)))
                self.spool.reject(path, str(exc))
                return True
            delay = self.backoff.failed()
            log.warning("upload of %s failed (%s); next try in %.1f s", episode_id, exc, delay)
            return False
        self.backoff.succeeded()
        self.last_error = None
        self.duplicates += int(reply.duplicate)
        self.learner_env_steps = max(self.learner_env_steps, int(reply.env_steps))
        self.uploaded.append(episode_id)
        self.spool.done(path, episode_id)
        return True

    def run(self, stop: threading.Event, drain_on_stop_s: float = 0.0) -> None:
        """Upload until ``stop``; then keep draining for up to ``drain_on_stop_s`` seconds."""
        while not stop.is_set():
            if self.backoff.ready and self.step():
                continue
            wait = max(0.05, self.backoff.next_try - time.monotonic()) if not self.backoff.ready else 1.0
            self._wake.wait(min(wait, 1.0))
            self._wake.clear()
        deadline = time.monotonic() + drain_on_stop_s
        while time.monotonic() < deadline and self.spool.pending():
            if not (self.backoff.ready and self.step()):
                time.sleep(0.05)


# ---------------------------------------------------------------------------------------------------- weights
class RemoteWeights:
    """The actor's weights source on a robot: the learner's newest weights when it can be reached, otherwise the
    last ones it had (also across a robot restart: they are cached on disk). Never blocks longer than
    ``timeout_s``, and while backing off does not try at all — the robot never waits for the learner."""

    def __init__(self, client: GatewayClient, cache_path: str | os.PathLike | None = None, timeout_s: float = 5.0,
                 backoff: Backoff | None = None):
        self.client, self.timeout_s = client, timeout_s
        self.cache_path = Path(cache_path) if cache_path is not None else None
        self.backoff = backoff or Backoff()
        self._current: tuple[int, Any] | None = None
        if self.cache_path is not None and self.cache_path.exists():
            try:
                blob = codec.decode_weights(self.cache_path.read_bytes())
                self._current = (int(blob["version"]), blob["params"])
            except Exception as exc:  # noqa: BLE001 — a damaged cache is only a missed shortcut
                log.warning("ignoring damaged weights cache %s: %s", self.cache_path, exc)

    @property
    def version(self) -> int:
        return -1 if self._current is None else self._current[0]

    def refresh(self, timeout_s: float | None = None) -> bool:
        """Ask the learner for newer weights; True if new ones arrived."""
        try:
            got = self.client.fetch_weights(self.version, timeout=timeout_s or self.timeout_s)
        except GatewayError as exc:
            self.backoff.failed()
            log.info("weights fetch failed (%s); acting on version %d", exc, self.version)
            return False
        self.backoff.succeeded()
        if got is None:
            return False
        self._current = got
        if self.cache_path is not None:
            atomic_write(self.cache_path, codec.encode_weights({"version": np.int64(got[0]), "params": got[1]}))
        return True

    def wait_for_first(self, timeout_s: float) -> None:
        """A robot with no weights at all cannot act: wait (bounded) for the first ones."""
        deadline = time.monotonic() + timeout_s
        while self._current is None:
            if time.monotonic() > deadline:
                raise TimeoutError(f"no policy weights from {self.client.server} within {timeout_s:.0f} s")
            if not self.refresh(timeout_s=min(self.timeout_s, max(0.1, deadline - time.monotonic()))):
                time.sleep(min(1.0, max(0.05, self.backoff.next_try - time.monotonic())))

    def get_weights(self) -> tuple[int, Any]:
        if self.backoff.ready:
            self.refresh()
        if self._current is None:
            raise RuntimeError("no weights yet: call wait_for_first() before acting")
        return self._current
