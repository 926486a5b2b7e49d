"""When an episode ends: the torso tilts past a threshold (a fall: terminal), or the step limit (a truncation).

Why 60° (``TaskConfig.max_inclination``): it is the threshold ROBOTIS's own demo uses to decide the OP3 has fallen
(filtered IMU pitch beyond ±60°), so termination, the stand-up controller's fall detection and the robot's own
firmware agree on what a fall is. It is deliberately lenient: a walking OP3 leans 10-20°, and a policy should get
the chance to catch a stumble (a 30-40° lean is recoverable with a step) before the episode is cut; past 60° the
OP3's centre of mass is far outside its feet and nothing but the get-up motion helps.

Both are pure functions of sensor-derived numbers: the inclination comes from the IMU's gravity direction only.
"""

from __future__ import annotations

import math

from wildwalk.task.config import TaskConfig


def fallen(up_z: float, max_inclination: float) -> bool:
    """True when the torso's tilt from vertical exceeds ``max_inclination`` (up_z = cos tilt); NaN counts as fallen."""
    if not math.isfinite(up_z):
        return True
    return up_z < math.cos(max_inclination)


def terminated(up_z: float, config: TaskConfig) -> bool:
    """The episode ends in a terminal state (discount 0): the robot fell."""
    return fallen(up_z, config.max_inclination)


def truncated(steps_taken: int, config: TaskConfig) -> bool:
    """The episode is cut at the step limit (not terminal: the learner bootstraps through it)."""
    return steps_taken >= config.max_episode_steps
