"""What a stored episode says about its robot's joints: the commanded and the measured positions at every step.

Nothing new is recorded for this. Each observation ``obs.proprio`` (Table 1, :mod:`wildwalk.task.history`) holds,
newest last, the encoder readings of the frame it was computed from and the joint targets the task sent in the
step that produced that frame, both in radians (stored as float32: ~1e-7 rad, far below the encoder's 1.5 mrad
step). So, for an episode of T steps,

    measured[k]  = joint positions read at the end of step k        (k = 0 … T; k = 0 is the reset frame)
    command[k]   = targets sent at the start of step k               (k = 1 … T)
    command[0]   = the history's stand-in at reset (the measured positions, clipped): not a real command

and the IMU of the same frames (accelerometer, gyro, gravity direction from the orientation estimate). Every episode
file wildwalk has ever written holds these, whatever the agent (vision, blind, pose): old files need nothing.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from wildwalk.task.history import HEADING_FEATURES, HISTORY_FIELDS, newest_entries
from wildwalk.types import Episode

_STEP_WIDTH = sum(w for _, w in HISTORY_FIELDS)


@dataclasses.dataclass(frozen=True)
class JointSignals:
    """One episode's joint and IMU signals, float64, as the module docstring defines them."""

    measured: np.ndarray  # (T + 1, 20)
    command: np.ndarray  # (T + 1, 20); row 0 is the reset stand-in
    accel: np.ndarray  # (T + 1, 3)
    gyro: np.ndarray  # (T + 1, 3)
    gravity: np.ndarray  # (T + 1, 3) unit vector in the body frame

    def __len__(self) -> int:
        return int(self.measured.shape[0] - 1)


def history_length(proprio_width: int) -> int:
    """The history length of a ``proprio`` vector of this width; ValueError if no layout has that width."""
    length, rest = divmod(int(proprio_width) - HEADING_FEATURES, _STEP_WIDTH)
    if rest or length < 1:
        raise ValueError(f"a proprio vector of width {proprio_width} is not a Table 1 history "
                         f"({_STEP_WIDTH} x length + {HEADING_FEATURES})")
    return length


def from_proprio(proprio: np.ndarray) -> JointSignals:
    """The signals of one episode from its ``(T + 1, width)`` proprio observations (newest history entries)."""
    p = np.asarray(proprio, dtype=np.float64)
    if p.ndim != 2:
        raise ValueError(f"proprio must be (T + 1, width), got shape {p.shape}")
    h = history_length(p.shape[1])
    return JointSignals(**{field: newest_entries(p, h, name) for field, name in (
        ("measured", "joint_pos"), ("command", "command"), ("accel", "accel"), ("gyro", "gyro"),
        ("gravity", "gravity"))})


def episode_signals(episode: Episode) -> JointSignals:
    """The signals of an OP3 court episode; ValueError for an episode without ``proprio`` (a gym: env)."""
    if "proprio" not in episode.observations:
        raise ValueError("the episode has no 'proprio' observation (not an OP3 court episode)")
    return from_proprio(episode.observations["proprio"])
