"""The velocity estimator's guards: a robot model without the bodies it measures from is refused by name, and an
estimate asked for before ``reset`` starts from that frame instead of reading uninitialised state.

Mutations these fail on (``make mutation``): the body check's ``or`` → ``and`` (a model missing only the torso, or
only a foot, would then be measured from body −1: the world, silently); the first frame's "no previous points"
branch skipped (``_prev_points`` initialised to anything but None); ``reset`` leaving the last episode's velocity
published, or a velocity that is not a 3-vector.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from wildwalk.robot.base import SensorFrame
from wildwalk.robot.joint_limits import WALK_READY
from wildwalk.task.velocity import FOOT_BODIES, TORSO_BODY, LegKinematics, VelocityEstimator, kinematic_spec


def model_without(body_name: str) -> mujoco.MjModel:
    spec = kinematic_spec()
    spec.body(body_name).name = body_name + "_renamed"
    return spec.compile()


@pytest.mark.parametrize("missing", [TORSO_BODY, FOOT_BODIES[0], FOOT_BODIES[1]])
def test_a_model_missing_the_torso_or_one_foot_is_refused_by_name(missing):
    with pytest.raises(ValueError, match="lacks the OP3's"):
        LegKinematics(model_without(missing))


def test_an_estimate_before_reset_starts_from_that_frame():
    frame = SensorFrame(time=0.0, joint_pos=np.array(WALK_READY), accel=np.array([0.0, 0.0, 9.81]),
                        gyro=np.zeros(3), orientation=np.array([1.0, 0.0, 0.0, 0.0]), image=None)
    estimator = VelocityEstimator(0.05)
    np.testing.assert_array_equal(estimator.update(frame, 0.0), np.zeros(3))
    reference = VelocityEstimator(0.05)
    reference.reset(frame)
    assert estimator.support_height == pytest.approx(reference.support_height) and estimator.support_height > 0.2
    later = SensorFrame(time=0.05, joint_pos=np.array(WALK_READY), accel=frame.accel, gyro=frame.gyro,
                        orientation=frame.orientation, image=None)
    np.testing.assert_allclose(estimator.update(later, 0.0), np.zeros(3), atol=1e-12)  # standing still


@pytest.mark.parametrize("gap, expected_dt", [
    (0.0, 0.05),    # a repeated timestamp (stalled clock): the nominal step, never a division by zero
    (0.1, 0.1),     # one frame late: the real interval
    (0.45, 0.45),   # up to ten nominal steps: still the real interval
    (0.5, 0.05),    # ten steps or more (a pause, a clock jump): the nominal step
    (0.52, 0.05),
    (1.0, 0.05),
])
def test_the_interval_a_velocity_is_measured_over(gap, expected_dt):
    """Mutations this fails on: the interval check inverted, its bounds moved (``1.0 <``, ``<=``, ``11 ×``,
    ``10 /``) or the fallback dropped (``dt = None``)."""
    stand = np.array(WALK_READY)
    moved = stand.copy()
    moved[[12, 18]] += [0.05, -0.05]  # both ankles pitch: the soles move under the torso
    first = SensorFrame(time=1.0, joint_pos=stand, accel=np.array([0.0, 0.0, 9.81]), gyro=np.zeros(3),
                        orientation=np.array([1.0, 0.0, 0.0, 0.0]), image=None)
    second = SensorFrame(time=1.0 + gap, joint_pos=moved, accel=first.accel, gyro=first.gyro,
                         orientation=first.orientation, image=None)
    estimator = VelocityEstimator(0.05)
    estimator.reset(first)
    velocity = estimator.update(second, 0.0)
    before, after = estimator.points_in_heading_frame(first), estimator.points_in_heading_frame(second)
    contact = np.argmin(before[:, 2] + after[:, 2])
    displacement = after[contact] - before[contact]
    assert np.linalg.norm(displacement) > 1e-3
    np.testing.assert_allclose(velocity, -displacement / expected_dt, rtol=1e-9)


def test_the_published_estimate_is_a_zero_3_vector_after_reset_not_the_last_episodes_velocity():
    """``velocity`` is the estimate a caller reads between updates; ``reset`` starts a new episode, about which no
    motion is known yet, so the estimate read right after it is zero — three components, heading frame — and not
    the previous episode's last velocity. Mutations killed: ``reset`` setting ``np.zeros(4)`` or ``None``."""
    stand = np.array(WALK_READY)
    moved = stand.copy()
    moved[[12, 18]] += [0.05, -0.05]  # both ankles pitch: the soles move under the torso
    upright = dict(accel=np.array([0.0, 0.0, 9.81]), gyro=np.zeros(3), orientation=np.array([1.0, 0.0, 0.0, 0.0]),
                   image=None)
    estimator = VelocityEstimator(0.05)
    np.testing.assert_array_equal(estimator.velocity, np.zeros(3))  # constructed: nothing measured yet
    estimator.reset(SensorFrame(time=0.0, joint_pos=stand, **upright))
    moving = estimator.update(SensorFrame(time=0.05, joint_pos=moved, **upright), 0.0)
    assert np.linalg.norm(moving) > 0.02  # the last episode ended moving
    estimator.reset(SensorFrame(time=7.0, joint_pos=moved, **upright))
    assert isinstance(estimator.velocity, np.ndarray) and estimator.velocity.shape == (3,)
    np.testing.assert_array_equal(estimator.velocity, np.zeros(3))
    # and the first step of the new episode is measured from the reset frame: standing still reads zero
    np.testing.assert_allclose(estimator.update(SensorFrame(time=7.05, joint_pos=moved, **upright), 0.0), np.zeros(3),
                               atol=1e-12)
