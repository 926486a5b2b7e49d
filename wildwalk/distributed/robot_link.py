"""One robot away from the learner: its environment, its policy, and the link (spool, uploads, weights,
heartbeats) — what ``wildwalk actor`` runs.

The actor loop is the same :class:`wildwalk.actor.Actor` as in the one-machine runner: weights at each episode
start (here from :class:`~wildwalk.distributed.client.RemoteWeights`, which falls back to the last weights while
the learner is away), and each whole episode to a sink — here the robot's own spool, from which a background
:class:`~wildwalk.distributed.client.Uploader` sends it on. So the robot's 20 Hz loop never touches the network.

What the robot *reports having finished* — which the learner's ``episodes/`` must come to equal — is
:meth:`~wildwalk.distributed.client.Spool.finished_ids`: exact across any crash of robot or learner.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from pathlib import Path

import grpc

from wildwalk.actor import Actor
from wildwalk.builders import build_acting_policy, build_exploration, build_training_env
from wildwalk.config import RunConfig
from wildwalk.distributed.client import Backoff, GatewayClient, GatewayError, RemoteWeights, Spool, Uploader
from wildwalk.errors import WildwalkError
from wildwalk.types import Episode

log = logging.getLogger(__name__)


class RobotLink:
    """Spool + uploader thread + heartbeat thread for one robot; ``sink`` is the actor's episode sink."""

    def __init__(self, client: GatewayClient, spool_dir: str | os.PathLike, location: str | None = None,
                 heartbeat_s: float = 5.0, seed: int | None = None, compress: bool = True,
                 max_backoff_s: float = 30.0):
        self.client = client
        self.spool = Spool(spool_dir, compress=compress)
        self.uploader = Uploader(client, self.spool, Backoff(cap_s=max_backoff_s, seed=seed))
        self.location = location or ""
        self.heartbeat_s = heartbeat_s
        self.started = time.time()
        self.finished = 0
        self.state = "starting"
        self.weights: RemoteWeights | None = None
        self._heartbeat_env_steps = 0
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []

    def sink(self, episode: Episode) -> None:
        """The actor's sink: durable on the robot's disk, then queued for upload. Never touches the network."""
        self.spool.put(episode)
        self.finished += 1
        self.uploader.wake()

    @property
    def learner_env_steps(self) -> int:
        """The learner's env-step count as it last said (heartbeat or upload reply): the clock of the run's
        growing action reach (``train.action_reach_ramp``), which is in the learner's env steps. 0 — the
        narrowest reach, the safe side — until the learner has answered once."""
        return max(self._heartbeat_env_steps, self.uploader.learner_env_steps)

    def _heartbeats(self) -> None:
        backoff = Backoff(base_s=self.heartbeat_s, cap_s=max(60.0, self.heartbeat_s))
        while not self._stop.is_set():
            try:
                reply = self.client.heartbeat(timeout=min(10.0, self.heartbeat_s * 2), location=self.location,
                                              uptime_s=time.time() - self.started, episodes_finished=self.finished,
                                              spool_episodes=len(self.spool), state=self.state,
                                              policy_version=self.weights.version if self.weights else -1)
                self._heartbeat_env_steps = max(self._heartbeat_env_steps, int(reply.env_steps))
                backoff.succeeded()
                wait = self.heartbeat_s
            except Exception as exc:  # noqa: BLE001 — the learner is away: keep acting, try again later
                wait = max(self.heartbeat_s, backoff.failed())
                log.info("heartbeat failed: %s", exc)
            self._stop.wait(wait)

    def start(self) -> "RobotLink":
        self._threads = [threading.Thread(target=self.uploader.run, args=(self._stop,), name="uploader", daemon=True),
                         threading.Thread(target=self._heartbeats, name="heartbeat", daemon=True)]
        for t in self._threads:
            t.start()
        return self

    def stop(self, drain_s: float = 0.0) -> None:
        """Stop the threads; first give the uploader up to ``drain_s`` seconds to empty the spool."""
        deadline = time.monotonic() + drain_s
        while self.spool.pending() and time.monotonic() < deadline:
            self.uploader.wake()
            time.sleep(0.05)
        self._stop.set()
        self.uploader.wake()
        for t in self._threads:
            t.join(timeout=10)


