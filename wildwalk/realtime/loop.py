"""The 20 Hz control loop between a policy and a real robot: sensors sampled every tick, each command sent as soon
as the policy answers, the last safe command again when it does not.

Why send on the answer rather than at the next tick: the simulated robot (:class:`~wildwalk.robot.sim_op3.SimOP3`)
applies ``act(q)``'s targets at once (after its modelled latency) and returns the frame after the physics step, so
the frame that answers a command shows it acting for most of a period. A loop that queued the command for its next
tick would send it just *after* that tick's sensors were read: every frame would answer the command before, one
whole 50 ms period more delay on hardware than in the simulator the policy trained in (measured through the emulator:
125 ms tracking lag instead of 75 ms, and a calibration biased until commands were shifted by a tick).

Why a loop of its own at all: a real robot does not wait. The loop runs on its own thread on a
:class:`~wildwalk.realtime.ticker.Ticker` (monotonic clock, absolute deadlines) and

1. at every tick reads the newest sensor messages and their age — joint states or IMU older than
   ``stale_after_s`` mean the link or the robot's manager stalled: the tick's frame keeps the previous timestamp
   (the sensors were not read anew; the task flags this as a stalled clock and stops the episode) and the pose is
   held;
2. on :meth:`ControlLoop.submit` passes the consumer's command through the
   :class:`~wildwalk.robot.safety.SafetyLayer` (e-stop, stale sensors, joint limits, rate bound, inclination stop,
   against the newest frame) and sends it, unless a scripted motion owns the joints (the robot's action module);
3. at a tick after a period in which no command went out (the policy is late, or nobody is acting), or while
   the e-stop is set or the sensors are stale, sends the last safe command again — a late policy holds, it never
   leaves the servos without a goal;
4. publishes the tick's frame to whoever waits for it (:meth:`ControlLoop.next_frame`).

It records jitter, sensor age, command lead (how long before the tick's sensor read the command went out) and
deadline misses in :class:`~wildwalk.realtime.stats.LoopStats`. A deadline miss is a command that arrived after the
tick it was meant for (counted when it arrives): the consumer got frame k and its command for tick k+1 came after
tick k+1 had already held.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Callable

import numpy as np

from wildwalk.realtime.estop import EStop
from wildwalk.realtime.stats import LoopStats
from wildwalk.realtime.ticker import Ticker
from wildwalk.robot.base import SensorFrame
from wildwalk.robot.safety import SafeCommand, SafetyLayer


@dataclasses.dataclass(frozen=True)
class SensorReading:
    """The newest sensor values a driver holds, with the monotonic times their messages arrived."""

    joint_pos: np.ndarray
    joint_time: float
    accel: np.ndarray
    gyro: np.ndarray
    orientation: np.ndarray
    imu_time: float
    image: np.ndarray | None = None

    @property
    def oldest_time(self) -> float:
        return min(self.joint_time, self.imu_time)


class LoopStopped(RuntimeError):
    """The control loop was stopped (robot closed) while someone waited for a frame."""


class ControlLoop:
    def __init__(
        self,
        period: float,
        read: Callable[[], SensorReading | None],
        send: Callable[[np.ndarray], None],
        safety: SafetyLayer,
        estop: EStop,
        stale_after_s: float,
        stats: LoopStats | None = None,
    ):
        self.period = period
        self._read, self._send = read, send
        self.safety, self.estop = safety, estop
        self.stale_after_s = stale_after_s
        self.stats = stats or LoopStats(period)
        self._cond = threading.Condition()
        self._send_lock = threading.Lock()  # the safety layer and the wire, shared by the consumer and the tick
        self._sent_at: float | None = None  # when a command last went out in the current period (None: none yet)
        self._frame: SensorFrame | None = None
        self._tick_index = -1  # index of the last completed tick
        self._delivered = -1  # tick index of the last frame handed to the consumer
        self._scripted = False
        self._stale_reason: str | None = "no sensor message yet"
        self.last_command: SafeCommand | None = None
        self._running = True
        self._thread = threading.Thread(target=self._run, name="control-loop", daemon=True)
        self._thread.start()

    # ----- consumer side ----------------------------------------------------------------------------------------
    def submit(self, targets: np.ndarray) -> int:
        """Send joint targets now, through the safety layer (held while the e-stop is set or the sensors are stale;
        not sent while a scripted motion owns the joints). Returns the index of the last completed tick: the next
        tick's frame is the first read after the command went out, the one that answers it."""
        now = time.monotonic()
        with self._cond:
            late = self._tick_index - self._delivered  # ticks that passed since the consumer got its frame
            if self._delivered >= 0 and late > 0:
                self.stats.count("deadline_misses")
                self.stats.count("late_ticks", late)
            index, scripted = self._tick_index, self._scripted
            frame = self._frame
            stale = self._stale_reason if frame is not None else "no sensor frame yet"
            orientation = None if frame is None else frame.orientation
        if not scripted:
            hold = "estop" if self.estop.is_set() else ("stale_sensors" if stale else None)
            self._send_safe(np.array(targets, dtype=np.float64), orientation, hold, now)
        return index

    def next_frame(self, after: int, timeout_s: float) -> SensorFrame:
        """Block until a tick later than ``after`` has completed; return its frame."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while self._running and self._tick_index <= after:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"no control tick within {timeout_s:.2f} s")
                self._cond.wait(left)
            if not self._running:
                raise LoopStopped("control loop stopped")
            self._delivered = self._tick_index
            return self._frame

    def latest(self, timeout_s: float) -> SensorFrame:
        """The last completed tick's frame (waiting for the first one if needed)."""
        with self._cond:
            if self._frame is not None:
                self._delivered = self._tick_index
                return self._frame
            after = self._tick_index
        return self.next_frame(after, timeout_s)

    @property
    def tick_index(self) -> int:
        with self._cond:
            return self._tick_index

    @property
    def stale_reason(self) -> str | None:
        """Why the sensors count as stale right now, or None when they are fresh."""
        return self._stale_reason

    def set_scripted(self, scripted: bool, hold_pose: np.ndarray | None = None) -> None:
        """While scripted, the robot's own motion player owns the joints: ticks go on (sensors, frames, stats) but
        nothing is sent. Leaving it re-anchors the hold pose at ``hold_pose`` (the measured joints)."""
        with self._cond:
            if not scripted and hold_pose is not None:
                with self._send_lock:
                    self.safety.hold_pose(hold_pose)
            self._scripted = scripted

    def stop(self) -> None:
        with self._cond:
            self._running = False
            self._cond.notify_all()
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout=2.0)

    # ----- the loop ---------------------------------------------------------------------------------------------
    def _run(self) -> None:
        ticker = Ticker(self.period)
        while self._running:
            tick = ticker.wait()
            if not self._running:
                break
            try:
                self._tick(tick)
            except Exception as exc:  # never let the loop die silently: hold and report
                self.stats.count("tick_errors")
                self._stale_reason = f"control tick failed: {exc!r}"

    def _tick(self, tick) -> None:
        stats = self.stats
        stats.count("ticks")
        if tick.skipped:
            stats.count("skipped_ticks", tick.skipped)
        stats.record("jitter", tick.jitter)
        reading = self._read()
        now = time.monotonic()
        if reading is None:
            stale = "no sensor message yet"
        else:
            age = now - reading.oldest_time
            stats.record("sensor_age", age)
            stale = f"sensors {age:.3f} s old (limit {self.stale_after_s} s)" if age > self.stale_after_s else None
        self._stale_reason = stale
        if stale:
            stats.count("stale_ticks")
        with self._cond:
            sent_at, self._sent_at = self._sent_at, None
            scripted = self._scripted
        if sent_at is not None:
            stats.record("command_lead", max(0.0, tick.due - sent_at))
        hold = "estop" if self.estop.is_set() else ("stale_sensors" if stale else None)
        if not scripted and (hold or sent_at is None):  # nothing went out this period, or it must not stand
            self._send_safe(None, None if reading is None else reading.orientation, hold, None)
        frame = self._make_frame(reading, now, stale is not None)
        stats.record("tick_work", time.monotonic() - tick.woke)
        with self._cond:
            if frame is not None:
                self._frame = frame
            self._tick_index = tick.index
            self._cond.notify_all()

    def _send_safe(self, requested: np.ndarray | None, orientation: np.ndarray | None, hold: str | None,
                   sent_at: float | None) -> None:
        """One command through the safety layer onto the wire; ``sent_at`` (a consumer's command) marks the period
        as answered, a tick's own hold (None) does not."""
        with self._send_lock:
            command = self.safety.filter(requested, orientation, hold)
            self._send(command.targets)
            self.last_command = command
        if command.held:
            self.stats.count(f"hold_{command.held}")
        if sent_at is not None:
            with self._cond:
                self._sent_at = sent_at

    def _make_frame(self, reading: SensorReading | None, now: float, stale: bool) -> SensorFrame | None:
        if reading is None:
            return self._frame
        previous = self._frame
        # Fresh sensors are stamped with the tick; stale ones keep the previous stamp: they were not read anew.
        t = previous.time if (stale and previous is not None) else now
        return SensorFrame(time=t, joint_pos=reading.joint_pos, accel=reading.accel, gyro=reading.gyro,
                           orientation=reading.orientation, image=reading.image)
