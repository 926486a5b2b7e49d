"""The learner side of the robot gateway: a gRPC service over TLS that robots dial out to.

It knows the learner only through a narrow :class:`LearnerBackend` — store an episode durably, hand out the
newest weights, say the run's config and counters — so the same gateway serves ``wildwalk serve`` (the inline
runner with no local actors), a Ray learner, or a benchmark's bare episode store.

Every call authenticates first (a per-robot bearer token, :class:`~wildwalk.distributed.auth.TokenFile`); the
robot's name comes from its token, never from what it says, so one robot cannot upload as another. An upload is
acknowledged only after ``backend.insert_episode`` returned — i.e. after the episode file is fsynced and renamed —
and each episode id is stored at most once per robot, also when a robot retries an upload whose acknowledgement it
lost, or two retries race. A robot's word is not trusted for what only the learner may decide: who sent the
episode (its token says), and whether it is an evaluation episode (never, from a robot). Everything refused is refused with a gRPC status whose details say why, and is logged with the
robot's name; a refused call never stops the server from serving the others.
"""

from __future__ import annotations

import io
import json
import logging
import math
import threading
import time
import zipfile
from collections.abc import Iterable
from concurrent import futures
from pathlib import Path
from typing import Any, Protocol

import grpc
import numpy as np

from wildwalk.distributed import codec
from wildwalk.distributed.auth import ServerTLS, TokenFile
from wildwalk.distributed.gateway import gateway_pb2 as pb
from wildwalk.distributed.gateway import gateway_pb2_grpc as pb_grpc
from wildwalk.distributed.robots import RobotRegistry
from wildwalk.distributed.validation import EpisodeRejected, EpisodeSpec
from wildwalk.replay.durable import WriteFailed
from wildwalk.replay.store import decode_episode
from wildwalk.types import Episode

log = logging.getLogger(__name__)

DEFAULT_HOST = "127.0.0.1"  # loopback unless told otherwise: nothing listens on every interface unasked
DEFAULT_PORT = 50051
DEFAULT_MAX_EPISODE_BYTES = 256 << 20  # encoded (compressed) size: a long vision episode is tens of MB
MAX_EPISODE_ID = 128
MAX_HEARTBEAT_TEXT = 128  # characters of a heartbeat's location and state: each heartbeat is a line in robots.jsonl
GRPC_MESSAGE_BYTES = 4 << 20


class BackendClosed(Exception):
    """The backend takes no more episodes (the learner is stopping); nothing was written. The robot is told
    UNAVAILABLE, keeps the episode in its spool and sends it again to the restarted learner."""


class LearnerBackend(Protocol):
    """What the gateway needs from a learner."""

    spec: EpisodeSpec

    def insert_episode(self, episode: Episode) -> None:
        """Store durably (returns only once the episode is on disk), then hand to replay."""

    def get_weights(self) -> tuple[int, Any]: ...

    def config_json(self) -> str: ...

    def counters(self) -> tuple[int, int]:
        """(env steps, sgd steps)."""


def known_episode_ids(paths: Iterable[Path]) -> set[tuple[str, str]]:
    """The (robot, episode id) pairs already stored in ``paths`` (episode files). Keyed by the robot too because an
    id is the robot's choice: one robot must not be able to make the learner drop another's episode by reusing
    its id. Reads only each file's small ``info`` member (an ``.npz`` is a zip: members load lazily), so this is
    fast even for a long run; a damaged file is skipped — the runner warns about it when it rebuilds replay."""
    ids = set()
    for path in paths:
        try:
            with np.load(path, allow_pickle=False) as z:
                info = json.loads(z["info"].tobytes().decode())
            episode_id, robot = info.get("episode_id"), info.get("robot") or info.get("actor")
        except Exception:  # noqa: BLE001 — damaged file: not an id we hold
            continue
        if episode_id:
            ids.add((str(robot), str(episode_id)))
    return ids


class _Refused(Exception):
    def __init__(self, code: grpc.StatusCode, message: str):
        super().__init__(message)
        self.code, self.message = code, message


