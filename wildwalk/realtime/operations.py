"""The operations of a real-robot experiment: battery changes, repairs, human interventions, and uptime per robot.

Why log these: the paper reports its hardware learning curves against experiment time and its Figure 5 shows, per
robot, when it was up and when it was down; a learning curve that hides the downtime overstates how fast the
robot learned. Everything is appended to a JSON-lines file (one event per line, flushed and fsynced), so a crash
loses at most the line being written:

``{"time": <unix s>, "robot": "op3-a", "event": "uptime" | "battery_change" | "downtime" | "intervention"
| "estop", "seconds": ..., "reason": ...}``

The battery prompt is due after ``battery_every_s`` of robot on-time since the last change (the OP3's battery
lasts about 30 minutes of walking); on-time, not wall time, because the battery does not drain while the robot is
waiting for a repair. What is asked of a person goes through an :class:`Operator`: :class:`ConsoleOperator` asks
at the terminal and waits for Enter; :class:`UnattendedOperator` records the request and carries on (for the
emulator, where no battery runs down and no one needs to pick the robot up).
"""

from __future__ import annotations

import dataclasses
import json
import os
import threading
import time
from typing import Protocol

from wildwalk.errors import ConfigError
from wildwalk.robot.base import BATTERY_LIFE_S


class Operator(Protocol):
    def ask(self, message: str) -> None:
        """Tell a person what to do and return when they say it is done."""
        ...


class ConsoleOperator:
    def ask(self, message: str) -> None:
        print(f"\a[wildwalk] {message} — press Enter when done", flush=True)
        input()


class UnattendedOperator:
    """Nobody to ask (an emulated robot): requests are recorded in ``asked`` and the run goes on."""

    def __init__(self) -> None:
        self.asked: list[str] = []

    def ask(self, message: str) -> None:
        self.asked.append(message)


@dataclasses.dataclass(frozen=True)
class OperationsConfig:
    robot_id: str = "op3"
    battery_every_s: float = BATTERY_LIFE_S  # robot on-time between battery-change prompts
    log_path: str | None = None  # JSON-lines file; None keeps the events in memory only

    def __post_init__(self) -> None:
        if not self.robot_id:
            raise ConfigError("robot_id", self.robot_id, "a non-empty string")
        if not self.battery_every_s > 0:
            raise ConfigError("battery_every_s", self.battery_every_s, "seconds > 0")


class OperationsLog:
    def __init__(self, config: OperationsConfig = OperationsConfig()):
        self.config = config
        self._lock = threading.Lock()
        self.events: list[dict] = []
        self.uptime_s = 0.0
        self.downtime_s: dict[str, float] = {}
        self.interventions = 0
        self.battery_changes = 0
        self._since_battery = 0.0

    def _write(self, event: str, **fields) -> None:
        row = {"time": time.time(), "robot": self.config.robot_id, "event": event, **fields}
        with self._lock:
            self.events.append(row)
            if self.config.log_path:
                os.makedirs(os.path.dirname(os.path.abspath(self.config.log_path)), exist_ok=True)
                with open(self.config.log_path, "a", encoding="utf-8") as f:
                    f.write(json.dumps(row) + "\n")
                    f.flush()
                    os.fsync(f.fileno())

    def uptime(self, seconds: float, **fields) -> None:
        """The robot was on and running for ``seconds`` (an episode, a get-up)."""
        seconds = max(0.0, float(seconds))
        self.uptime_s += seconds
        self._since_battery += seconds
        self._write("uptime", seconds=seconds, **fields)

    def battery_due(self) -> bool:
        return self._since_battery >= self.config.battery_every_s

    def battery_changed(self, seconds: float) -> None:
        self.battery_changes += 1
        self._since_battery = 0.0
        self._downtime("battery_change", seconds)
        self._write("battery_change", seconds=float(seconds))

    def downtime(self, reason: str, seconds: float) -> None:
        """The robot could not run for ``seconds``: a repair, a stalled link, a stop."""
        self._downtime(reason, seconds)
        self._write("downtime", reason=reason, seconds=float(seconds))

    def _downtime(self, reason: str, seconds: float) -> None:
        self.downtime_s[reason] = self.downtime_s.get(reason, 0.0) + max(0.0, float(seconds))

    def intervention(self, reason: str) -> None:
        """A person had to touch the robot (help it up, free it from a wall)."""
        self.interventions += 1
        self._write("intervention", reason=reason)

    def estop(self, reason: str) -> None:
        self._write("estop", reason=reason)

    def summary(self) -> dict[str, object]:
        return {
            "robot": self.config.robot_id,
            "uptime_s": self.uptime_s,
            "downtime_s": dict(self.downtime_s),
            "interventions": self.interventions,
            "battery_changes": self.battery_changes,
        }
