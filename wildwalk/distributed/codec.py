"""What crosses the wire besides protobuf framing: episode bytes, weight bytes, and their chunking.

Episodes travel as the exact bytes :func:`wildwalk.replay.encode_episode` writes to disk (a robot's spool file is
sent as it is), so the learner checks one format, and weights as flax msgpack of the ``{"encoder", "policy"}``
NumPy tree, which — unlike pickle — cannot execute code when a robot loads it.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterator
from typing import Any

import numpy as np
from flax import serialization

CHUNK_BYTES = 1 << 20  # 1 MiB: well under gRPC's 4 MiB message limit, few messages per episode


def sha256(data: bytes) -> bytes:
    return hashlib.sha256(data).digest()


def chunks(data: bytes, size: int = CHUNK_BYTES) -> Iterator[bytes]:
    """``data`` in pieces of at most ``size`` bytes (one empty piece for empty data)."""
    view = memoryview(data)
    if not data:
        yield b""
    for start in range(0, len(data), size):
        yield bytes(view[start:start + size])


def encode_weights(params: Any) -> bytes:
    return serialization.msgpack_serialize(_to_numpy(params))


def decode_weights(data: bytes) -> Any:
    return serialization.msgpack_restore(data)


def _to_numpy(tree: Any) -> Any:
    if isinstance(tree, dict):
        return {k: _to_numpy(v) for k, v in tree.items()}
    return np.asarray(tree)