def _run_config(client: GatewayClient, cache: Path, timeout_s: float, max_backoff_s: float,
                stop: threading.Event) -> RunConfig:
    """The run's config from the learner (cached for the next start), or the cached one if the learner is away.
    A robot that has never reached its learner waits for it, backing off, up to ``timeout_s``."""
    backoff, deadline = Backoff(cap_s=max_backoff_s), time.monotonic() + timeout_s
    while True:
        try:
            config = RunConfig.from_json(client.run_config(timeout=10))
            config.save(cache)
            return config
        except GatewayError as exc:
            if exc.code == grpc.StatusCode.UNAUTHENTICATED:
                raise WildwalkError(f"the learner at {client.server} refused this robot: {exc.message}") from None
            if cache.exists():
                log.warning("learner at %s unreachable (%s): using the cached run config %s", client.server, exc,
                            cache)
                return RunConfig.load(cache)
            if stop.is_set():
                raise WildwalkError(f"stopped before the learner at {client.server} could be reached ({exc})") from None
            if time.monotonic() > deadline:
                raise WildwalkError(f"cannot reach the learner at {client.server} within {timeout_s:.0f} s: "
                                    f"{exc}") from None
            delay = backoff.failed()
            log.info("waiting for the learner at %s (%s); next try in %.1f s", client.server, exc.code.name, delay)
            stop.wait(delay)


def run_robot(client: GatewayClient, spool_dir: str | os.PathLike, robot: str = "sim", location: str | None = None,
              seed: int = 0, name: str = "robot", max_episodes: int | None = None,
              stop: threading.Event | None = None, first_weights_timeout_s: float = 600.0,
              drain_s: float = 30.0, heartbeat_s: float = 5.0, max_backoff_s: float = 30.0) -> RobotLink:
    """Act with the learner's newest weights until ``stop`` (or ``max_episodes``); returns the (stopped) link."""
    spool_dir = Path(spool_dir)
    spool_dir.mkdir(parents=True, exist_ok=True)
    stop = stop or threading.Event()
    config = _run_config(client, spool_dir / "config.json", first_weights_timeout_s, max_backoff_s, stop)
    env = build_training_env(config, seed=seed, location=location, robot=robot)
    link = RobotLink(client, spool_dir, location=location or getattr(env.unwrapped, "location", None),
                     heartbeat_s=heartbeat_s, seed=seed, compress=config.replay.compress_episodes,
                     max_backoff_s=max_backoff_s)
    weights = RemoteWeights(client, cache_path=spool_dir / "weights.msgpack", backoff=Backoff(cap_s=max_backoff_s))
    link.weights = weights
    link.start()
    try:
        weights.wait_for_first(first_weights_timeout_s)
        version, params = weights.get_weights()
        policy = build_acting_policy(config, env, version, params, lambda: link.learner_env_steps)
        if robot == "ros":  # the same Actor, with hardware's e-stop, stale-sensor and uptime handling around it
            from wildwalk.realtime.actor import RealtimeActor

            actor = RealtimeActor(env, env.unwrapped.robot, policy, weights, actor_id=name, seed=seed,
                                  location=link.location or None,
                                  exploration=build_exploration(config))
        else:
            actor = Actor(env, policy, weights, actor_id=name, seed=seed, location=link.location or None,
                          exploration=build_exploration(config))
        link.state = "acting"
        actor.run(link.sink, stop, max_episodes=max_episodes)
    finally:
        link.state = "stopping"
        link.stop(drain_s=drain_s)
        env.close()
    return link
