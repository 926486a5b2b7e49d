"""Turning in place between reset-free episodes, on the real MuJoCo OP3: the scripted step cycle turns the way
asked, by about the angle asked (measured from the gyro alone), without a fall and without walking away."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wildwalk.robot.joint_limits import JOINT_LOWER, JOINT_UPPER, WALK_READY
from wildwalk.robot.motions import KeyframePlayer, turn_step
from wildwalk.robot.sim_op3 import SimConfig, SimOP3
from wildwalk.task.attitude import rotation_matrix, yaw_of
from wildwalk.task.config import TaskConfig
from wildwalk.task.env import OP3CourtEnv
from wildwalk.task.turn import TurnController


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


@pytest.mark.parametrize("direction", [1, -1])
def test_turn_step_stays_inside_the_safe_ranges(direction):
    """Played through Robot.act, the cycle must not depend on the safe-range clipping for its shape: every
    keyframe target is inside the ranges except where the ranges deliberately cut the stance hip's roll."""
    motion = turn_step(direction)
    player = KeyframePlayer(motion, WALK_READY)
    assert player.duration == pytest.approx(0.9)
    for kf in motion.keyframes:
        pose = np.asarray(kf.pose)
        outside = (pose < JOINT_LOWER - 1e-9) | (pose > JOINT_UPPER + 1e-9)
        assert set(np.flatnonzero(outside)) <= {9, 15}, np.flatnonzero(outside)  # hip rolls only
    np.testing.assert_allclose(motion.keyframes[-1].pose, WALK_READY, atol=1e-12)  # ends where it started


@pytest.mark.parametrize("context", ["nominal", "robot3"])
@pytest.mark.parametrize("angle_deg", [100.0, -100.0])
def test_turns_by_the_angle_asked_without_falling(context, angle_deg):
    robot = SimOP3(SimConfig(camera=False, context=context), seed=1)
    try:
        frame = robot.observe()
        pos0, quat0 = robot.true_pose()  # PRIVILEGED: the test's ground truth only
        report = TurnController(TaskConfig()).turn(robot, frame, math.radians(angle_deg))
        pos1, quat1 = robot.true_pose()
        true_turn = _wrap(yaw_of(quat1) - yaw_of(quat0))
        assert not report.aborted
        assert np.sign(true_turn) == np.sign(angle_deg)
        # Stops within about one cycle (~23 degrees) of the target, and the gyro's count agrees with the truth.
        assert abs(math.degrees(true_turn) - angle_deg) < 30.0, (math.degrees(true_turn), report.as_info())
        assert abs(report.turned - true_turn) < math.radians(10.0)
        assert rotation_matrix(quat1)[2, 2] > math.cos(math.radians(15.0))  # upright
        assert np.linalg.norm(pos1[:2] - pos0[:2]) < 0.12  # in place
        assert report.duration_s == pytest.approx(0.9 * report.cycles, abs=0.06)
    finally:
        robot.close()


def test_reset_free_episodes_start_in_a_new_direction():
    """Between reset-free episodes the robot turns (not teleports): its position stays, its heading changes by the
    turn reported in info, and nothing of the turn is an env step. With reset_turn="none" it does not turn."""
    for turn_mode in ("random", "none"):
        env = OP3CourtEnv(agent="blind", seed=5, config=TaskConfig(reset_turn=turn_mode, max_episode_steps=20))
        try:
            env.reset(seed=5)
            for _ in range(3):
                for _ in range(20):
                    _, _, terminated, truncated, info = env.step(np.zeros(20, np.float32))
                    if terminated or truncated:
                        break
                before = info["eval"]
                _, info = env.reset()
                after = info["eval"]
                assert info["steps"] == 0
                moved = np.linalg.norm(after["position"][:2] - before["position"][:2])
                assert moved < 0.15  # no teleport
                dyaw = _wrap(after["yaw"] - before["yaw"])
                if turn_mode == "none":
                    assert info["turn"] is None and abs(dyaw) < math.radians(5)
                else:
                    assert info["turn"] is not None and not info["turn"]["aborted"]
                    assert abs(info["turn"]["target"]) >= math.radians(TaskConfig().turn_min_deg)
                    assert abs(dyaw - info["turn"]["turned"]) < math.radians(15)
                    assert abs(dyaw) > math.radians(15)
        finally:
            env.close()


def test_turn_settings_are_validated():
    from wildwalk.errors import ConfigError

    with pytest.raises(ConfigError, match="reset_turn"):
        TaskConfig(reset_turn="spin")
    with pytest.raises(ConfigError, match="turn_min_deg"):
        TaskConfig(turn_min_deg=200.0, turn_max_deg=180.0)
    with pytest.raises(ConfigError, match="direction"):
        turn_step(0)
