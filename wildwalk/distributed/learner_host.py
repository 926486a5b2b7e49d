"""``wildwalk serve``'s learner: the one-machine runner with no local actors, fed through the robot gateway.

Nothing here re-implements training: :class:`~wildwalk.training.inline.InlineRunner` (with ``local_actors=0``)
already owns the durable episode store, replay, the rate limiter, the learner, checkpoints, metrics and resume;
this module only adapts it to the gateway's :class:`~wildwalk.distributed.server.LearnerBackend` and orders
start-up and shut-down so that no acknowledged episode can be lost: the gateway stops taking uploads *before* the
runner takes its last checkpoint and closes its logs.
"""

from __future__ import annotations

import logging
import threading
from pathlib import Path
from typing import Any

from wildwalk.config import RunConfig
from wildwalk.distributed.auth import ServerTLS, TokenFile
from wildwalk.distributed.robots import RobotRegistry
from wildwalk.distributed.server import (DEFAULT_HOST, BackendClosed, DEFAULT_MAX_EPISODE_BYTES, DEFAULT_PORT, GatewayServer,
                                         known_episode_ids)
from wildwalk.distributed.validation import EpisodeSpec
from wildwalk.types import Episode

log = logging.getLogger(__name__)


class RunnerBackend:
    """An :class:`InlineRunner` seen through the gateway's narrow backend interface."""

    def __init__(self, runner):
        self.runner = runner
        self.spec = EpisodeSpec.for_run(runner.config, runner.agent.observation_space, runner.agent.action_space)
        self._config_json = runner.config.to_json()
        self._closed = threading.Event()

    def insert_episode(self, episode: Episode) -> None:
        from wildwalk.training.inline import RunnerClosed

        if self._closed.is_set():
            raise BackendClosed("the learner is shutting down")
        try:
            self.runner.insert_episode(episode)  # RunnerClosed is raised before anything is written
        except RunnerClosed as exc:
            raise BackendClosed(str(exc)) from None

    def get_weights(self) -> tuple[int, Any]:
        return self.runner.weights.get_weights()

    def config_json(self) -> str:
        return self._config_json

    def counters(self) -> tuple[int, int]:
        return self.runner.limiter.env_steps, self.runner.limiter.sgd_steps

    def close(self) -> None:
        self._closed.set()


class GatewayLearner:
    """Learner + replay + gateway on one host."""

    def __init__(self, config: RunConfig, run_dir: str | Path, tls: ServerTLS, tokens_file: str | Path,
                 host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, resume: bool = False, quiet: bool = True,
                 max_episode_bytes: int = DEFAULT_MAX_EPISODE_BYTES, robot_timeout_s: float = 15.0):
        from wildwalk.training.inline import InlineRunner  # JAX loads only now

        self.runner = InlineRunner(config, run_dir, resume=resume, quiet=quiet, local_actors=0)
        self.backend = RunnerBackend(self.runner)
        tokens = TokenFile(tokens_file)
        registry = RobotRegistry(Path(run_dir) / "robots.jsonl", timeout_s=robot_timeout_s)
        self.gateway = GatewayServer(self.backend, tls, tokens, registry, host=host, port=port,
                                     known_ids=known_episode_ids(self.runner.store.paths()),
                                     max_episode_bytes=max_episode_bytes)
        self._shutdown_lock = threading.Lock()
        self._shut = False

    @property
    def address(self) -> str:
        return self.gateway.address

    def run(self) -> dict[str, Any]:
        """Serve and learn until the run's step target or :meth:`shutdown`; returns the runner's summary."""
        self.gateway.start()
        try:
            return self.runner.run()
        finally:
            self._stop_gateway()

    def _stop_gateway(self) -> None:
        with self._shutdown_lock:
            if self._shut:
                return
            self._shut = True
        self.gateway.stop(grace=5.0)  # uploads in flight finish (and are acknowledged) first
        self.backend.close()

    def shutdown(self) -> None:
        """Stop taking episodes, then stop the learner (it checkpoints). Safe from a signal handler or thread."""
        self._stop_gateway()
        self.runner.stop()
