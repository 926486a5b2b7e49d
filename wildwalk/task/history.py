"""The proprioceptive observation of the paper's Table 1: 5-step histories plus the 500 ms heading change.

    joint positions           5 × 20   encoders, rad
    IMU accelerations         5 × 3    specific force, m/s² (body frame)
    IMU angular velocities    5 × 3    gyro, rad/s (body frame)
    egocentric gravity        5 × 3    unit vector, body frame, from the orientation estimate (roll/pitch only)
    past actuator commands    5 × 20   the filtered, clipped targets actually sent, rad
    linear velocity estimates 5 × 3    no-slip estimate, heading frame, m/s
    heading change over 500ms 2        (cos Δψ, sin Δψ)
                              ---
                              262
    gait clock (optional)     2        (sin, cos) of 2π·t/period; appended only with task.clock_period_s > 0

Layout of the flat vector: the blocks above in that order, each block time-major from oldest to newest
(``PROPRIO_LAYOUT`` gives the slices). Values are in physical units, unnormalised: normalisation belongs to the
network, and raw units keep the observation meaningful in stored episodes. At an episode start the history is
filled with copies of the first frame (and its measured joint positions stand in for past commands), so it never
contains zeros that no robot produced.
"""

from __future__ import annotations

import collections

import numpy as np

from wildwalk.robot.base import NUM_JOINTS

# (name, width per step); the history blocks in output order.
HISTORY_FIELDS: tuple[tuple[str, int], ...] = (
    ("joint_pos", NUM_JOINTS),
    ("accel", 3),
    ("gyro", 3),
    ("gravity", 3),
    ("command", NUM_JOINTS),
    ("velocity", 3),
)
HEADING_FEATURES = 2
CLOCK_FEATURES = 2  # the optional gait clock, after everything else (so the slices below hold either way)


def proprio_size(history_length: int = 5, clock: bool = False) -> int:
    return history_length * sum(w for _, w in HISTORY_FIELDS) + HEADING_FEATURES + (CLOCK_FEATURES if clock else 0)


def clock_phase(steps: int, control_dt: float, period_s: float) -> float:
    """φ = 2π·steps·control_dt/period_s: the gait clock's phase ``steps`` control steps into an episode (φ = 0 at
    the episode's first observation)."""
    return 2.0 * np.pi * (steps * control_dt / period_s)


def clock_features(steps: int, control_dt: float, period_s: float) -> np.ndarray:
    """(sin φ, cos φ) of :func:`clock_phase`: what the observation carries."""
    phase = clock_phase(steps, control_dt, period_s)
    return np.array([np.sin(phase), np.cos(phase)], dtype=np.float32)


def proprio_layout(history_length: int = 5) -> dict[str, slice]:
    """Name → slice of the flat observation; each history slice reshapes to (history_length, width)."""
    out, start = {}, 0
    for name, width in HISTORY_FIELDS:
        out[name] = slice(start, start + history_length * width)
        start += history_length * width
    out["heading_change"] = slice(start, start + HEADING_FEATURES)
    return out


def newest_entries(proprio: np.ndarray, history_length: int, name: str) -> np.ndarray:
    """(N, width): the most recent entry of history ``name`` in each of N stored observations ``proprio`` (N, P) —
    what readers of episode files (relabelling, joint health) take from the history."""
    width = dict(HISTORY_FIELDS)[name]
    p = np.asarray(proprio)
    return p[:, proprio_layout(history_length)[name]].reshape(len(p), history_length, width)[:, -1].copy()


PROPRIO_SIZE = proprio_size(5)
PROPRIO_LAYOUT = proprio_layout(5)
assert PROPRIO_SIZE == 262  # the paper's Table 1


class ProprioHistory:
    """Fixed-length histories of each Table 1 quantity; :meth:`vector` flattens them into the observation."""

    def __init__(self, length: int = 5):
        self.length = length
        self._buffers: dict[str, collections.deque[np.ndarray]] = {
            name: collections.deque(maxlen=length) for name, _ in HISTORY_FIELDS
        }
        self._heading = np.array([1.0, 0.0])

    def reset(self, **entry: np.ndarray) -> None:
        """Fill every history with copies of one step's entry (keys: the names in ``HISTORY_FIELDS``)."""
        self._check(entry)
        for name, _ in HISTORY_FIELDS:
            buf = self._buffers[name]
            buf.clear()
            for _ in range(self.length):
                buf.append(np.asarray(entry[name], dtype=np.float64).copy())
        self._heading = np.array([1.0, 0.0])

    def push(self, heading_change: np.ndarray, **entry: np.ndarray) -> None:
        """Append one step (dropping the oldest) and set the current heading-change features."""
        self._check(entry)
        for name, _ in HISTORY_FIELDS:
            self._buffers[name].append(np.asarray(entry[name], dtype=np.float64).copy())
        self._heading = np.asarray(heading_change, dtype=np.float64).reshape(HEADING_FEATURES)

    def vector(self) -> np.ndarray:
        """The flat (262,) float32 observation (for history_length 5)."""
        parts = [np.concatenate(list(self._buffers[name])) for name, _ in HISTORY_FIELDS]
        return np.concatenate([*parts, self._heading]).astype(np.float32)

    @staticmethod
    def _check(entry: dict[str, np.ndarray]) -> None:
        for name, width in HISTORY_FIELDS:
            if name not in entry:
                raise KeyError(f"history entry lacks {name!r}")
            if np.shape(entry[name]) != (width,):
                raise ValueError(f"history entry {name!r} must have shape ({width},), got {np.shape(entry[name])}")
