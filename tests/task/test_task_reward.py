"""Reward terms on synthetic sensor frames: forward paid, backward not, spinning penalised, upright above lying."""

from __future__ import annotations

import dataclasses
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


STANDING = 0.245  # m: how far the soles are below the torso in walk-ready (the gate is fully open above 0.20 m)


def pay(forward_velocity=0.0, up_z=1.0, heading_change=0.0, support_height=STANDING, terminated=False,
        config=CFG) -> R.PaidReward:
    """One step of a fresh reward function: its window holds this step only, so the speed paid is this estimate."""
    return R.RewardFunction(config, DT).step(forward_velocity, support_height, up_z, heading_change, terminated)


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


def test_the_paid_reward_is_the_documented_formula_on_hand_computed_cases():
    """Each weight and term of r = w_v·clip(v) + w_u·upright − w_t·(1 − cos Δψ), worked out by hand.

    Mutations killed: a dropped or sign-flipped term, the heading change not reaching the turning term, a weight
    swapped for another, the clip at ``max_reward_speed`` removed."""
    w_v, w_u, w_t = CFG.w_velocity, CFG.w_upright, CFG.w_turning
    assert pay().reward == pytest.approx(w_u)  # standing still, upright
    assert pay(0.25).reward == pytest.approx(0.25 * w_v + w_u)
    assert pay(0.9).reward == pytest.approx(CFG.max_reward_speed * w_v + w_u)  # a spurious 0.9 m/s pays 0.5
    assert pay(-0.3).reward == pytest.approx(w_u)  # backward: nothing, and no penalty
    leaning = math.cos(math.radians(30))  # upright term: (cos 30° − cos 60°) / (1 − cos 60°) = 0.732
    assert pay(up_z=leaning).reward == pytest.approx(w_u * (leaning - 0.5) / 0.5)
    assert pay(up_z=math.cos(math.radians(70))).reward == 0.0  # past the fall threshold: no upright pay
    for dpsi in (0.3, -1.0, 2.0):
        paid = pay(0.25, heading_change=dpsi)
        assert paid.terms.turning == pytest.approx(1 - math.cos(dpsi))
        assert paid.reward == pytest.approx(0.25 * w_v + w_u - w_t * (1 - math.cos(dpsi)))
    assert pay(heading_change=1.0).reward < 0  # spinning at 2 rad/s costs more than standing earns


def test_the_tilt_rate_penalty_charges_the_square_of_the_roll_and_pitch_rate():
    """− w_tilt_rate · ω² with ω = √(ω_x² + ω_y²) the step's ``tilt_rate``; off (weight 0) by default.

    Mutations killed: the rate not squared, the term added instead of subtracted, the weight ignored, the term
    left out of the recorded terms, a non-finite rate charged (a fault must pay nothing either way)."""
    config = CFG.replace(w_tilt_rate=0.05)
    fn = R.RewardFunction(config, DT)
    paid = fn.step(0.0, STANDING, 1.0, 0.0, False, tilt_rate=2.0)
    assert paid.terms.tilt_rate == pytest.approx(4.0)
    assert paid.reward == pytest.approx(CFG.w_upright - 0.05 * 4.0)
    assert fn.step(0.0, STANDING, 1.0, 0.0, False, tilt_rate=0.3).reward == pytest.approx(CFG.w_upright - 0.05 * 0.09)
    assert R.RewardFunction(CFG, DT).step(0.0, STANDING, 1.0, 0.0, False, tilt_rate=2.0).reward == pytest.approx(
        CFG.w_upright)  # the paper's reward: no such term
    assert R.tilt_rate_term(float("nan")) == 0.0
    assert fn.step(0.0, STANDING, 1.0, 0.0, False, sensor_fault=True, tilt_rate=5.0).reward == 0.0
    assert R.as_dict(paid.terms)["tilt_rate"] == pytest.approx(4.0)


def test_speed_is_gated_per_step_before_the_window_mean():
    """A step measured while sitting (no foot 0.16 m below the torso) or tilted past 35° contributes 0 to the
    window, and the gate opens linearly in between.

    Mutations killed: the gate dropped, applied after the mean (the sitting step would then count), or fed the
    wrong input (support height for tilt)."""
    fn = R.RewardFunction(CFG, DT)
    sitting = fn.step(0.4, 0.12, 1.0, 0.0, False)
    assert sitting.gate == 0.0 and sitting.window_speed == 0.0 and sitting.terms.velocity == 0.0
    standing = fn.step(0.2, STANDING, 1.0, 0.0, False)
    assert standing.gate == 1.0
    assert standing.window_speed == pytest.approx(0.1)  # (0 + 0.2) / 2: the sitting step counts as standing still
    tilted = fn.step(0.4, STANDING, math.cos(math.radians(40)), 0.0, False)
    assert tilted.gate == 0.0 and tilted.window_speed == pytest.approx(0.2 / 3)
    half_height = (CFG.stance_full_height + CFG.stance_zero_height) / 2
    assert pay(0.2, support_height=half_height).gate == pytest.approx(0.5)
    assert pay(0.2, support_height=half_height).terms.velocity == pytest.approx(0.1)
    half_tilt = (CFG.gate_full_tilt + CFG.gate_zero_tilt) / 2
    assert pay(0.2, up_z=math.cos(half_tilt)).gate == pytest.approx(0.5)
    assert pay(0.2, support_height=float("nan")).gate == 0.0  # unknown support: nothing paid


