"""OP3CourtEnv end to end on the simulated OP3: spaces, check_env, safe commands, reset-free and teleport resets."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import wildwalk  # noqa: F401  (registers the environment)
from wildwalk.errors import ConfigError
from wildwalk.robot.joint_limits import JOINT_LOWER, JOINT_UPPER
from wildwalk.task.env import OP3CourtEnv
from wildwalk.task.history import PROPRIO_LAYOUT

EXPECTED_KEYS = {"vision": {"proprio", "pixels"}, "pose": {"proprio", "pose"}, "blind": {"proprio"}}


@pytest.mark.parametrize("agent", ["vision", "pose", "blind"])
def test_check_env_and_spaces(agent):
    env = gymnasium.make("wildwalk/OP3Court-v0", agent=agent, seed=0)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # gymnasium warns about unbounded Box spaces; they are unbounded
            check_env(env.unwrapped)
        obs, info = env.reset(seed=1)
        assert set(obs) == EXPECTED_KEYS[agent] == set(env.observation_space.spaces)
        assert obs["proprio"].shape == (262,) and obs["proprio"].dtype == np.float32
        if agent == "vision":
            assert obs["pixels"].shape == (2, 64, 64, 3) and obs["pixels"].dtype == np.uint8
            assert obs["pixels"].std() > 0  # a real image, not a blank
        if agent == "pose":
            assert obs["pose"].shape == (7,)
            assert np.linalg.norm(obs["pose"][3:]) == pytest.approx(1.0, abs=1e-4)
        assert env.action_space.shape == (20,)
        assert set(info["eval"]) >= {"forward_speed", "position", "fell", "wall_contact", "experiment_time"}
    finally:
        env.close()


def test_bad_arguments_name_the_field():
    with pytest.raises(ConfigError, match="agent"):
        OP3CourtEnv(agent="telepathic")
    with pytest.raises(ConfigError, match="reset_mode"):
        OP3CourtEnv(agent="blind", reset_mode="magic")


def _ctrl_in_safe_range(env: OP3CourtEnv) -> bool:
    # PRIVILEGED test check on the simulator's actuator inputs (encoder offsets are zero in the nominal context).
    ctrl = env.robot.data.ctrl
    return bool(np.all(ctrl >= JOINT_LOWER - 1e-9) and np.all(ctrl <= JOINT_UPPER + 1e-9))


def test_commands_stay_in_the_safe_ranges_and_falls_are_reset_free():
    env = OP3CourtEnv(agent="blind", seed=0)
    rng = np.random.default_rng(0)
    try:
        env.reset(seed=0)
        falls = 0
        for _ in range(400):
            action = rng.choice([-1.0, 1.0], size=20) * rng.uniform(0.5, 3.0, size=20)  # beyond [-1, 1] on purpose
            obs, reward, terminated, truncated, info = env.step(action.astype(np.float32))
            sent = obs["proprio"][PROPRIO_LAYOUT["command"]].reshape(5, 20)
            assert np.all(sent >= JOINT_LOWER - 1e-6) and np.all(sent <= JOINT_UPPER + 1e-6)
            assert _ctrl_in_safe_range(env)
            assert np.isfinite(reward)
            if terminated:
                falls += 1
                assert np.degrees(info["inclination"]) > 60.0  # terminated by the sensor-based tilt
                where_it_fell = info["eval"]["position"][:2].copy()
                obs, info = env.reset()
                rep = info["standup"]
                assert rep is not None and rep["success"], rep
                assert info["inclination"] < np.radians(25)
                # Reset-free: the robot got up where it fell (within a body length), it was not teleported.
                assert np.linalg.norm(info["eval"]["position"][:2] - where_it_fell) < 0.4
                assert info["experiment_time"] > 0
            elif truncated:
                env.reset()
        assert falls >= 3  # extreme random actions topple the robot
    finally:
        env.close()


def test_teleport_reset_moves_the_robot_and_needs_no_standup():
    env = OP3CourtEnv(agent="blind", seed=0, reset_mode="teleport")
    rng = np.random.default_rng(1)
    try:
        env.reset(seed=0)
        for _ in range(300):
            _, _, terminated, truncated, info = env.step(rng.choice([-1.0, 1.0], size=20).astype(np.float32))
            if terminated:
                break
        assert terminated
        fell_at = info["eval"]["position"][:2].copy()
        _, info = env.reset()
        assert info["standup"] is None
        assert info["inclination"] < np.radians(20)
        assert not np.allclose(info["eval"]["position"][:2], fell_at, atol=1e-3)
    finally:
        env.close()


def test_experiment_time_counts_standups_and_pauses():
    env = OP3CourtEnv(agent="blind", seed=0)
    rng = np.random.default_rng(2)
    try:
        env.reset(seed=0)
        steps = 0
        while True:
            steps += 1
            _, _, terminated, truncated, info = env.step(rng.choice([-1.0, 1.0], size=20).astype(np.float32))
            if terminated or truncated:
                break
        before = info["experiment_time"]
        assert before == pytest.approx(steps * 0.05, abs=1e-6)
        _, info = env.reset()
        spent = info["experiment_time"] - before
        # a get-up (seconds) plus the modelled pause between episodes
        assert spent >= env.config.inter_episode_pause_s + info["standup"]["duration_s"] - 1e-6
    finally:
        env.close()


def test_standing_still_earns_the_upright_reward_only():
    """Zero actions hold walk-ready: the upright reward, and a velocity estimate near zero (no free reward)."""
    env = OP3CourtEnv(agent="blind", seed=0)
    try:
        env.reset(seed=0)
        rewards = [env.step(np.zeros(20, np.float32))[1] for _ in range(40)]
        assert np.mean(rewards[10:]) == pytest.approx(env.config.w_upright, abs=0.03)
    finally:
        env.close()


class RobotOnly:
    """A simulated OP3 seen only through the Robot protocol — what the task gets on real hardware (no true pose,
    no teleport). Optionally corrupts frames from a given step on, as a failing sensor would."""

    def __init__(self, robot, nan_from_step: int | None = None, freeze_from_step: int | None = None):
        self._robot, self._steps = robot, 0
        self._nan_from, self._freeze_from = nan_from_step, freeze_from_step
        self._frozen = None
        self.control_dt = robot.control_dt

    def observe(self):
        return self._robot.observe()

    def act(self, targets):
        import dataclasses

        frame = self._robot.act(targets)
        self._steps += 1
        if self._nan_from is not None and self._steps >= self._nan_from:
            gyro = frame.gyro.copy()
            gyro[1] = np.nan
            frame = dataclasses.replace(frame, gyro=gyro)
        if self._freeze_from is not None and self._steps >= self._freeze_from:
            if self._frozen is None:
                self._frozen = frame
            frame = dataclasses.replace(self._frozen, time=frame.time)
        return frame

    def stand_up(self, page):
        return self._robot.stand_up(page)

    def close(self):
        self._robot.close()


def _sim(seed=0):
    from wildwalk.robot.sim_op3 import SimConfig, SimOP3

    return SimOP3(SimConfig(camera=False), seed=seed)


def test_the_task_runs_on_a_robot_without_simulator_hooks():
    robot = _sim()
    env = OP3CourtEnv(agent="blind", robot=RobotOnly(robot))
    try:
        obs, info = env.reset()
        assert "eval" not in info and obs["proprio"].shape == (262,)
        rng = np.random.default_rng(0)
        for _ in range(200):
            obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 20).astype(np.float32))
            assert "eval" not in info and np.isfinite(reward)
            if terminated or truncated:
                obs, info = env.reset()  # stand-up from sensors alone
                assert info["standup"] is None or info["standup"]["success"]
        with pytest.raises(ConfigError, match="pose"):
            OP3CourtEnv(agent="pose", robot=RobotOnly(robot))
    finally:
        env.close()
        robot.close()


@pytest.mark.parametrize("fault,kwargs", [("nan", {"nan_from_step": 5}), ("frozen", {"freeze_from_step": 5})])
def test_a_faulty_sensor_stream_stops_the_episode_and_is_flagged(fault, kwargs):
    robot = _sim()
    env = OP3CourtEnv(agent="blind", robot=RobotOnly(robot, **kwargs))
    try:
        env.reset()
        for step in range(1, 60):
            obs, reward, terminated, truncated, info = env.step(np.zeros(20, np.float32))
            assert np.all(np.isfinite(obs["proprio"]))  # no NaN ever reaches an observation
            if truncated:
                break
        assert truncated and not terminated and info["sensor_fault"] == fault
        assert reward == 0.0
    finally:
        env.close()
        robot.close()