class GatewayServicer(pb_grpc.GatewayServicer):
    def __init__(self, backend: LearnerBackend, tokens: TokenFile, registry: RobotRegistry,
                 known_ids: Iterable[tuple[str, str]] = (), max_episode_bytes: int = DEFAULT_MAX_EPISODE_BYTES):
        self.backend, self.tokens, self.registry = backend, tokens, registry
        if isinstance(max_episode_bytes, bool) or not isinstance(max_episode_bytes, int | float) \
                or not math.isfinite(max_episode_bytes) or max_episode_bytes < 1:
            raise ValueError(f"max_episode_bytes must be a positive finite number, got {max_episode_bytes!r}")
        self.max_episode_bytes = int(max_episode_bytes)
        self.max_decoded_bytes = 8 * self.max_episode_bytes  # zip-bomb guard: what the arrays may inflate to
        self._stored: set[tuple[str, str]] = set(known_ids)  # (robot from its token, episode id)
        self._id_locks: dict[tuple[str, str], threading.Lock] = {}
        self._lock = threading.Lock()
        self._weights_cache: tuple[int, bytes] | None = None
        self.refusals: dict[str, int] = {}  # status code name -> count (for status displays and tests)

    # ------------------------------------------------------------------ helpers
    def _refuse(self, context: grpc.ServicerContext, robot: str | None, code: grpc.StatusCode, message: str):
        with self._lock:
            self.refusals[code.name] = self.refusals.get(code.name, 0) + 1
        log.warning("gateway refused a call from %s (%s): %s", robot or f"peer {context.peer()}", code.name,
                    message)
        context.abort(code, message)

    def _authenticate(self, context: grpc.ServicerContext) -> str:
        metadata = dict(context.invocation_metadata())
        header = metadata.get("authorization", "")
        if not header.startswith("Bearer ") or not header[7:].strip():
            self._refuse(context, None, grpc.StatusCode.UNAUTHENTICATED,
                         "no robot token sent: start the robot with --token-file (a token this learner issued)")
        robot = self.tokens.robot_for(header[7:].strip())
        if robot is None:
            self._refuse(context, None, grpc.StatusCode.UNAUTHENTICATED,
                         "robot token not accepted: it is unknown to this learner or was revoked")
        return robot

    # ------------------------------------------------------------------ RPCs
    def UploadEpisode(self, request_iterator, context):
        robot = self._authenticate(context)
        try:
            episode_id, data = self._receive(robot, request_iterator)
            if (robot, episode_id) in self._stored:
                return self._ack(episode_id, duplicate=True)
            episode = self._decode(episode_id, data)
            episode.info["actor"] = robot  # who sent it is who its token says, whatever the file claims
            episode.info["robot"] = robot
            # Only the learner's own evaluator makes evaluation episodes: a robot's claim would put its episodes
            # in the evaluation curves and keep them out of the step count.
            if episode.info.pop("eval", False):
                episode.info["claimed_eval"] = True
            return self._store_once(robot, episode_id, episode)
        except _Refused as exc:
            self._refuse(context, robot, exc.code, exc.message)

    def _receive(self, robot: str, request_iterator) -> tuple[str, bytes]:
        first = next(request_iterator, None)
        if first is None:
            raise _Refused(grpc.StatusCode.INVALID_ARGUMENT, "empty upload: no chunk received")
        episode_id, total = first.episode_id, int(first.total_bytes)
        if not episode_id or len(episode_id) > MAX_EPISODE_ID:
            raise _Refused(grpc.StatusCode.INVALID_ARGUMENT,
                           f"episode_id must be 1-{MAX_EPISODE_ID} characters, got {len(episode_id)}")
        if total > self.max_episode_bytes:
            raise _Refused(grpc.StatusCode.RESOURCE_EXHAUSTED,
                           f"episode {episode_id} is {total:,} bytes, over this learner's limit of "
                           f"{self.max_episode_bytes:,} bytes")
        if (robot, episode_id) in self._stored:
            return episode_id, b""  # already stored: no need to read the rest
        digest = first.sha256
        buf = bytearray(first.data)
        for chunk in request_iterator:
            if chunk.episode_id and chunk.episode_id != episode_id:
                raise _Refused(grpc.StatusCode.INVALID_ARGUMENT,
                               f"garbled upload: chunk for {chunk.episode_id!r} inside the upload of {episode_id!r}")
            buf += chunk.data
            if len(buf) > min(total, self.max_episode_bytes):
                raise _Refused(grpc.StatusCode.RESOURCE_EXHAUSTED if len(buf) > self.max_episode_bytes
                               else grpc.StatusCode.INVALID_ARGUMENT,
                               f"episode {episode_id}: received more than the {total:,} bytes announced "
                               f"(limit {self.max_episode_bytes:,})")
        if len(buf) != total:
            raise _Refused(grpc.StatusCode.INVALID_ARGUMENT,
                           f"garbled upload: episode {episode_id} announced {total:,} bytes, {len(buf):,} arrived")
        data = bytes(buf)
        if codec.sha256(data) != digest:
            raise _Refused(grpc.StatusCode.INVALID_ARGUMENT,
                           f"garbled upload: episode {episode_id} does not match its SHA-256")
        return episode_id, data

    def _decode(self, episode_id: str, data: bytes) -> Episode:
        try:
            inflated = sum(info.file_size for info in zipfile.ZipFile(io.BytesIO(data)).infolist())
        except Exception as exc:  # noqa: BLE001 — anything unreadable is a garbled upload
            raise _Refused(grpc.StatusCode.INVALID_ARGUMENT,
                           f"garbled upload: episode {episode_id} is not an encoded episode ({exc})") from None
        if inflated > self.max_decoded_bytes:
            raise _Refused(grpc.StatusCode.RESOURCE_EXHAUSTED,
                           f"episode {episode_id} inflates to {inflated:,} bytes, over the limit of "
                           f"{self.max_decoded_bytes:,}")
        try:
            episode = decode_episode(data)
        except Exception as exc:  # noqa: BLE001
            raise _Refused(grpc.StatusCode.INVALID_ARGUMENT,
                           f"garbled upload: episode {episode_id} cannot be decoded ({type(exc).__name__}: {exc})"
                           ) from None
        claimed = episode.info.get("episode_id")
        if claimed not in (None, episode_id):
            raise _Refused(grpc.StatusCode.INVALID_ARGUMENT,
                           f"episode rejected: uploaded as {episode_id!r} but its info says {claimed!r}")
        episode.info["episode_id"] = episode_id
        try:
            self.backend.spec.check(episode)
        except EpisodeRejected as exc:
            raise _Refused(grpc.StatusCode.INVALID_ARGUMENT, f"episode {episode_id} rejected: {exc}") from None
        return episode

    def _store_once(self, robot: str, episode_id: str, episode: Episode):
        key = (robot, episode_id)
        with self._lock:
            id_lock = self._id_locks.setdefault(key, threading.Lock())
        with id_lock:  # a racing retry of the same id waits here, then finds it stored
            try:
                if key in self._stored:
                    return self._ack(episode_id, duplicate=True)
                # The backend raises only before anything is written (it validates, then stores, then counts), so
                # each refusal below leaves nothing behind, and only a transient one tells the robot to retry.
                try:
                    self.backend.insert_episode(episode)  # durable when it returns
                except BackendClosed as exc:
                    raise _Refused(grpc.StatusCode.UNAVAILABLE, f"episode {episode_id} not taken: {exc}") from None
                except WriteFailed as exc:
                    raise _Refused(grpc.StatusCode.UNAVAILABLE,
                                   f"episode {episode_id} not stored, try later: {exc}") from None
                except ValueError as exc:  # EpisodeRejected, or the store's own check
                    raise _Refused(grpc.StatusCode.INVALID_ARGUMENT, f"episode {episode_id} rejected: {exc}") from None
                with self._lock:
                    self._stored.add(key)
            finally:
                with self._lock:
                    self._id_locks.pop(key, None)
        self.registry.episode_received(robot)
        log.info("stored episode %s from %s (%d steps)", episode_id, robot, len(episode))
        return self._ack(episode_id, duplicate=False)

    def _ack(self, episode_id: str, duplicate: bool):
        env_steps, _ = self.backend.counters()
        return pb.UploadReply(episode_id=episode_id, duplicate=duplicate, env_steps=env_steps)

    def FetchWeights(self, request, context):
        self._authenticate(context)
        version, params = self.backend.get_weights()
        if version == request.have_version:
            return
        with self._lock:
            cached = self._weights_cache
        if cached is None or cached[0] != version:
            cached = (version, codec.encode_weights(params))
            with self._lock:
                self._weights_cache = cached
        data = cached[1]
        for piece in codec.chunks(data):
            yield pb.WeightsChunk(version=version, total_bytes=len(data), data=piece)

    def Heartbeat(self, request, context):
        robot = self._authenticate(context)
        for name in ("location", "state"):
            text = getattr(request, name)
            if len(text) > MAX_HEARTBEAT_TEXT:
                self._refuse(context, robot, grpc.StatusCode.INVALID_ARGUMENT,
                             f"heartbeat field {name!r} is {len(text):,} characters, over the limit of "
                             f"{MAX_HEARTBEAT_TEXT}")
        if not math.isfinite(request.uptime_s):
            self._refuse(context, robot, grpc.StatusCode.INVALID_ARGUMENT,
                         f"heartbeat field 'uptime_s' must be finite, got {request.uptime_s}")
        self.registry.heartbeat(robot, location=request.location, uptime_s=request.uptime_s,
                                episodes_finished=request.episodes_finished,
                                spool_episodes=request.spool_episodes, policy_version=request.policy_version,
                                state=request.state)
        env_steps, sgd_steps = self.backend.counters()
        # The newest version handed out so far: asking the learner could wait for a gradient step (its lock),
        # and a heartbeat must answer at once.
        with self._lock:
            version = self._weights_cache[0] if self._weights_cache is not None else -1
        return pb.HeartbeatReply(server_time=time.time(), latest_version=version, env_steps=env_steps,
                                 sgd_steps=sgd_steps)

    def GetRunConfig(self, request, context):
        self._authenticate(context)
        return pb.RunConfigReply(config_json=self.backend.config_json())


