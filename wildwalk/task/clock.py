"""Experiment time as the paper defines it: the time during which the robot was on.

The paper draws its real-robot curves against experiment time, not environment steps: early in training most of
the time goes into get-ups, and the time "includes battery changes, time spent on resets and logging data in
between episodes". The clock therefore counts

- everything the robot's own clock advances by (control steps, settling, get-up motions): the sensor frames'
  timestamps, so the same code measures sim time in simulation and wall time on hardware;
- a modelled pause per episode boundary (``inter_episode_pause_s``), for the simulator whose clock stands still
  while weights are fetched and the episode is uploaded (set it to 0 on hardware, whose clock sees the real pause);
- optionally a battery change every ``battery_change_every_s`` of experiment time, ``battery_change_s`` each.
"""

from __future__ import annotations

from wildwalk.task.config import TaskConfig


class ExperimentClock:
    def __init__(self, config: TaskConfig):
        self.config = config
        self.reset()

    def reset(self) -> None:
        self.elapsed = 0.0  # seconds of experiment time
        self.robot_time = 0.0  # of which the robot's clock
        self.pause_time = 0.0
        self.battery_time = 0.0
        self.battery_changes = 0
        self._last_frame_time: float | None = None

    def observe(self, frame_time: float) -> float:
        """Account for the robot's clock having reached ``frame_time``; returns the experiment time.

        A clock that goes backwards (a simulator rebuilt or re-seeded) is re-synchronised, not subtracted.
        """
        t = float(frame_time)
        if self._last_frame_time is not None and t > self._last_frame_time:
            self._add(t - self._last_frame_time, "robot")
        self._last_frame_time = t
        return self.elapsed

    def pause(self, seconds: float | None = None) -> float:
        """A pause between episodes (default: the configured one)."""
        self._add(self.config.inter_episode_pause_s if seconds is None else float(seconds), "pause")
        return self.elapsed

    def _add(self, seconds: float, kind: str) -> None:
        if seconds <= 0:
            return
        if kind == "robot":
            self.robot_time += seconds
        else:
            self.pause_time += seconds
        self.elapsed += seconds
        cfg = self.config
        if cfg.battery_change_s > 0:
            # One change each time the robot's on-time (excluding changes) passes another battery's worth.
            while self.elapsed - self.battery_time >= (self.battery_changes + 1) * cfg.battery_change_every_s:
                self.battery_changes += 1
                self.battery_time += cfg.battery_change_s
                self.elapsed += cfg.battery_change_s

    def as_dict(self) -> dict[str, float]:
        return {
            "experiment_time": self.elapsed,
            "robot_time": self.robot_time,
            "pause_time": self.pause_time,
            "battery_time": self.battery_time,
            "battery_changes": float(self.battery_changes),
        }
