"""Reward terms on synthetic sensor frames: forward paid, backward not, spinning penalised, upright above lying."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wildwalk.robot.joint_limits import WALK_READY
from wildwalk.task import reward as R
from wildwalk.task.attitude import gravity_in_body, up_z
from wildwalk.task.config import TaskConfig
from wildwalk.task.heading import HeadingEstimator
from wildwalk.task.velocity import VelocityEstimator

CFG = TaskConfig()
DT = 0.05


def test_velocity_term_pays_forward_only():
    assert R.velocity_term(0.2, CFG.max_reward_speed) == pytest.approx(0.2)
    assert R.velocity_term(-0.2, CFG.max_reward_speed) == 0.0
    assert R.velocity_term(5.0, CFG.max_reward_speed) == CFG.max_reward_speed
    assert R.velocity_term(float("nan"), CFG.max_reward_speed) == 0.0


def test_upright_term_upright_vs_lying(quat):
    upright = up_z(np.array([1.0, 0, 0, 0]))
    lying = up_z(quat([0, 1, 0], math.pi / 2))
    leaning = up_z(quat([1, 0, 0], math.radians(30)))
    assert R.upright_term(upright, CFG.max_inclination) == pytest.approx(1.0)
    assert R.upright_term(lying, CFG.max_inclination) == 0.0
    assert 0.0 < R.upright_term(leaning, CFG.max_inclination) < 1.0


def test_turning_term_grows_with_heading_change():
    assert R.turning_term(0.0) == 0.0
    small, large = R.turning_term(0.07), R.turning_term(1.0)
    assert 0 < small < 0.01 < large
    assert R.turning_term(-1.0) == pytest.approx(large)


def test_required_orderings_of_the_combined_reward(quat):
    up = 1.0
    walk = R.reward(0.25, up, 0.0, CFG)
    stand = R.reward(0.0, up, 0.0, CFG)
    lie = R.reward(0.0, up_z(quat([0, 1, 0], math.pi / 2)), 0.0, CFG)
    assert walk > stand + 0.2 > lie + 0.2 - 0.1  # clearly more: walking ≥ 0.2 above standing
    assert stand > lie
    assert 0.25 < walk < 0.8  # the order of the paper's 0.408 per step
    # Tight circle (0.3 m radius at 0.25 m/s: 0.83 rad/s → 0.42 rad per 500 ms) < straight at the same speed.
    tight = R.reward(0.25, up, 0.25 / 0.3 * 0.5, CFG)
    wide = R.reward(0.25, up, 0.25 / 2.0 * 0.5, CFG)
    assert tight < wide < walk
    assert walk - wide < 0.01  # wide circles are nearly free
    assert walk - tight > 0.1  # tight ones are clearly penalised


def _feet_back_sequence(step: float, n: int = 12):
    """Joint poses that swing both legs backwards (hip pitch) by ``step`` rad per frame, i.e. the torso moves
    forward over planted feet."""
    poses = []
    q = np.array(WALK_READY)
    for _ in range(n):
        q = q.copy()
        q[10] += step  # l_hip_pitch: + moves the left leg back
        q[16] -= step  # r_hip_pitch: − moves the right leg back
        q[12] -= step  # ankles compensate to keep the soles flat
        q[18] += step
        poses.append(q)
    return poses


def _rewards_for(poses, make_frame, gyro_z: float = 0.0):
    heading = HeadingEstimator(10, DT)
    vel = VelocityEstimator(DT)
    f0 = make_frame(0.0, joint_pos=WALK_READY, gyro=(0, 0, gyro_z))
    heading.reset(f0)
    vel.reset(f0)
    out, vx = [], []
    for i, q in enumerate(poses):
        f = make_frame((i + 1) * DT, joint_pos=q, gyro=(0, 0, gyro_z))
        heading.update(f)
        v = vel.update(f, heading.last_delta)
        vx.append(v[0])
        out.append(R.reward(v[0], up_z(f.orientation), heading.window_change, CFG))
    return np.array(out), np.array(vx)


def test_forward_motion_from_frames_is_paid_and_backward_is_not(make_frame):
    fwd, vx_fwd = _rewards_for(_feet_back_sequence(0.01), make_frame)
    back, vx_back = _rewards_for(_feet_back_sequence(-0.01), make_frame)
    stand, vx_stand = _rewards_for([np.array(WALK_READY)] * 12, make_frame)
    assert np.all(vx_fwd > 0.02) and np.all(vx_back < -0.02)
    assert np.allclose(vx_stand, 0.0)
    assert np.all(fwd > stand + 0.02)
    assert np.allclose(back, stand)  # backward earns nothing extra, and is not punished either
    assert np.allclose(stand, CFG.w_upright)


def test_spinning_on_the_spot_is_penalised(make_frame):
    spin, _ = _rewards_for([np.array(WALK_READY)] * 12, make_frame, gyro_z=2.0)
    stand, _ = _rewards_for([np.array(WALK_READY)] * 12, make_frame)
    assert spin[-1] < 0 < stand[-1]  # 2 rad/s for 0.5 s = 1 rad of heading change


def test_orientation_yaw_is_never_used(make_frame, quat):
    """The real OP3's IMU reports yaw 0: adding any yaw to the estimate must change nothing the task computes."""
    tilt = quat([1, 0.3, 0], 0.4)
    yawed = np.array(_qmul(quat([0, 0, 1], 1.3), tilt))
    assert np.allclose(gravity_in_body(tilt), gravity_in_body(yawed))
    poses = _feet_back_sequence(0.01, 3)
    v_a, v_b = VelocityEstimator(DT), VelocityEstimator(DT)
    v_a.reset(make_frame(0, orientation=tilt))
    v_b.reset(make_frame(0, orientation=yawed))
    for i, q in enumerate(poses):
        a = v_a.update(make_frame((i + 1) * DT, joint_pos=q, orientation=tilt), 0.0)
        b = v_b.update(make_frame((i + 1) * DT, joint_pos=q, orientation=yawed), 0.0)
        assert np.allclose(a, b)


def _qmul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return (w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2)
