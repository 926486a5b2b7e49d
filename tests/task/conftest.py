"""Shared helpers for the task tests: synthetic sensor frames (data, not mocks) built like a robot builds them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wildwalk.robot.base import SensorFrame
from wildwalk.robot.joint_limits import WALK_READY


def quat_axis_angle(axis, angle: float) -> np.ndarray:
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    return np.array([math.cos(angle / 2), *(math.sin(angle / 2) * axis)])


def frame(t=0.0, joint_pos=None, gyro=(0.0, 0.0, 0.0), orientation=(1.0, 0.0, 0.0, 0.0), accel=None, image=None):
    q = np.asarray(orientation, dtype=np.float64)
    if accel is None:  # at rest: specific force = +g along world up, expressed in the body frame
        w, x, y, z = q / np.linalg.norm(q)
        up = np.array([2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z])
        accel = 9.81 * up
    return SensorFrame(
        time=float(t),
        joint_pos=np.array(WALK_READY if joint_pos is None else joint_pos, dtype=np.float64),
        accel=np.asarray(accel, dtype=np.float64),
        gyro=np.asarray(gyro, dtype=np.float64),
        orientation=q,
        image=image,
    )


@pytest.fixture
def make_frame():
    return frame


@pytest.fixture
def quat():
    return quat_axis_angle