def test_the_window_averages_ten_steps_before_the_clip_and_starts_empty():
    """0.5 s at 20 Hz is ten steps; the mean is taken before the clip, so a step back cancels a step forward.

    Mutations killed: clip before mean (+0.6, −0.4 would pay (0.5 + 0) / 2 = 0.25), a window of another length,
    a window not cleared by ``reset``."""
    fn = R.RewardFunction(CFG, DT)
    assert fn.window_steps == 10
    fn.step(0.6, STANDING, 1.0, 0.0, False)
    assert fn.step(-0.4, STANDING, 1.0, 0.0, False).terms.velocity == pytest.approx(0.1)
    fn.reset()
    for _ in range(10):
        paid = fn.step(0.3, STANDING, 1.0, 0.0, False)
    assert paid.window_speed == pytest.approx(0.3)
    assert fn.step(0.0, STANDING, 1.0, 0.0, False).window_speed == pytest.approx(0.27)  # the first 0.3 dropped
    fn.reset()
    assert fn.step(0.0, STANDING, 1.0, 0.0, False).window_speed == 0.0
    assert R.RewardFunction(CFG.replace(velocity_window_s=0.05), DT).window_steps == 1


def test_the_fall_penalty_is_charged_only_on_the_terminating_step_and_a_faulty_frame_pays_nothing():
    """Mutations killed: the penalty charged every step, never, or added instead of subtracted; a sensor fault
    still paid (a NaN-derived reward must never reach a gradient)."""
    cfg = CFG.replace(fall_penalty=5.0)
    alive = pay(0.25, config=cfg)
    fell = pay(0.25, terminated=True, config=cfg)
    assert alive.fall_penalty == 0.0 and fell.fall_penalty == 5.0
    assert fell.reward == pytest.approx(alive.reward - 5.0)
    assert pay(0.25, terminated=True).reward == pytest.approx(alive.reward)  # the default charges nothing
    faulty = R.RewardFunction(cfg, DT).step(0.25, STANDING, 1.0, 0.5, True, sensor_fault=True)
    assert faulty.reward == 0.0


def test_required_orderings_of_the_combined_reward(quat):
    walk = pay(0.25).reward
    stand = pay(0.0).reward
    lie = pay(0.0, up_z(quat([0, 1, 0], math.pi / 2))).reward
    assert walk > stand + 0.2 > lie + 0.2 - 0.1  # clearly more: walking ≥ 0.2 above standing
    assert stand > lie
    assert 0.25 < walk < 0.8  # the order of the paper's 0.408 per step
    # Tight circle (0.3 m radius at 0.25 m/s: 0.83 rad/s → 0.42 rad per 500 ms) < straight at the same speed.
    tight = pay(0.25, heading_change=0.25 / 0.3 * 0.5).reward
    wide = pay(0.25, heading_change=0.25 / 2.0 * 0.5).reward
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
    reward = R.RewardFunction(CFG, DT)
    f0 = make_frame(0.0, joint_pos=WALK_READY, gyro=(0, 0, gyro_z))
    heading.reset(f0)
    vel.reset(f0)
    out, vx = [], []
    for i, q in enumerate(poses):
        f = make_frame((i + 1) * DT, joint_pos=q, gyro=(0, 0, gyro_z))
        heading.update(f)
        v = vel.update(f, heading.last_delta)
        vx.append(v[0])
        out.append(reward.step(v[0], vel.support_height, up_z(f.orientation), heading.window_change, False).reward)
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


def test_stance_gated_upright_scales_the_upright_term_by_the_stance_ramp():
    """With ``stance_gates_upright`` the upright term is multiplied by the stance ramp (0 sitting, 1 on the feet).
    Mutations killed: the term replaced by the ramp, or divided by it."""
    gated = CFG.replace(stance_gates_upright=True)
    leaning = math.cos(math.radians(30))
    half_height = (CFG.stance_full_height + CFG.stance_zero_height) / 2
    plain = pay(up_z=leaning).terms.upright
    assert pay(up_z=leaning, support_height=half_height, config=gated).terms.upright == pytest.approx(0.5 * plain)
    assert pay(up_z=leaning, support_height=0.12, config=gated).terms.upright == 0.0
    assert pay(up_z=leaning, support_height=half_height).terms.upright == pytest.approx(plain)  # off by default


def test_rounding_past_plus_or_minus_one_and_the_result_records():
    """A cosine computed from a unit quaternion can round a hair past ±1; the reward must not raise on it. The
    result records what it was made of, and cannot be changed after the fact (it is logged and tested)."""
    assert pay(0.2, up_z=1.0 + 1e-15).gate == 1.0
    assert pay(0.2, up_z=-1.0 - 1e-15).gate == 0.0
    faulty = R.RewardFunction(CFG.replace(fall_penalty=5.0), DT).step(0.2, STANDING, 1.0, 0.0, True, sensor_fault=True)
    assert faulty.reward == 0.0 and faulty.fall_penalty == 0.0  # nothing charged on a frame that cannot be trusted
    with pytest.raises(dataclasses.FrozenInstanceError):
        faulty.reward = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        faulty.terms.velocity = 1.0
