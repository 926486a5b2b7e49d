"""RosOP3 against the emulator over a real ROS master: sensors in, commands out, a get-up page, the task unchanged."""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest

from wildwalk.robot.base import Robot
from wildwalk.robot.joint_limits import WALK_READY
from wildwalk.task.attitude import inclination

pytestmark = pytest.mark.filterwarnings("ignore:notifyAll:DeprecationWarning")


def test_sensors_arrive(robot):
    assert isinstance(robot, Robot)
    frames = [robot.act(WALK_READY) for _ in range(10)]
    f = frames[-1]
    assert f.is_finite()
    assert f.joint_pos.shape == (20,)
    assert np.max(np.abs(f.joint_pos - WALK_READY)) < 0.15  # standing in walk-ready
    assert abs(np.linalg.norm(f.accel) - 9.81) < 1.0  # at rest: the accelerometer measures gravity
    assert math.degrees(inclination(f.orientation)) < 15  # the shared filter says upright
    assert f.image is not None and f.image.shape == (64, 64, 3) and f.image.dtype == np.uint8
    assert f.image.std() > 5  # a real picture of the court, not a blank
    times = np.array([fr.time for fr in frames])
    assert np.all(np.diff(times) > 0)  # every tick read fresh sensors
    assert 0.02 < np.median(np.diff(times)) < 0.1  # at about 20 Hz
    age = robot.stats.summary()["sensor_age_ms"]
    assert age["p50"] < 300


def test_commands_move_the_simulated_joints(robot):
    start = robot.observe().joint_pos
    target = WALK_READY.copy()
    target[0] = 0.5  # head pan: look left
    target[2] = 0.5  # left shoulder pitch
    for _ in range(30):
        frame = robot.act(target)
    moved = frame.joint_pos
    assert abs(moved[0] - 0.5) < 0.05 and abs(start[0] - 0.5) > 0.3
    assert abs(moved[2] - 0.5) < 0.08
    assert robot.safety.counts["sent"] >= 25


def test_a_get_up_page_runs_and_the_robot_stands(robot, control):
    control.reset("front")
    for _ in range(40):  # 2 s: lying, and the orientation filter has followed
        frame = robot.act(WALK_READY)
    assert math.degrees(inclination(frame.orientation)) > 60
    start = time.monotonic()
    frame = robot.stand_up(122)
    took = time.monotonic() - start
    page = robot.last_page
    assert page.started and page.finished and not page.braked
    assert took > 2.5  # the page's real duration (3.0 s), not an instant
    hold = frame.joint_pos.copy()
    for _ in range(20):
        frame = robot.act(hold)
    assert math.degrees(inclination(frame.orientation)) < 25  # the robot's own IMU says it stands
    deadline = time.monotonic() + 2
    while control.pose is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert control.pose is not None and control.pose[0][2] > 0.2  # PRIVILEGED check: torso well off the floor


def test_an_estop_brakes_a_get_up_in_progress(robot, control):
    control.reset("back")
    for _ in range(20):
        robot.act(WALK_READY)
    timer = threading.Timer(0.8, robot.estop.trigger, args=("test",))
    timer.start()
    start = time.monotonic()
    frame = robot.stand_up(123)
    timer.join()
    assert robot.last_page.braked and time.monotonic() - start < 2.5  # cut short, not played to its end
    assert frame.is_finite()
    assert robot.act(WALK_READY) is not None and robot.loop.last_command.held == "estop"
    robot.estop.clear()


def test_task_env_runs_unchanged_on_the_driver(robot):
    from wildwalk.task.env import OP3CourtEnv

    env = OP3CourtEnv(agent="vision", robot=robot)
    obs, info = env.reset()
    assert obs["pixels"].shape == (2, 64, 64, 3) and np.all(np.isfinite(obs["proprio"]))
    for _ in range(10):
        obs, reward, terminated, truncated, info = env.step(np.zeros(20, np.float32))
        assert info["sensor_fault"] is None and np.isfinite(reward) and not terminated
    env.close()  # the robot belongs to the fixture: the env must not close it
    assert robot.act(WALK_READY).is_finite()


def test_the_reset_free_turn_runs_unchanged_on_the_driver(robot, control):
    """The turn between reset-free episodes goes through RosOP3.act (safety layer in the loop) at the real
    robot's pace, and the emulated robot really turns, the way and about as far as the gyro says."""
    from wildwalk.task.attitude import yaw_of
    from wildwalk.task.config import TaskConfig
    from wildwalk.task.turn import TurnController

    deadline = time.monotonic() + 2
    while control.pose is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert control.pose is not None
    yaw0 = yaw_of(control.pose[1])
    report = TurnController(TaskConfig()).turn(robot, robot.observe(), math.radians(-60))
    for _ in range(10):  # the emulator's true pose catches up
        robot.act(WALK_READY)
    turned = (yaw_of(control.pose[1]) - yaw0 + math.pi) % (2 * math.pi) - math.pi
    assert not report.aborted and report.cycles >= 2
    assert math.degrees(turned) < -30, (math.degrees(turned), report.as_info())  # to the right, most of the way
    assert abs(turned - report.turned) < math.radians(20)
    assert math.degrees(inclination(robot.observe().orientation)) < 20
    assert robot.safety.counts["sent"] > 30
