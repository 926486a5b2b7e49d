"""The velocity estimator's guards: a robot model without the bodies it measures from is refused by name, and an
estimate asked for before ``reset`` starts from that frame instead of reading uninitialised state.

Mutations these fail on (``make mutation``): the body check's ``or`` → ``and`` (a model missing only the torso, or
only a foot, would then be measured from body −1: the world, silently); the first frame's "no previous points"
branch skipped (``_prev_points`` initialised to anything but None).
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
