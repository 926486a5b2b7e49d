"""The driver keeps the simulator's timing: through RosOP3 and the emulator over a real ROS master, ``act(q)`` puts
``q`` on the wire before the sensor read of the frame it returns, and that frame shows ``q`` acting as SimOP3's does.

Why it matters: episodes logged on a real robot pair each frame with the command sent before it, and a policy
trained in SimOP3 expects a command to show in the very next frame. A driver that sent ``q`` only at the tick after
``act(q)`` returned answered every command one 50 ms period late (measured: 125 ms tracking lag through ROS against
75 ms in simulation, and a calibration biased until the commands were shifted by one tick)."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from wildwalk.robot import op3_ros_api as api
from wildwalk.robot.joint_limits import WALK_READY
from wildwalk.robot.transport import RosTransport, message_class

pytestmark = pytest.mark.filterwarnings("ignore:notifyAll:DeprecationWarning")

JOINTS = [0, 2]  # head pan and left shoulder pitch: light, unloaded, far from their limits
STEP = 0.2  # rad, inside the safety layer's rate bound (0.57 rad per tick for both)
HOLD = 6  # ticks per level: the servo settles within four
STEPS = 8


class Wire:
    """Arrival times (monotonic, this process) of the driver's goals and of the emulator's joint states."""

    def __init__(self):
        self.t = RosTransport("wildwalk_test")
        self.goals: list[tuple[float, np.ndarray]] = []
        self.states: list[float] = []
        self._lock = threading.Lock()
        self.t.subscribe(api.SET_JOINT_STATES, message_class("sensor_msgs/JointState"), self._on_goal)
        self.t.subscribe(api.PRESENT_JOINT_STATES, message_class("sensor_msgs/JointState"), self._on_state)

    def _on_goal(self, msg) -> None:
        with self._lock:
            self.goals.append((time.monotonic(), np.array(msg.position)))

    def _on_state(self, msg) -> None:  # noqa: ARG002
        with self._lock:
            self.states.append(time.monotonic())

    def first_goal(self, q: np.ndarray, after: float) -> float | None:
        """When ``q`` (as the driver encodes it) first arrived after ``after``; None if it did not."""
        sent = np.array(api.joint_state_msg(q).position)
        with self._lock:
            return next((t for t, position in self.goals if t > after and np.allclose(position, sent)), None)

    def state_between(self, t0: float, t1: float) -> bool:
        with self._lock:
            return any(t0 < t < t1 for t in self.states)

    def close(self) -> None:
        self.t.close()


def _step_responses(robot, steps: int, on_step=None) -> np.ndarray:
    """(steps, 3, len(JOINTS)): each step's response (towards its new target, rad) in the first three frames that
    ``act`` returned from the step's first command on; ``on_step(target, before, frame)`` sees each first frame."""
    low, high = WALK_READY.copy(), WALK_READY.copy()
    high[JOINTS] += STEP
    for _ in range(HOLD):
        robot.act(low)
    out = []
    for i in range(steps):
        target, sign = (high, 1.0) if i % 2 == 0 else (low, -1.0)
        start = robot.observe().joint_pos[JOINTS]
        before = time.monotonic()
        frames = [robot.act(target) for _ in range(HOLD)]
        if on_step is not None:
            on_step(target, before, frames[0])
        out.append([sign * (f.joint_pos[JOINTS] - start) for f in frames[:3]])
    return np.array(out)


def test_the_frame_after_a_command_shows_it_as_in_the_simulator(robot):
    from wildwalk.robot.sim_op3 import SimConfig, SimOP3

    sim = SimOP3(SimConfig(camera=False, sensor_noise=False), seed=0)
    try:
        expected = _step_responses(sim, 2).mean(axis=0)  # the simulator: about 35, 140, 210 mrad of 200
    finally:
        sim.close()
    assert expected[0].min() > 0.1 * STEP and expected[1].min() > 0.5 * STEP  # the reference itself is a step
    wire = Wire()
    time.sleep(1.0)  # the subscriptions connect
    seen = []  # per step: (the goal was on the wire before the frame's read, the emulator published in between)

    def on_step(target, before, frame):
        arrived = wire.first_goal(target, before)
        on_time = arrived is not None and arrived < frame.time
        seen.append((on_time, on_time and wire.state_between(arrived, frame.time)))

    try:
        got = _step_responses(robot, STEPS, on_step)
    finally:
        wire.close()
    on_time = np.array([s[0] for s in seen])
    # The command goes out when act is called, before the read of the frame act returns (the old driver sent it
    # at the following tick: never before). Most, not all: a loaded machine may delay a delivery past the tick.
    assert on_time.mean() >= 0.75, seen
    # Where the emulator also stepped in time (it cannot keep real time on an overloaded machine), the first frame
    # shows the command moving the joints as much as SimOP3's first frame does (not merely the encoders' ~1 mrad
    # noise: the old driver's first frame still showed the previous command's settling).
    kept_up = np.array([s[1] for s in seen])
    if kept_up.sum() < 3:
        pytest.skip(f"the emulator kept real time on only {kept_up.sum()} of {STEPS} steps (machine overloaded)")
    response = np.median(got[kept_up], axis=0)
    assert np.all(np.abs(response[0] - expected[0]) < 0.5 * expected[0]), (response, expected, seen)
