"""The env pays exactly what :class:`wildwalk.task.reward.RewardFunction` computes from the env's own measurements.

The reward's tests (test_task_reward.py) test the function; this test ties the env to it, on a robot that walks,
turns, tilts and falls, so that a measurement wired wrongly into the reward (the heading change, the support
height, the tilt, the fall flag) fails here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from wildwalk.robot.base import CONTROL_DT
from wildwalk.robot.joint_limits import WALK_READY
from wildwalk.task import reward as R
from wildwalk.task.config import TaskConfig
from wildwalk.task.env import OP3CourtEnv

SPIN = 2.0  # rad/s about the vertical: 1 rad of heading change per 0.5 s window
TILT_FROM, TILT_PER_STEP = 25, math.radians(4)  # upright until step 25, then toppling forward: past 60° at step 41


class ScriptedRobot:
    """A robot seen through the Robot protocol whose sensor frames follow a script: standing still until ``go``,
    then legs swinging back (the torso moving forward over the feet) while the gyro turns it, then toppling."""

    control_dt = CONTROL_DT
    image_size = 64

    def __init__(self, make_frame, quat):
        self.make_frame, self.quat = make_frame, quat
        self.t, self.k, self.moving = 0.0, 0, False

    def _frame(self):
        if not self.moving:
            return self.make_frame(self.t, joint_pos=WALK_READY)
        q = np.array(WALK_READY)
        q[[10, 12]] += (0.01 * self.k, -0.01 * self.k)  # hip pitch back, ankle compensating: a left stance step
        q[[16, 18]] += (-0.01 * self.k, 0.01 * self.k)
        tilt = max(0, self.k - TILT_FROM) * TILT_PER_STEP
        return self.make_frame(self.t, joint_pos=q, gyro=(0.0, 0.0, SPIN), orientation=self.quat([0, 1, 0], tilt))

    def observe(self):
        return self._frame()

    def act(self, joint_targets):
        self.t += self.control_dt
        self.k += self.moving
        return self._frame()

    def stand_up(self, page):
        return self.act(None)

    def close(self):
        pass


def test_the_env_pays_the_reward_function_of_its_own_measurements(make_frame, quat):
    """Mutations killed: the heading change replaced by 0 where the env calls the reward (the turning penalty
    gone from every reward), the gate fed another support height or tilt, the fall flag not passed, the window
    not reset between episodes."""
    config = TaskConfig(fall_penalty=3.0)
    robot = ScriptedRobot(make_frame, quat)
    env = OP3CourtEnv(agent="blind", robot=robot, config=config)
    reference = R.RewardFunction(config, CONTROL_DT)
    for episode in range(2):  # the second episode checks that the env's window starts empty again
        env.reset()
        reference.reset()
        robot.moving, robot.k = True, 0
        rows = []
        for _ in range(60):
            _, reward, terminated, truncated, info = env.step(np.zeros(20, np.float32))
            expected = reference.step(info["velocity_estimate"][0], info["support_height"],
                                      math.cos(info["inclination"]), info["heading_change"], terminated)
            assert reward == pytest.approx(expected.reward, abs=1e-9)
            assert info["reward_terms"] == pytest.approx(R.as_dict(expected.terms), abs=1e-12)
            rows.append((reward, info["velocity_estimate"][0], info["heading_change"], info["support_height"]))
            if terminated or truncated:
                break
        robot.moving = False
        assert terminated and not truncated and robot.k == TILT_FROM + 16  # fell, as scripted
        assert reward == pytest.approx(expected.reward) and expected.fall_penalty == 3.0
        rows = np.array(rows)
        # Upright and turning steady (steps 12-24): worked out by hand from the script, not from the reward code.
        for k in range(11, 24):
            reward, _, heading_change, support = rows[k]
            assert heading_change == pytest.approx(SPIN * 0.5)  # ten steps of 2 rad/s × 0.05 s
            assert support > config.stance_full_height  # the gate is open
            speed = min(max(rows[k - 9:k + 1, 1].mean(), 0.0), config.max_reward_speed)
            assert reward == pytest.approx(config.w_velocity * speed + config.w_upright
                                           - config.w_turning * (1 - math.cos(SPIN * 0.5)))
        assert np.all(rows[11:24, 0] < 0)  # spinning at 2 rad/s costs more than this slow walk earns
    env.close()
