"""The paper's rate limiter: gradient steps never exceed ``ratio`` × environment steps collected.

Why it exists: without it a fast learner overfits a small replay and a slow one wastes the robot's time; with it
the number of updates per sample is fixed and runs are comparable. Who waits: on a real robot the learner waits
and the robot never does (a robot standing still mid-walk is worse than a slightly stale policy). In simulation
``actors_wait=True`` makes actors wait at episode boundaries until the learner has taken every step it is owed,
so the ratio is exact at every episode start.

Arithmetic is exact (``fractions.Fraction``) so that e.g. ratio 0.1 never lets a float rounding error grant or
withhold a step: the learner may take step number s + 1 only if s + 1 ≤ ratio × env_steps and
env_steps ≥ min_replay_steps.
"""

from __future__ import annotations

import threading
from fractions import Fraction


class RateLimiter:
    """Counts env steps (inserted) and SGD steps (granted) and blocks whichever side must wait."""

    def __init__(
        self,
        sgd_per_env_step: float = 0.25,
        min_replay_steps: int = 1000,
        actors_wait: bool = False,
        env_steps: int = 0,
        sgd_steps: int = 0,
    ):
        if not sgd_per_env_step > 0:
            raise ValueError(f"sgd_per_env_step must be > 0, got {sgd_per_env_step}")
        self.ratio = Fraction(sgd_per_env_step).limit_denominator(10**6)
        self.min_replay_steps = int(min_replay_steps)
        self.actors_wait = bool(actors_wait)
        self._env_steps = int(env_steps)
        self._sgd_steps = int(sgd_steps)
        self._closed = False
        self._cond = threading.Condition()

    # ---------------------------------------------------------------- counters
    @property
    def env_steps(self) -> int:
        return self._env_steps

    @property
    def sgd_steps(self) -> int:
        return self._sgd_steps

    def allowed_sgd_steps(self) -> int:
        """How many SGD steps the env steps so far entitle the learner to in total."""
        if self._env_steps < self.min_replay_steps:
            return 0
        return int(self.ratio * self._env_steps)  # floor of an exact rational

    def _learner_may_step(self) -> bool:
        return self._sgd_steps + 1 <= self.allowed_sgd_steps()

    def _actor_may_proceed(self) -> bool:
        # Actors wait only once the learner is allowed to run, and only while it still owes steps.
        return not self.actors_wait or self._sgd_steps >= self.allowed_sgd_steps()

    # ---------------------------------------------------------------- actor side
    def add_env_steps(self, n: int) -> None:
        """Count ``n`` new environment steps (call when an episode has entered replay). Never blocks."""
        with self._cond:
            self._env_steps += int(n)
            self._cond.notify_all()

    def wait_for_actor(self, timeout: float | None = None) -> bool:
        """Block an actor before an episode while it must let the learner catch up (only if ``actors_wait``).

        Returns False if the limiter was closed or the timeout passed while waiting.
        """
        with self._cond:
            ok = self._cond.wait_for(lambda: self._closed or self._actor_may_proceed(), timeout)
            return bool(ok) and not self._closed

    # ---------------------------------------------------------------- learner side
    def acquire_sgd_step(self, timeout: float | None = None) -> bool:
        """Block until one more SGD step is allowed, then count it. False on close or timeout (no step taken)."""
        with self._cond:
            ok = self._cond.wait_for(lambda: self._closed or self._learner_may_step(), timeout)
            if not ok or self._closed:
                return False
            self._sgd_steps += 1
            self._cond.notify_all()
            return True

    def acquire_sgd_steps(self, max_steps: int, timeout: float | None = None) -> int:
        """Block until at least one SGD step is allowed, then count and return as many as are allowed, up to
        ``max_steps`` (0 on close or timeout). Lets the learner run its steps in chunks of one jitted call."""
        with self._cond:
            ok = self._cond.wait_for(lambda: self._closed or self._learner_may_step(), timeout)
            if not ok or self._closed:
                return 0
            n = min(int(max_steps), self.allowed_sgd_steps() - self._sgd_steps)
            self._sgd_steps += n
            self._cond.notify_all()
            return n

    def close(self) -> None:
        """Wake every waiter; afterwards nobody blocks and no SGD step is granted."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    @property
    def closed(self) -> bool:
        return self._closed

    def state_dict(self) -> dict:
        return {"env_steps": self._env_steps, "sgd_steps": self._sgd_steps}
