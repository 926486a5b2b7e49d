"""Measure the no-slip velocity estimate against the simulator's true torso velocity on a scripted motion.

The motion keeps both feet planted (where the estimator's assumption holds) and moves the torso over them in all
three directions at once: a forward/backward lean on the ankles, a squat, and a sideways sway on the hip and ankle
rolls, at incommensurate frequencies. The estimate (from encoders, the orientation estimate and the gyro: sensor
frames only) is compared with the PRIVILEGED true displacement of the torso over each 50 ms control step, rotated
into the true heading frame — the same average-over-the-step quantity the estimate measures.

:func:`measure_walk` does the same while the robot walks with a scripted open-loop gait (feet lift, swing and
switch stance, and slip a little, as in real walking), through the whole environment, and also reports the reward
per step of that walk next to the reward of standing still.

Run:  python -m wildwalk.task.velocity_eval [--seconds 10] [--seed 0] [--no-noise] [--walk]
"""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

import numpy as np

from wildwalk.robot.joint_limits import WALK_READY, clip
from wildwalk.task.attitude import inclination, rot_z, yaw_of
from wildwalk.task.gait_prior import stepping_offsets
from wildwalk.task.heading import HeadingEstimator
from wildwalk.task.velocity import VelocityEstimator

# Joint indices (JOINT_NAMES order).
L_HIP_ROLL, L_HIP_PITCH, L_KNEE, L_ANK_PITCH, L_ANK_ROLL = 9, 10, 11, 12, 13
R_HIP_ROLL, R_HIP_PITCH, R_KNEE, R_ANK_PITCH, R_ANK_ROLL = 15, 16, 17, 18, 19


def scripted_pose(t: float, lean: float = 0.06, squat: float = 0.12, sway: float = 0.05) -> np.ndarray:
    """Walk-ready plus a lean (0.5 Hz), a squat (0.7 Hz) and a sideways sway (0.4 Hz), feet flat on the ground.

    The amplitudes keep the OP3 on its feet (torso within ~15° of vertical; larger leans topple it)."""
    q = np.array(WALK_READY)
    a = lean * math.sin(2 * math.pi * 0.5 * t)
    s = squat * 0.5 * (1 - math.cos(2 * math.pi * 0.7 * t))
    y = sway * math.sin(2 * math.pi * 0.4 * t)
    q[L_ANK_PITCH] += a + s
    q[R_ANK_PITCH] -= a + s
    q[L_HIP_PITCH] -= s
    q[R_HIP_PITCH] += s
    q[L_KNEE] += 2 * s
    q[R_KNEE] -= 2 * s
    q[L_HIP_ROLL] += y
    q[R_HIP_ROLL] += y
    q[L_ANK_ROLL] -= y
    q[R_ANK_ROLL] -= y
    return clip(q)


def scripted_walk(t: float, freq: float = 2.0, sway: float = 0.08, lift: float = 0.18,
                  swing: float = 0.08) -> np.ndarray:
    """An open-loop gait found by a small search in simulation (≈ 0.1 m/s, nearly straight): a sideways sway on the
    rolls shifts the weight, the unloaded leg folds (hip, knee, ankle) to lift its foot, and both hips swing a
    quarter period out of phase with the sway so the lifted foot moves forward."""
    p = 2 * math.pi * freq * t
    # the stepping rhythm of the gait prior, half a cycle on and with the sway's hip and ankle rolls opposed; its
    # stride a quarter period out of phase with the sway (cos of the prior's phase = sin(p − π/2))
    return clip(np.array(WALK_READY) + stepping_offsets(p + math.pi, lift, -sway, ankle_sway=-1.0, swing=swing))


