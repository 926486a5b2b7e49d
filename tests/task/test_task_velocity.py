"""The no-slip velocity estimate against the simulator's true torso velocity on a scripted motion."""

from __future__ import annotations

import numpy as np
import pytest

from wildwalk.robot.joint_limits import WALK_READY
from wildwalk.task.velocity import LegKinematics
from wildwalk.task.velocity_eval import measure_velocity_error, measure_walk


def test_estimate_tracks_true_velocity_on_a_scripted_motion():
    result = measure_velocity_error(seconds=6.0, seed=0, sensor_noise=True)
    print(result)  # the figures the report quotes (pytest -s)
    assert result["max_true_inclination_deg"] < 25  # the motion itself is sane: the robot stayed on its feet
    fwd_err, left_err, up_err = result["rms_error"]
    fwd_true, _, up_true = result["rms_true"]
    assert fwd_err < 0.3 * fwd_true and fwd_err < 0.02  # m/s
    assert up_err < 0.3 * up_true
    assert left_err < 0.02
    assert result["correlation"][0] > 0.9 and result["correlation"][2] > 0.9


def test_leg_kinematics_is_symmetric_in_walk_ready():
    soles = LegKinematics().soles_in_torso(np.array(WALK_READY))
    left, right = soles
    assert np.allclose(left[[0, 2]], right[[0, 2]], atol=2e-3)
    assert left[1] == pytest.approx(-right[1]) and left[1] > 0.03
    assert -0.27 < left[2] < -0.2  # feet about a leg's length below the torso


def test_walking_gait_is_estimated_and_paid_more_than_standing():
    """A scripted open-loop gait (stance switches, heel and toe rolls, some slip) through the whole env."""
    result = measure_walk(seconds=5.0, seed=0)
    print(result)
    assert not result["fell"]
    true, est = result["true_mean_forward_speed"], result["estimated_mean_forward_speed"]
    assert true > 0.05  # the gait does walk forward
    assert abs(est - true) < 0.25 * true  # the no-slip estimate gets the mean speed right
    assert result["reward_per_step_walking"] > result["reward_per_step_standing"] + 0.08
    assert result["reward_per_step_standing"] > 0.05  # and standing beats lying (0, see test_task_reward)
