"""Velocity is paid only for motion made on the feet: not for sitting and pedalling, not for diving forward.

Both exploits were what DMPO learned first without the gate (docs/learning.md); these tests pin the gate on the
real kinematic model and, for the dive and the scripted walk, on the real MuJoCo simulation through the env.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from wildwalk.robot.joint_limits import JOINT_LOWER, JOINT_UPPER, WALK_READY
from wildwalk.task import reward as R
from wildwalk.task.actions import ActionScaler
from wildwalk.task.config import TaskConfig
from wildwalk.task.env import OP3CourtEnv
from wildwalk.task.velocity import VelocityEstimator
from wildwalk.task.velocity_eval import scripted_walk

CFG = TaskConfig()
DT = 0.05
L_HIP_PITCH, L_KNEE, L_ANK_PITCH, R_HIP_PITCH, R_KNEE, R_ANK_PITCH = 10, 11, 12, 16, 17, 18


def sitting_pose() -> np.ndarray:
    """Legs stretched out in front of an upright torso: how the agent sat against a wall."""
    q = np.array(WALK_READY)
    q[[L_HIP_PITCH, R_HIP_PITCH]] = (-1.5, 1.5)
    q[[L_KNEE, R_KNEE, L_ANK_PITCH, R_ANK_PITCH]] = 0.0
    return q


def test_gate_is_one_on_the_feet_and_zero_sitting_or_tilted():
    assert R.velocity_gate(0.245, math.radians(5), CFG) == 1.0
    assert R.velocity_gate(0.12, 0.0, CFG) == 0.0  # sitting: no foot can be that far below the torso
    assert R.velocity_gate(0.245, math.radians(40), CFG) == 0.0  # toppling
    half_tilt = (CFG.gate_full_tilt + CFG.gate_zero_tilt) / 2
    assert R.velocity_gate(0.245, half_tilt, CFG) == pytest.approx(0.5)
    half_height = (CFG.stance_full_height + CFG.stance_zero_height) / 2
    assert R.velocity_gate(half_height, 0.0, CFG) == pytest.approx(0.5)
    assert R.velocity_gate(float("nan"), 0.0, CFG) == 0.0


def test_support_height_by_forward_kinematics_separates_standing_from_sitting(make_frame):
    est = VelocityEstimator(DT)
    est.reset(make_frame(0.0, joint_pos=WALK_READY))
    standing = est.support_height
    est.update(make_frame(DT, joint_pos=sitting_pose()), 0.0)
    sitting = est.support_height
    assert standing > CFG.stance_full_height + 0.03
    assert sitting < CFG.stance_zero_height - 0.03


def test_pedalling_while_sitting_moves_the_estimate_but_is_not_paid(make_frame):
    """Legs swinging back and forth in the air while sitting: the no-slip estimate reads motion, the reward none."""
    est = VelocityEstimator(DT)
    reward = R.RewardFunction(CFG, DT)
    q0 = sitting_pose()
    est.reset(make_frame(0.0, joint_pos=q0))
    estimates, paid = [], []
    for i in range(1, 41):
        q = q0.copy()
        swing = 0.15 * math.sin(2 * math.pi * 2.0 * i * DT)  # feet stay ≤ 0.15 m below the torso: above the floor
        q[L_HIP_PITCH] += swing
        q[R_HIP_PITCH] += swing
        v = est.update(make_frame(i * DT, joint_pos=q), 0.0)
        estimates.append(v[0])
        paid.append(reward.step(v[0], est.support_height, 1.0, 0.0, False).terms.velocity)
    assert np.max(np.abs(estimates)) > 0.1  # the estimate is fooled ...
    assert max(paid) == 0.0  # ... the reward is not


def _run(env, actions):
    rows = []
    for a in actions:
        _, reward, terminated, truncated, info = env.step(np.asarray(a, np.float32))
        rows.append((reward, info["reward_terms"]["velocity"], info["velocity_estimate"][0],
                     info["eval"]["forward_speed"]))
        if terminated or truncated:
            break
    return np.array(rows), terminated


def test_in_simulation_a_walk_is_paid_its_speed_and_a_dive_little():
    env = OP3CourtEnv(agent="blind", seed=0, config=TaskConfig(action_filter=0.0))
    scaler = ActionScaler(JOINT_LOWER, JOINT_UPPER, WALK_READY)
    try:
        env.reset(seed=0)
        walk, fell = _run(env, [scaler.inverse(scripted_walk(k * DT)) for k in range(200)])
        assert not fell
        true_speed, paid_speed = walk[20:, 3].mean(), walk[20:, 1].mean()
        assert true_speed > 0.08
        assert paid_speed == pytest.approx(true_speed, rel=0.25)  # the gate leaves a walk alone

        env.reset(seed=0)
        dive_action = np.zeros(20)
        dive_action[[L_ANK_PITCH, R_ANK_PITCH]] = (1.0, -1.0)  # ankles pitch the robot onto its face
        dive, fell = _run(env, [dive_action] * 60)
        assert fell
        assert dive[:, 3].max() > 0.5  # really fast forward while it topples ...
        assert dive[:, 2].max() > 0.5  # ... and the estimate sees it
        assert dive[:, 1].max() < 0.25  # but what is paid stays below a slow walk's worth
        # The whole dive earns less than standing the same number of steps plus a second more:
        assert dive[:, 0].sum() < CFG.w_upright * (len(dive) + 20)
    finally:
        env.close()


def test_fall_penalty_is_charged_once_on_the_step_that_ends_the_episode():
    dive_action = np.zeros(20)
    dive_action[[L_ANK_PITCH, R_ANK_PITCH]] = (1.0, -1.0)
    runs = []
    for penalty in (0.0, 5.0):
        env = OP3CourtEnv(agent="blind", seed=0, config=TaskConfig(action_filter=0.0, fall_penalty=penalty))
        try:
            env.reset(seed=0)
            rows, fell = _run(env, [dive_action] * 60)
        finally:
            env.close()
        assert fell
        runs.append(rows[:, 0])
    free, charged = runs
    assert len(free) == len(charged)
    np.testing.assert_allclose(charged[:-1], free[:-1])
    assert charged[-1] == pytest.approx(free[-1] - 5.0)


def test_stance_gated_upright_pays_standing_and_not_sitting(make_frame):
    """With ``stance_gates_upright`` a seated robot, upright torso and all, earns nothing for being upright."""
    gated = CFG.replace(stance_gates_upright=True)
    est = VelocityEstimator(DT)
    est.reset(make_frame(0.0, joint_pos=WALK_READY))
    standing = est.support_height
    est.update(make_frame(DT, joint_pos=sitting_pose()), 0.0)
    sitting = est.support_height
    up_z = math.cos(math.radians(10))

    def upright(config, support_height):
        return R.RewardFunction(config, DT).step(0.0, support_height, up_z, 0.0, False).terms.upright

    assert upright(CFG, sitting) > 0.9  # the paper's term: orientation only
    assert upright(gated, sitting) == 0.0
    assert upright(gated, standing) == upright(CFG, standing)


def test_stance_gated_upright_leaves_a_standing_robot_in_simulation_alone():
    rewards = []
    for flag in (False, True):
        env = OP3CourtEnv(agent="blind", seed=0, config=TaskConfig(stance_gates_upright=flag))
        try:
            env.reset(seed=0)
            rows, fell = _run(env, [np.zeros(20)] * 40)
        finally:
            env.close()
        assert not fell
        rewards.append(rows[:, 0])
    np.testing.assert_allclose(rewards[1], rewards[0])
    assert rewards[1].mean() > 0.9 * CFG.w_upright
