"""The stand-up controller's decisions, on scripted sensor streams: when it stops waiting, how often it tries, what
it reports.

The get-ups themselves are tested on the simulated robot (test_task_standup.py); what those runs cannot pin down is
the exact count of frames the controller waits — whether a robot still rocking after a fall is judged too early,
or one at rest is kept waiting for seconds on every fall of a days-long run. The robot here replays a given gyro
stream (data, like the synthetic frames of conftest.py) and records what it was sent. Each test names the
mutations of ``wildwalk/task/standup.py`` it fails on (``make mutation``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from wildwalk.robot.base import SensorFrame
from wildwalk.robot.joint_limits import JOINT_LOWER, JOINT_UPPER, WALK_READY
from wildwalk.task.config import TaskConfig
from wildwalk.task.standup import PAGE_FRONT, StandUpController

CONFIG = TaskConfig()  # settle when the gyro stays below 0.5 rad/s for 4 frames
UPRIGHT = np.array([1.0, 0.0, 0.0, 0.0])
FACE_DOWN = np.array([math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0])  # pitched 90° forward


class ReplayedRobot:
    """Returns frames whose gyro norms come from a list (then ``tail`` for ever); stand-ups end in ``after_standup``."""

    control_dt = 0.05

    def __init__(self, gyro_norms, tail=0.0, orientation=UPRIGHT, after_standup=UPRIGHT):
        self.norms, self.tail = list(gyro_norms), tail
        self.orientation, self.after_standup = orientation, after_standup
        self.time, self.sent, self.pages = 10.0, [], []

    def _frame(self, norm: float) -> SensorFrame:
        return SensorFrame(time=self.time, joint_pos=np.array(WALK_READY) + 1.5, accel=np.array([0.0, 0.0, 9.81]),
                           gyro=np.array([norm, 0.0, 0.0]), orientation=self.orientation, image=None)

    def observe(self) -> SensorFrame:
        return self._frame(self.tail)

    def act(self, targets):
        self.sent.append(np.array(targets))
        self.time += self.control_dt
        return self._frame(self.norms.pop(0) if self.norms else self.tail)

    def stand_up(self, page: int) -> SensorFrame:
        self.pages.append(page)
        self.time += 4.0
        self.orientation = self.after_standup
        return self._frame(self.tail)

    def close(self) -> None:
        pass


def settle_acts(gyro_norms, tail=0.0, max_s=1.5, **kwargs) -> int:
    robot = ReplayedRobot(gyro_norms, tail)
    StandUpController(CONFIG).settle(robot, robot.observe(), max_s, **kwargs)
    return len(robot.sent)


def test_it_waits_for_exactly_four_quiet_frames_in_a_row():
    """Kills: the count starting at 1, counting by 2 or down, `>` for `>=`, `or` for `and`, `continue` for `break`,
    a noisy frame resetting the count to 1, `<=` for `<` against the threshold, the default minimum wait 0 → 1 s."""
    assert settle_acts([]) == 4
    assert settle_acts([0.0, 0.0, 0.0, 0.9]) == 8  # a jolt after three quiet frames starts the count again
    assert settle_acts([0.0, CONFIG.standup_settle_gyro, 0.0, 0.0, 0.0]) == 6  # exactly the threshold is not quiet
    assert settle_acts([2.0] * 5) == 9


def test_it_holds_at_least_the_minimum_time():
    """Kills: the minimum in steps computed with `*`, `step - 1`, `step + 2`, `>` for `>=`, `+ 1e-9` for `- 1e-9`."""
    assert settle_acts([], min_s=0.5) == 10  # 0.5 s at 20 Hz, although quiet from the first frame
    assert settle_acts([2.0] * 12, min_s=0.5) == 16  # the quiet frames then count after the minimum


def test_it_gives_up_waiting_after_the_maximum_time():
    """Kills: the maximum in steps computed with `*`, `max(2, …)`, `+ 1e-9` for `- 1e-9`."""
    assert settle_acts([], tail=2.0, max_s=0.3) == 6
    assert settle_acts([], tail=2.0, max_s=0.01) == 1  # always at least one frame


def test_it_holds_the_measured_pose_clipped_into_the_safe_ranges():
    robot = ReplayedRobot([])
    StandUpController(CONFIG).settle(robot, robot.observe(), 1.5)
    expected = np.clip(np.array(WALK_READY) + 1.5, JOINT_LOWER, JOINT_UPPER)
    assert all(np.array_equal(t, expected) for t in robot.sent)


def test_a_robot_that_never_gets_up_is_tried_exactly_the_configured_number_of_times():
    """Kills: `<=` for `<` on the attempts; the duration measured with `+ start`; the initial tilt not recorded."""
    robot = ReplayedRobot([], orientation=FACE_DOWN, after_standup=FACE_DOWN)
    start = robot.time
    report = StandUpController(CONFIG).recover(robot)
    assert robot.pages == [PAGE_FRONT] * CONFIG.standup_attempts
    assert not report.success and report.attempts == CONFIG.standup_attempts
    assert report.duration_s == pytest.approx(robot.time - start)
    assert report.initial_inclination == pytest.approx(math.pi / 2)
    info = report.as_info()
    assert info["initial_inclination"] == pytest.approx(math.pi / 2)
    assert info["final_inclination"] == pytest.approx(math.pi / 2)
    with pytest.raises(dataclasses.FrozenInstanceError):
        report.success = True  # a report is a record of what happened


def test_a_robot_that_gets_up_is_judged_after_holding_the_final_pose():
    robot = ReplayedRobot([], orientation=FACE_DOWN, after_standup=UPRIGHT)
    report = StandUpController(CONFIG).recover(robot)
    assert report.success and robot.pages == [PAGE_FRONT]
    # 4 quiet frames of settling before, then at least standup_check_s (10 frames) after the get-up
    assert len(robot.sent) == 4 + int(round(CONFIG.standup_check_s / robot.control_dt))
    assert report.final_inclination == pytest.approx(0.0)