def measure_walk(seconds: float = 10.0, seed: int = 0, warmup_s: float = 1.0) -> dict[str, Any]:
    """Walk with :func:`scripted_walk` through :class:`OP3CourtEnv` (filter off so the gait is not smoothed) and
    compare the env's velocity estimate with the true displacement; and the per-step rewards of walking and of
    standing still (zero action = walk-ready)."""
    from wildwalk.robot.joint_limits import JOINT_LOWER, JOINT_UPPER
    from wildwalk.task.actions import ActionScaler
    from wildwalk.task.config import TaskConfig
    from wildwalk.task.env import OP3CourtEnv

    env = OP3CourtEnv(agent="blind", seed=seed, config=TaskConfig(action_filter=0.0))
    scaler = ActionScaler(JOINT_LOWER, JOINT_UPPER, WALK_READY)
    try:
        _, info = env.reset(seed=seed)
        dt = env.robot.control_dt
        prev_pos = info["eval"]["position"]
        est, true, rewards, fell = [], [], [], False
        for k in range(int((seconds + warmup_s) / dt)):
            _, reward, terminated, truncated, info = env.step(scaler.inverse(scripted_walk(k * dt)).astype(np.float32))
            ev = info["eval"]  # PRIVILEGED: ground truth for the comparison only
            if k * dt >= warmup_s:
                est.append(info["velocity_estimate"])
                true.append(rot_z(ev["yaw"]).T @ ((ev["position"] - prev_pos) / dt))
                rewards.append(reward)
            prev_pos = ev["position"]
            if terminated or truncated:
                fell = bool(terminated)
                break
        _, info = env.reset()
        stand = [env.step(np.zeros(20, np.float32))[1] for _ in range(int(seconds / dt))]
    finally:
        env.close()
    est, true = np.array(est), np.array(true)
    err = est - true
    return {
        "seconds": seconds,
        "fell": fell,
        "true_mean_forward_speed": round(float(true[:, 0].mean()), 4),
        "estimated_mean_forward_speed": round(float(est[:, 0].mean()), 4),
        "rms_error": np.sqrt(np.mean(err**2, axis=0)).round(4).tolist(),
        "rms_true": np.sqrt(np.mean(true**2, axis=0)).round(4).tolist(),
        "correlation": [round(float(np.corrcoef(est[:, i], true[:, i])[0, 1]), 3) for i in range(3)],
        "reward_per_step_walking": round(float(np.mean(rewards)), 4),
        "reward_per_step_standing": round(float(np.mean(stand[int(warmup_s / dt):])), 4),
    }


def measure_velocity_error(seconds: float = 10.0, seed: int = 0, sensor_noise: bool = True,
                           settle_s: float = 1.0) -> dict[str, Any]:
    """RMS error of the estimate per heading-frame axis (m/s), next to the RMS of the true velocity."""
    from wildwalk.robot.sim_op3 import SimConfig, SimOP3

    robot = SimOP3(SimConfig(camera=False, sensor_noise=sensor_noise), seed=seed)
    try:
        frame = robot.new_episode(teleport=True)
        dt = robot.control_dt
        for _ in range(int(settle_s / dt)):
            frame = robot.act(scripted_pose(0.0))
        heading = HeadingEstimator(10, dt)
        vel = VelocityEstimator(dt)
        heading.reset(frame)
        vel.reset(frame)
        prev_pos, _ = robot.true_pose()  # PRIVILEGED: ground truth for the comparison only
        est, true, inst, max_tilt = [], [], [], 0.0
        for k in range(int(seconds / dt)):
            frame = robot.act(scripted_pose((k + 1) * dt))
            heading.update(frame)
            est.append(vel.update(frame, heading.last_delta))
            pos, quat = robot.true_pose()
            to_heading = rot_z(yaw_of(quat)).T
            true.append(to_heading @ ((np.asarray(pos) - prev_pos) / dt))
            inst.append(to_heading @ np.asarray(robot.true_velocity()))
            prev_pos = np.asarray(pos)
            max_tilt = max(max_tilt, inclination(quat))
    finally:
        robot.close()
    est, true, inst = np.array(est), np.array(true), np.array(inst)
    err = est - true
    return {
        "seconds": seconds,
        "sensor_noise": sensor_noise,
        "rms_error": np.sqrt(np.mean(err**2, axis=0)).round(4).tolist(),  # forward, left, up (m/s)
        "rms_true": np.sqrt(np.mean(true**2, axis=0)).round(4).tolist(),
        "mean_error": err.mean(axis=0).round(4).tolist(),
        "max_abs_error": np.abs(err).max(axis=0).round(4).tolist(),
        "correlation": [round(float(np.corrcoef(est[:, i], true[:, i])[0, 1]), 3) for i in range(3)],
        "max_true_inclination_deg": round(math.degrees(max_tilt), 1),  # the motion must not topple the robot
        "rms_error_vs_instantaneous": np.sqrt(np.mean((est - inst) ** 2, axis=0)).round(4).tolist(),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-noise", action="store_true")
    p.add_argument("--walk", action="store_true", help="the scripted gait through the env, with rewards")
    args = p.parse_args(argv)
    if args.walk:
        print(json.dumps(measure_walk(args.seconds, args.seed)))
    else:
        print(json.dumps(measure_velocity_error(args.seconds, args.seed, sensor_noise=not args.no_noise)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
