"""A gateway backend that only stores: episodes to an :class:`~wildwalk.replay.EpisodeStore`, fixed weights out.

For measuring the gateway itself (``bench.py``: episodes/s and MB/s into durable replay, with no learner competing
for the CPU) and for testing what the gateway accepts and refuses without building a learner.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

from wildwalk.distributed.validation import EpisodeSpec
from wildwalk.replay import EpisodeStore
from wildwalk.types import Episode


class StoreBackend:
    def __init__(self, directory: str | Path, spec: EpisodeSpec, weights: tuple[int, Any] = (0, {}),
                 config_json: str = "{}", compress: bool = True):
        self.store = EpisodeStore(directory, compress=compress)
        self.spec = spec
        self.weights = weights
        self._config_json = config_json
        self._lock = threading.Lock()
        self.env_steps = 0
        self.episodes = 0

    def insert_episode(self, episode: Episode) -> None:
        self.store.write(episode)
        with self._lock:
            self.env_steps += len(episode)
            self.episodes += 1

    def get_weights(self) -> tuple[int, Any]:
        return self.weights

    def config_json(self) -> str:
        return self._config_json

    def counters(self) -> tuple[int, int]:
        return self.env_steps, 0
