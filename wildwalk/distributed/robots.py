"""Which robots are up: heartbeats in, up/down transitions and uptime out (``RUN/robots.jsonl``).

The paper's Figure 5 plots each robot's time up against experiment time. A robot is *up* from its first heartbeat
until no heartbeat has come for ``timeout_s``; every transition, and every heartbeat, is one JSON line, flushed at
once so that a killed learner keeps them:  ``{"time", "robot", "event": "up"|"down"|"heartbeat", "location",
"uptime_s", "up_for_s", "episodes_finished", "spool_episodes", "policy_version", "state"}``.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import threading
import time
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)


@dataclasses.dataclass
class RobotStatus:
    robot: str
    location: str = ""
    up: bool = False
    up_since: float = 0.0  # server wall time of the heartbeat that made it up
    last_seen: float = 0.0
    uptime_s: float = 0.0  # as the robot reports it (its process's age)
    episodes_finished: int = 0
    spool_episodes: int = 0
    policy_version: int = -1
    state: str = ""
    episodes_received: int = 0  # episodes this server stored from it


class RobotRegistry:
    def __init__(self, log_path: str | Path | None = None, timeout_s: float = 15.0):
        self.timeout_s = float(timeout_s)
        self._lock = threading.Lock()
        self._robots: dict[str, RobotStatus] = {}
        self._file = open(log_path, "a", buffering=1) if log_path is not None else None

    def _log(self, event: str, status: RobotStatus, now: float) -> None:
        if event != "heartbeat":
            log.info("robot %s (%s) is %s", status.robot, status.location or "no location", event)
        if self._file is None:
            return
        row: dict[str, Any] = {"time": now, "event": event, **dataclasses.asdict(status)}
        row["up_for_s"] = now - status.up_since if status.up else 0.0
        self._file.write(json.dumps(row, sort_keys=True) + "\n")

    def _expire(self, now: float) -> None:
        for status in self._robots.values():
            if status.up and now - status.last_seen > self.timeout_s:
                status.up = False
                self._log("down", status, now)

    def heartbeat(self, robot: str, **fields: Any) -> RobotStatus:
        now = time.time()
        with self._lock:
            self._expire(now)
            status = self._robots.setdefault(robot, RobotStatus(robot))
            for key, value in fields.items():
                setattr(status, key, value)
            status.last_seen = now
            if not status.up:
                status.up, status.up_since = True, now
                self._log("up", status, now)
            self._log("heartbeat", status, now)
            return dataclasses.replace(status)

    def episode_received(self, robot: str) -> None:
        with self._lock:
            self._robots.setdefault(robot, RobotStatus(robot)).episodes_received += 1

    def snapshot(self) -> list[RobotStatus]:
        """Every robot seen so far, with ``up`` brought up to date."""
        with self._lock:
            self._expire(time.time())
            return [dataclasses.replace(s) for s in self._robots.values()]

    def close(self) -> None:
        with self._lock:
            if self._file is not None:
                self._file.close()
                self._file = None
