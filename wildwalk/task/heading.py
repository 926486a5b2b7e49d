"""Heading estimate by integrating the gyro, and the heading change over the last 500 ms (Table 1, 2 numbers).

Why integrate the gyro: the real OP3's IMU reports no yaw (its OpenCR board estimates roll and pitch from the accelerometer only), so the only heading the robot itself
knows is the integral of its rotation rate about the vertical. That drifts, but the task only ever uses the
*change* over half a second (for the observation and the no-turning penalty), over which drift is negligible.

The rate about the vertical is the world-z component of the body angular velocity, R_tilt · ω (R_tilt from
roll/pitch only, :func:`wildwalk.task.attitude.tilt_matrix`); it is integrated with the trapezoid rule over the
sensor frames' own timestamps, so latency jitter on the real robot does not bias it.
"""

from __future__ import annotations

import collections
import math

import numpy as np

from wildwalk.robot.base import SensorFrame
from wildwalk.task.attitude import tilt_matrix


def vertical_rate(frame: SensorFrame) -> float:
    """Angular velocity about the world vertical (rad/s, positive = turning left) from gyro and roll/pitch."""
    return float((tilt_matrix(frame.orientation) @ np.asarray(frame.gyro, dtype=np.float64))[2])


def heading_change_features(delta: float) -> np.ndarray:
    """The 2 observation numbers for a heading change: (cos Δψ, sin Δψ) — continuous through ±π."""
    return np.array([math.cos(delta), math.sin(delta)])


class HeadingEstimator:
    """Integrated heading ψ (radians, relative to the episode start) and its change over a time window.

    ``window_steps`` control periods make the window (10 at 20 Hz for 500 ms). Before the window has filled
    (the first 500 ms of an episode) the change is measured from the episode start.
    """

    def __init__(self, window_steps: int, nominal_dt: float):
        if window_steps < 1:
            raise ValueError(f"window_steps must be >= 1, got {window_steps}")
        self.window_steps = window_steps
        self.nominal_dt = nominal_dt
        self._headings: collections.deque[float] = collections.deque(maxlen=window_steps + 1)
        self._last_time = 0.0
        self._last_rate = 0.0
        self.heading = 0.0
        self.last_delta = 0.0  # heading change over the last control step (used by the velocity estimate)

    def reset(self, frame: SensorFrame) -> None:
        self.heading = 0.0
        self.last_delta = 0.0
        self._headings.clear()
        self._headings.append(0.0)
        self._last_time = float(frame.time)
        self._last_rate = vertical_rate(frame)

    def update(self, frame: SensorFrame) -> float:
        """Integrate up to ``frame``; returns the new heading."""
        dt = float(frame.time) - self._last_time
        if not (0.0 < dt < 10 * self.nominal_dt):  # clock glitch or a long pause: assume one nominal period
            dt = self.nominal_dt
        rate = vertical_rate(frame)
        self.last_delta = 0.5 * (rate + self._last_rate) * dt
        self.heading += self.last_delta
        self._last_rate, self._last_time = rate, float(frame.time)
        self._headings.append(self.heading)
        return self.heading

    @property
    def window_change(self) -> float:
        """Heading change (radians) over the window: ψ_t − ψ_{t−window}."""
        return self.heading - self._headings[0]
