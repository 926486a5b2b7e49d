"""The safety layer every joint command to a real robot passes, whoever sent it (policy, stand-up settle, tests).

Why a separate layer when the task already scales, filters and clips actions (:mod:`wildwalk.task.actions`): the
task's pipeline protects the robot only on the path it owns. This layer sits at the last point before the servos
and holds regardless of the path — a script that calls ``robot.act`` directly, a policy that hangs, a link that
drops, a robot that is falling, an operator's emergency stop. It never changes a command the task pipeline could
have produced, so sim and real see the same task behaviour:

- **joint limits**: :func:`wildwalk.robot.joint_limits.clip`, the same ranges as the task's scaler;
- **the action filter's rate bound**: the task's filter u_t = α u_{t−1} + (1 − α) a_t with a_t inside the range
  moves a joint by at most (1 − α)·(upper − lower) per control tick, so this layer clamps any bigger step to that
  bound (α = ``TaskConfig.action_filter``, shared, not copied) — a command that bypassed the filter cannot jerk
  a servo. A stepping rhythm under the actions (:mod:`wildwalk.task.gait_prior`) is added before the filter and
  may carry a_t past the range by its amplitude b, so with one the bound is (1 − α)·(upper − lower + b);
- **inclination stop**: beyond ``max_inclination`` (tilt from vertical, from the shared IMU filter's estimate) the
  robot is falling or down; commands are replaced by the last safe pose so the policy cannot flail on the floor;
- **orientation faults**: no orientation, a non-finite one or one that is not a unit quaternion (a NaN or zeroed IMU
  message) hold the last safe pose — the inclination stop cannot tell whether the robot is falling, so the layer
  fails closed rather than let commands through unchecked;
- **non-finite commands** are replaced by the last safe pose;
- **holds**: an emergency stop, stale sensors, no new command by the tick (a late or stalled policy) — the last
  safe pose is sent again. :meth:`SafetyLayer.hold_pose` re-anchors it (after a get-up played by the robot's own
  action module).

The layer is pure bookkeeping (no threads, no clock): :class:`wildwalk.realtime.loop.ControlLoop` calls
:meth:`SafetyLayer.filter` for every command it sends (the policy's, as it arrives, and a tick's hold), one at a
time.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from wildwalk.errors import ConfigError
from wildwalk.robot import joint_limits
from wildwalk.robot.base import NUM_JOINTS
from wildwalk.robot.joint_limits import JOINT_LOWER, JOINT_UPPER, WALK_READY
from wildwalk.task.attitude import inclination
from wildwalk.task.config import TaskConfig
from wildwalk.task.gait_prior import offset_bound

HOLD_REASONS = ("estop", "stale_sensors", "no_command", "inclination", "bad_orientation", "non_finite")
# A unit quaternion has norm 1; an IMU estimate this far off it is no estimate (a zeroed or garbled message).
ORIENTATION_NORM_TOLERANCE = 0.1


@dataclasses.dataclass(frozen=True)
class SafetyConfig:
    """Limits of the safety layer. ``action_filter`` defaults to the task's, so the rate bound never clips a
    command the task's own filter produced; ``rate_margin`` > 1 leaves room for float rounding."""

    action_filter: float = TaskConfig().action_filter
    rate_margin: float = 1.001
    max_inclination: float = math.radians(70.0)  # past the task's 60° fall threshold: the robot is going down
    # Per joint, how far past its range the task's targets may reach before the filter (radians; a stepping
    # rhythm's amplitude, :func:`wildwalk.task.gait_prior.offset_bound`); empty: none (no rhythm).
    target_overreach: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if not (isinstance(self.action_filter, int | float) and 0 <= self.action_filter < 1):
            raise ConfigError("action_filter", self.action_filter, "a number in [0, 1)")
        if not (isinstance(self.rate_margin, int | float) and self.rate_margin >= 1):
            raise ConfigError("rate_margin", self.rate_margin, "a number >= 1")
        if not (isinstance(self.max_inclination, int | float) and 0 < self.max_inclination <= math.pi):
            raise ConfigError("max_inclination", self.max_inclination, "radians in (0, π]")
        reach = self.target_overreach
        if reach and not (len(reach) == NUM_JOINTS and all(isinstance(v, int | float) and math.isfinite(v) and v >= 0
                                                             for v in reach)):
            raise ConfigError("target_overreach", reach, f"{NUM_JOINTS} finite numbers >= 0, or none")

    @classmethod
    def for_task(cls, task: TaskConfig, **changes: float) -> SafetyConfig:
        """The layer for a run whose task filters actions with ``task.action_filter`` and adds its stepping rhythm,
        if any, before the filter (pass the run's task config: a rate bound tighter than what the task's pipeline
        can command would change what the policy's actions do on hardware)."""
        if task.has_rhythm and "target_overreach" not in changes:
            bound = offset_bound(task.gait_lift, task.gait_sway, task.gait_ankle_sway, task.gait_swing, task.gait_turn)
            changes["target_overreach"] = tuple(float(b) for b in bound)
        return cls(action_filter=task.action_filter, **changes)

    @property
    def max_step(self) -> np.ndarray:
        """Largest per-tick change of each joint's target the task's filter can produce (radians)."""
        overreach = np.asarray(self.target_overreach) if self.target_overreach else 0.0
        return (1.0 - self.action_filter) * (JOINT_UPPER - JOINT_LOWER + overreach) * self.rate_margin


