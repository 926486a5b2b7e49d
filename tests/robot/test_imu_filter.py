"""The orientation filter: roll/pitch follow gravity, yaw integrates the gyro (and drifts with its bias)."""

import numpy as np
import pytest

from wildwalk.robot.imu_filter import GRAVITY, MahonyFilter, gravity_up_in_body, quat_from_accel, roll_pitch


def _q(roll, pitch):
    cr, sr, cp, sp = np.cos(roll / 2), np.sin(roll / 2), np.cos(pitch / 2), np.sin(pitch / 2)
    return np.array([cr * cp, sr * cp, cr * sp, -sr * sp])


@pytest.mark.parametrize("roll,pitch", [(0.3, 0.0), (0.0, -0.5), (-0.4, 0.6)])
def test_quat_from_accel_roundtrip(roll, pitch):
    accel = GRAVITY * gravity_up_in_body(_q(roll, pitch))
    np.testing.assert_allclose(roll_pitch(quat_from_accel(accel)), (roll, pitch), atol=1e-9)


def test_converges_to_tilt_from_level():
    f = MahonyFilter()
    accel = GRAVITY * gravity_up_in_body(_q(0.2, -0.3))
    for _ in range(200):  # 10 s at 20 Hz
        q = f.update(np.zeros(3), accel, 0.05)
    np.testing.assert_allclose(roll_pitch(q), (0.2, -0.3), atol=0.01)


def test_yaw_integrates_gyro_and_bias_drifts_only_yaw():
    f = MahonyFilter()
    f.reset(np.array([0, 0, GRAVITY]))
    for _ in range(20):  # 1 s turning at 0.5 rad/s about up
        q = f.update(np.array([0, 0, 0.5]), np.array([0, 0, GRAVITY]), 0.05)
    assert 2 * np.arctan2(q[3], q[0]) == pytest.approx(0.5, abs=0.02)
    f.reset(np.array([0, 0, GRAVITY]))
    for _ in range(400):  # 20 s with a gyro bias on every axis
        q = f.update(np.array([0.01, 0.01, 0.01]), np.array([0, 0, GRAVITY]), 0.05)
    roll, pitch = roll_pitch(q)
    assert abs(roll) < 0.02 and abs(pitch) < 0.02  # gravity holds roll and pitch
    assert abs(2 * np.arctan2(q[3], q[0])) > 0.1  # nothing holds yaw


def test_ignores_accelerometer_far_from_1g():
    f = MahonyFilter()
    q = f.update(np.zeros(3), np.array([30.0, 0, 0]), 0.05)  # an impact, not gravity
    np.testing.assert_allclose(q, [1, 0, 0, 0])
