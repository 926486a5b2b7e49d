"""Observation sizes equal the paper's Table 1; the heading estimate integrates the gyro about the vertical."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wildwalk.robot.joint_limits import WALK_READY
from wildwalk.task.attitude import gravity_in_body
from wildwalk.task.heading import HeadingEstimator, heading_change_features, vertical_rate
from wildwalk.task.history import PROPRIO_LAYOUT, PROPRIO_SIZE, ProprioHistory

TABLE_1 = {"joint_pos": 5 * 20, "accel": 5 * 3, "gyro": 5 * 3, "gravity": 5 * 3, "command": 5 * 20,
           "velocity": 5 * 3, "heading_change": 2}


def test_sizes_equal_table_1():
    assert PROPRIO_SIZE == 262 == sum(TABLE_1.values())
    assert {k: s.stop - s.start for k, s in PROPRIO_LAYOUT.items()} == TABLE_1


def _entry(k: float):
    return {"joint_pos": np.full(20, k), "accel": np.full(3, k), "gyro": np.full(3, k), "gravity": np.full(3, k),
            "command": np.full(20, k), "velocity": np.full(3, k)}


def test_history_order_is_oldest_to_newest_and_reset_fills():
    h = ProprioHistory(5)
    h.reset(**_entry(0.0))
    v = h.vector()
    assert v.shape == (262,) and v.dtype == np.float32
    assert np.all(v[:260] == 0) and list(v[260:]) == [1.0, 0.0]
    for k in range(1, 7):
        h.push(heading_change_features(0.1 * k), **_entry(float(k)))
    joints = h.vector()[PROPRIO_LAYOUT["joint_pos"]].reshape(5, 20)
    assert list(joints[:, 0]) == [2, 3, 4, 5, 6]  # oldest first, newest last
    vel = h.vector()[PROPRIO_LAYOUT["velocity"]].reshape(5, 3)
    assert list(vel[:, 2]) == [2, 3, 4, 5, 6]
    assert np.allclose(h.vector()[PROPRIO_LAYOUT["heading_change"]], [math.cos(0.6), math.sin(0.6)])


def test_history_rejects_a_wrong_entry():
    h = ProprioHistory(5)
    bad = _entry(0.0)
    bad["accel"] = np.zeros(4)
    with pytest.raises(ValueError, match="accel"):
        h.reset(**bad)


def test_gravity_direction(quat):
    assert np.allclose(gravity_in_body(np.array([1.0, 0, 0, 0])), [0, 0, -1])
    assert np.allclose(gravity_in_body(quat([0, 1, 0], math.pi / 2)), [1, 0, 0], atol=1e-12)  # face down: +x
    assert np.allclose(gravity_in_body(quat([0, 1, 0], -math.pi / 2)), [-1, 0, 0], atol=1e-12)  # face up


def test_heading_integrates_the_vertical_rate(make_frame, quat):
    est = HeadingEstimator(window_steps=10, nominal_dt=0.05)
    est.reset(make_frame(0.0, gyro=(0, 0, 1.0)))
    for i in range(1, 21):
        est.update(make_frame(0.05 * i, gyro=(0, 0, 1.0)))
    assert est.heading == pytest.approx(1.0)  # 1 rad/s for 1 s
    assert est.window_change == pytest.approx(0.5)  # over the last 500 ms
    # Tilted by 30° about x, a rotation about the world vertical shows up on the body y and z gyro axes.
    tilt = quat([1, 0, 0], math.radians(30))
    body_rate = np.array([0.0, math.sin(math.radians(30)), math.cos(math.radians(30))])
    assert vertical_rate(make_frame(0.0, gyro=body_rate, orientation=tilt, joint_pos=WALK_READY)) == pytest.approx(1.0)