@dataclasses.dataclass(frozen=True)
class SafeCommand:
    """What the layer let through at one tick: the targets sent, and why they differ from the request (if so)."""

    targets: np.ndarray
    held: str | None  # one of HOLD_REASONS, or None when the requested command was sent (perhaps clamped)
    clipped: bool  # joint limits or the rate bound changed the request


class SafetyLayer:
    def __init__(self, config: SafetyConfig = SafetyConfig(), initial_pose: np.ndarray = WALK_READY):
        self.config = config
        self._max_step = config.max_step
        self._last = joint_limits.clip(initial_pose)
        self.counts: dict[str, int] = {reason: 0 for reason in (*HOLD_REASONS, "clipped", "sent")}

    @property
    def last_safe(self) -> np.ndarray:
        """The last targets sent: the pose every hold returns to."""
        return self._last.copy()

    def hold_pose(self, measured_joint_pos: np.ndarray) -> None:
        """Re-anchor the hold pose at (clipped) measured joints: after the action module moved the robot."""
        self._last = joint_limits.clip(np.nan_to_num(np.asarray(measured_joint_pos, dtype=np.float64),
                                                     nan=0.0, posinf=0.0, neginf=0.0))

    def filter(self, requested: np.ndarray | None, orientation: np.ndarray | None,
               hold: str | None = None) -> SafeCommand:
        """The command to send this tick. ``requested`` None means no new command arrived in time (the policy is
        late or idle: hold); ``hold`` names an outside reason to hold (``"estop"``, ``"stale_sensors"``);
        ``orientation`` is the IMU's unit quaternion (w, x, y, z) — None or a faulty one holds."""
        reason = hold
        if reason is None and requested is None:
            reason = "no_command"
        if reason is None:
            q = None if orientation is None else np.asarray(orientation, dtype=np.float64)
            if q is None or q.shape != (4,) or not np.all(np.isfinite(q)) \
                    or abs(float(np.linalg.norm(q)) - 1.0) > ORIENTATION_NORM_TOLERANCE:
                reason = "bad_orientation"
            elif inclination(q / np.linalg.norm(q)) > self.config.max_inclination:
                reason = "inclination"
        q = None
        if reason is None:
            q = np.asarray(requested, dtype=np.float64)
            if q.shape != (NUM_JOINTS,):
                raise ValueError(f"joint targets must have shape ({NUM_JOINTS},), got {q.shape}")
            if not np.all(np.isfinite(q)):
                reason = "non_finite"
        if reason is not None:
            self.counts[reason] += 1
            return SafeCommand(self._last.copy(), reason, False)
        limited = joint_limits.clip(q)
        limited = np.clip(limited, self._last - self._max_step, self._last + self._max_step)
        clipped = not np.allclose(limited, q, rtol=0.0, atol=1e-12)
        self.counts["clipped"] += int(clipped)
        self.counts["sent"] += 1
        self._last = limited
        return SafeCommand(limited.copy(), None, clipped)