class GatewayServer:
    """The gRPC server around a :class:`GatewayServicer`: TLS always, loopback unless ``host`` says otherwise."""

    def __init__(self, backend: LearnerBackend, tls: ServerTLS, tokens: TokenFile, registry: RobotRegistry,
                 host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, known_ids: Iterable[str] = (),
                 max_episode_bytes: int = DEFAULT_MAX_EPISODE_BYTES, max_workers: int = 8):
        self.servicer = GatewayServicer(backend, tokens, registry, known_ids, max_episode_bytes)
        self.registry = registry
        self._server = grpc.server(
            futures.ThreadPoolExecutor(max_workers=max_workers, thread_name_prefix="gateway"),
            options=[("grpc.max_receive_message_length", GRPC_MESSAGE_BYTES),
                     ("grpc.max_send_message_length", GRPC_MESSAGE_BYTES)],
            maximum_concurrent_rpcs=4 * max_workers,
        )
        pb_grpc.add_GatewayServicer_to_server(self.servicer, self._server)
        credentials = grpc.ssl_server_credentials([(tls.key, tls.cert)])
        address = f"[{host}]:{port}" if ":" in host else f"{host}:{port}"
        self.port = self._server.add_secure_port(address, credentials)
        if self.port == 0:
            raise OSError(f"gateway: cannot listen on {address}")
        self.host = host

    @property
    def address(self) -> str:
        return f"[{self.host}]:{self.port}" if ":" in self.host else f"{self.host}:{self.port}"

    def start(self) -> "GatewayServer":
        self._server.start()
        log.info("gateway listening on %s (TLS)", self.address)
        return self

    def stop(self, grace: float | None = 5.0) -> None:
        """Finish calls in flight (up to ``grace`` seconds), then refuse new ones."""
        self._server.stop(grace).wait()
        self.registry.close()
