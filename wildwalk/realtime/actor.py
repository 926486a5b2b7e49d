"""The real-time actor: the ordinary :class:`wildwalk.actor.Actor` on a real robot, with what hardware adds.

The episode loop itself is the simulator's, unchanged (same env, same task code, same policy interface); the
real-time guarantees live underneath it in the robot's :class:`~wildwalk.realtime.loop.ControlLoop` (a late policy
holds, stale sensors hold and end the episode, an e-stop holds). This class adds the operations around episodes:

- **policy inference time** of every step, into the robot's :class:`~wildwalk.realtime.stats.LoopStats`;
- **emergency stop**: the robot's :class:`~wildwalk.realtime.estop.EStop` truncates the running episode (it is
  still handed to the sink: nothing collected is lost) and ends the run;
- **stale sensors** after an episode: wait up to ``sensor_recover_s`` for the link to come back (downtime
  "link"), else ask the operator for a repair (downtime "repair");
- **battery changes**: a prompt after every ``OperationsConfig.battery_every_s`` of robot on-time;
- **interventions**: a failed stand-up means a person must help the robot up — asked and counted;
- **uptime** per robot, episode by episode, in the :class:`~wildwalk.realtime.operations.OperationsLog`.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Callable
from typing import Any

from wildwalk.actor import Actor, Policy, WeightsSource
from wildwalk.errors import ConfigError
from wildwalk.exploration import Exploration
from wildwalk.realtime.operations import OperationsLog, Operator, UnattendedOperator
from wildwalk.realtime.stats import LoopStats
from wildwalk.types import Episode


@dataclasses.dataclass(frozen=True)
class RealtimeActorConfig:
    sensor_recover_s: float = 10.0  # after a stale-sensor stop, wait this long for the stream before a repair
    max_episode_steps: int | None = None  # None: the task's own limit

    def __post_init__(self) -> None:
        if not self.sensor_recover_s > 0:
            raise ConfigError("sensor_recover_s", self.sensor_recover_s, "seconds > 0")
        if self.max_episode_steps is not None and not (isinstance(self.max_episode_steps, int)
                                                       and self.max_episode_steps > 0):
            raise ConfigError("max_episode_steps", self.max_episode_steps, "None or an integer > 0")


class TimedPolicy:
    """A policy whose every ``act`` is timed into ``stats`` as ``inference``."""

    def __init__(self, policy: Policy, stats: LoopStats):
        self.policy, self.stats = policy, stats

    def update(self, version: int, params: Any) -> None:
        self.policy.update(version, params)

    def act(self, obs, rng, deterministic: bool = False):
        start = time.perf_counter()
        action = self.policy.act(obs, rng, deterministic)
        self.stats.record("inference", time.perf_counter() - start)
        return action


class _Either:
    """Set when either event is: the actor's stop flag for "operator stop or e-stop"."""

    def __init__(self, *events: threading.Event):
        self._events = events

    def is_set(self) -> bool:
        return any(e.is_set() for e in self._events)


class RealtimeActor:
    """``robot`` is the env's robot (a :class:`~wildwalk.robot.ros_op3.RosOP3`): it has ``stats``, ``estop``,
    ``stale_reason`` and ``safety``."""

    def __init__(self, env, robot, policy: Policy, weights_source: WeightsSource | None = None,
                 config: RealtimeActorConfig = RealtimeActorConfig(), operations: OperationsLog | None = None,
                 operator: Operator | None = None, actor_id: int | str = 0, seed: int = 0,
                 location: str | None = None, exploration: Exploration = Exploration()):
        self.robot, self.config = robot, config
        self.operations = operations or OperationsLog()
        self.operator = operator or UnattendedOperator()
        self.actor = Actor(env, TimedPolicy(policy, robot.stats), weights_source, actor_id=actor_id, seed=seed,
                           location=location, max_episode_steps=config.max_episode_steps,
                           exploration=exploration)
        self.episodes = 0
        self.invalid_episodes = 0
        self.steps = 0

    def run(self, sink: Callable[[Episode], None], stop: threading.Event | None = None,
            max_episodes: int | None = None) -> dict[str, object]:
        """Episodes into ``sink`` until ``stop``, the e-stop, or ``max_episodes``; returns :meth:`summary`."""
        stop = stop or threading.Event()
        estop = self.robot.estop
        halt = _Either(stop, estop.event)
        while not halt.is_set() and (max_episodes is None or self.episodes < max_episodes):
            if self.operations.battery_due():
                self._ask("battery_change", f"change the battery of {self.operations.config.robot_id}")
            self._wait_for_sensors()
            if halt.is_set():
                break
            start = time.monotonic()
            episode = self.actor.run_episode(stop=halt)
            self.operations.uptime(time.monotonic() - start, episode=episode.info["episode_id"])
            if estop.is_set():
                episode.info["estop"] = estop.reason
            self._account(episode)
            sink(episode)
        if estop.is_set():
            self.operations.estop(str(estop.reason))
        return self.summary()

    def summary(self) -> dict[str, object]:
        return {
            "episodes": self.episodes,
            "invalid_episodes": self.invalid_episodes,
            "steps": self.steps,
            "estop": self.robot.estop.reason,
            "loop": self.robot.stats.summary(),
            "safety": dict(self.robot.safety.counts),
            "operations": self.operations.summary(),
        }

    # ----- internals ---------------------------------------------------------------------------------------------
    def _account(self, episode: Episode) -> None:
        self.episodes += 1
        self.steps += int(len(episode.actions))
        self.invalid_episodes += int(bool(episode.info.get("invalid")))
        if episode.info.get("reset_info", {}).get("standup.success") == 0.0:
            self._ask("intervention", "the robot could not stand up by itself: help it up")

    def _ask(self, kind: str, message: str) -> None:
        start = time.monotonic()
        self.operator.ask(message)
        seconds = time.monotonic() - start
        if kind == "battery_change":
            self.operations.battery_changed(seconds)
        else:
            self.operations.intervention(message)
            self.operations.downtime(kind, seconds)

    def _wait_for_sensors(self) -> None:
        if self.robot.stale_reason is None:
            return
        start = time.monotonic()
        while self.robot.stale_reason is not None and time.monotonic() - start < self.config.sensor_recover_s:
            if self.robot.estop.is_set():
                return
            time.sleep(self.robot.control_dt)
        self.operations.downtime("link", time.monotonic() - start)
        if self.robot.stale_reason is not None:
            self._ask("repair", f"sensor stream stalled ({self.robot.stale_reason}): check the robot and its link")
