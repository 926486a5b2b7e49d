"""A fixed-rate schedule on the monotonic clock: tick k is due at t0 + k·period, never "period after the last one".

Why absolute deadlines: sleeping a period after each iteration lets every iteration's work and every late wake-up
add up, so a nominal 20 Hz loop drifts to 19.x Hz and its phase wanders against the robot's. With absolute
deadlines a late tick is followed by an early one and the mean rate stays exact; a tick that is later than a whole
period is *skipped* (counted), not run twice in a row, so the loop never bursts to catch up.
"""

from __future__ import annotations

import dataclasses
import time


@dataclasses.dataclass(frozen=True)
class Tick:
    index: int  # the schedule slot (skipped slots leave gaps)
    due: float  # monotonic time the tick was scheduled for
    woke: float  # monotonic time it actually started
    skipped: int  # slots missed since the previous tick (0 normally)

    @property
    def jitter(self) -> float:
        """Seconds late (>= 0): how much later than scheduled this tick began."""
        return max(0.0, self.woke - self.due)


class Ticker:
    def __init__(self, period: float, clock=time.monotonic, sleep=time.sleep):
        if not period > 0:
            raise ValueError(f"period must be > 0, got {period}")
        self.period = float(period)
        self._clock, self._sleep = clock, sleep
        self._t0 = clock()
        self._next = 0

    def wait(self) -> Tick:
        """Sleep until the next due slot and return it (immediately, when already late)."""
        due = self._t0 + self._next * self.period
        now = self._clock()
        if now < due:
            self._sleep(due - now)
            now = self._clock()
        late_slots = int((now - due) // self.period)  # whole periods late: those slots are skipped
        index = self._next + late_slots
        due = self._t0 + index * self.period
        self._next = index + 1
        return Tick(index=index, due=due, woke=now, skipped=late_slots)
