"""The stand-up controller on the simulated OP3: front and back falls, and a small sample of random falls."""

from __future__ import annotations

import pytest

from wildwalk.robot.sim_op3 import SimConfig, SimOP3
from wildwalk.task.attitude import inclination
from wildwalk.task.config import TaskConfig
from wildwalk.task.standup import PAGE_BACK, PAGE_FRONT, StandUpController, choose_page
from wildwalk.task.standup_eval import measure_standup_rate

CFG = TaskConfig()


@pytest.mark.parametrize("side,page", [("front", PAGE_FRONT), ("back", PAGE_BACK)])
@pytest.mark.parametrize("seed", [0, 1])
def test_gets_up_from_lying(side, page, seed):
    robot = SimOP3(SimConfig(camera=False), seed=seed)
    try:
        frame = robot.lie_down(side)  # PRIVILEGED test set-up: the robot lying flat
        assert inclination(frame.orientation) > CFG.max_inclination
        assert choose_page(frame) == page  # front/back told apart from the IMU alone
        report = StandUpController(CFG).recover(robot, frame)
        assert report.success, report.as_info()
        assert report.pages[0] == page
        assert report.attempts <= CFG.standup_attempts
        _, quat = robot.true_pose()  # PRIVILEGED check that the IMU's verdict is true
        assert inclination(quat) < CFG.standup_upright_inclination
    finally:
        robot.close()


def test_upright_robot_is_left_alone():
    robot = SimOP3(SimConfig(camera=False), seed=0)
    try:
        report = StandUpController(CFG).recover(robot)
        assert report.success and report.attempts == 0 and report.pages == ()
    finally:
        robot.close()


def test_random_falls_small_sample():
    """The CI-sized version of the 200-fall measurement (``python -m wildwalk.task.standup_eval``)."""
    result = measure_standup_rate(falls=12, seed=3)
    assert result["falls"] == 12
    assert result["rate"] >= 10 / 12, result
