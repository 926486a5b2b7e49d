"""From the policy's action in [-1, 1]^20 to safe joint targets: scale, exponential filter, clip again.

Scaling is piecewise linear about the walk-ready pose: a = 0 commands walk-ready (ROBOTIS page 9), a = −1 the
lower and a = +1 the upper end of each joint's safe range (``wildwalk.robot.joint_limits``). A fresh policy with
zero-mean actions therefore explores around a standing pose rather than around the middle of each range, which
for the knees and hips would be a crouch or a split.

The filter, u_t = α u_{t−1} + (1 − α) a_t, smooths the jumps that a Gaussian policy's independent samples would
otherwise send to the servos (the paper protects the hardware with it, and includes the filtered commands in the
observation to make the resulting delay observable). DeepMind used α = 0.8 on the OP3 at 40 Hz, a time constant
of τ = −Δt / ln α = 0.025 / 0.223 = 112 ms. The same smoothing at our 20 Hz needs α = 0.8² = 0.64 (default in
``TaskConfig.action_filter``): equal bandwidth in seconds, so the servos see the same smoothness, while a policy
can still move a joint most of the way (87%) to a new target in 0.25 s — fast enough for a 2-3 Hz step cycle.

The reach about walk-ready can be narrowed (``TaskConfig.action_max_offset``, radians): ±1 then commands at most
that far from walk-ready on each joint (never past the joint's safe range). Sample-efficient locomotion work
restricts the action space about a nominal pose this way (Smith et al. 2022, "A Walk in the Park"; APRL, 2023):
early exploration then cannot fling the arms or fold a leg far enough to throw the robot over, and a learned gait
cannot rely on the extreme, saturated targets that walk fast but fall. The clip after the filter still uses the
whole safe ranges, because the filter starts from measured joint positions, which after a get-up may lie outside
the narrowed band: the command then moves into the band at the filter's pace instead of jumping.

Clipping after filtering is a safety net: a convex combination of in-range targets is in range, but the filter's
state is initialised from measured joint positions, which (after a fall or a get-up) may lie outside the safe
ranges.
"""

from __future__ import annotations

import numpy as np


class ActionScaler:
    """Maps actions in [-1, 1] to joint targets in [lower, upper], with 0 ↦ ``center`` (piecewise linear)."""

    def __init__(self, lower: np.ndarray, upper: np.ndarray, center: np.ndarray):
        self.lower = np.asarray(lower, dtype=np.float64)
        self.upper = np.asarray(upper, dtype=np.float64)
        self.center = np.asarray(center, dtype=np.float64)
        if not (self.lower.shape == self.upper.shape == self.center.shape):
            raise ValueError("lower, upper and center must have the same shape")
        if not np.all((self.lower <= self.center) & (self.center <= self.upper) & (self.lower < self.upper)):
            raise ValueError("need lower <= center <= upper and lower < upper for every joint")

    def __call__(self, action: np.ndarray) -> np.ndarray:
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        above = self.center + a * (self.upper - self.center)
        below = self.center + a * (self.center - self.lower)
        return np.where(a >= 0, above, below)

    def inverse(self, targets: np.ndarray) -> np.ndarray:
        """The action that commands ``targets`` (clipped into range): for scripted motions and tests."""
        q = np.clip(np.asarray(targets, dtype=np.float64), self.lower, self.upper)
        dq = q - self.center
        # Each half divided only where it has a range (a centre on a range end leaves that half empty: 0 there).
        up = np.divide(dq, self.upper - self.center, out=np.zeros_like(dq), where=self.upper > self.center)
        down = np.divide(dq, self.center - self.lower, out=np.zeros_like(dq), where=self.center > self.lower)
        return np.where(q >= self.center, up, down)


class ExponentialFilter:
    """u_t = α u_{t−1} + (1 − α) x_t, started from a given state (measured joint positions at episode start)."""

    def __init__(self, alpha: float, size: int):
        if not 0.0 <= alpha < 1.0:
            raise ValueError(f"filter coefficient must be in [0, 1), got {alpha}")
        self.alpha = float(alpha)
        self.state = np.zeros(size)

    def reset(self, state: np.ndarray) -> None:
        self.state = np.array(state, dtype=np.float64)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        self.state = self.alpha * self.state + (1.0 - self.alpha) * np.asarray(x, dtype=np.float64)
        return self.state.copy()


def reach(lower: np.ndarray, upper: np.ndarray, center: np.ndarray, max_offset: float) -> tuple[np.ndarray, np.ndarray]:
    """The targets reachable within ``max_offset`` radians of ``center``, inside [lower, upper]."""
    if not (isinstance(max_offset, int | float) and max_offset > 0):
        raise ValueError(f"max_offset must be a number > 0 (radians), got {max_offset!r}")
    center = np.asarray(center, dtype=np.float64)
    return np.maximum(lower, center - max_offset), np.minimum(upper, center + max_offset)


class SafeActionPipeline:
    """scale → filter → clip: the only path by which the policy's actions reach the robot."""

    def __init__(self, lower: np.ndarray, upper: np.ndarray, center: np.ndarray, alpha: float,
                 max_offset: float = np.pi):
        self.lower = np.asarray(lower, dtype=np.float64)
        self.upper = np.asarray(upper, dtype=np.float64)
        self.scaler = ActionScaler(*reach(self.lower, self.upper, center, max_offset), center)
        self.filter = ExponentialFilter(alpha, self.scaler.lower.shape[0])

    def reset(self, measured_joint_pos: np.ndarray) -> None:
        """Start the filter where the joints are, so the first command does not jerk them towards anything."""
        self.filter.reset(measured_joint_pos)

    def __call__(self, action: np.ndarray, offset: np.ndarray | None = None) -> np.ndarray:
        """``offset``: radians added to the scaled targets before the filter (a gait rhythm,
        :mod:`wildwalk.task.gait_prior`); the filter and the clip to the safe ranges apply to the sum."""
        a = np.asarray(action, dtype=np.float64)
        if not np.all(np.isfinite(a)):
            raise ValueError("action contains NaN or inf")
        targets = self.scaler(a)
        if offset is not None:
            targets = targets + offset
        filtered = self.filter(targets)
        command = np.clip(filtered, self.lower, self.upper)
        self.filter.state = command.copy()  # the filter continues from what was actually sent
        return command
