"""The optional gait clock: two numbers after the paper's 262, a phase that starts at 0 with every episode and
advances by control_dt/period of a turn per step; off by default (the paper's observation unchanged)."""

from __future__ import annotations

import math

import gymnasium
import numpy as np
import pytest

import wildwalk  # noqa: F401  (registers the env)
from wildwalk.errors import ConfigError
from wildwalk.task.config import TaskConfig
from wildwalk.task.history import PROPRIO_LAYOUT, clock_features, proprio_size
from wildwalk.task.relabel import inputs_from_proprio


def test_clock_features_are_the_phase_of_elapsed_control_time():
    assert np.allclose(clock_features(0, 0.05, 0.6), [0.0, 1.0])
    assert np.allclose(clock_features(3, 0.05, 0.6), [1.0, 0.0], atol=1e-6)  # 0.15 s of 0.6 s: a quarter turn
    assert np.allclose(clock_features(12, 0.05, 0.6), [0.0, 1.0], atol=1e-6)  # one whole period
    phi = 2 * math.pi * 7 * 0.05 / 0.8
    assert np.allclose(clock_features(7, 0.05, 0.8), [math.sin(phi), math.cos(phi)], atol=1e-6)


def test_the_env_appends_the_clock_and_restarts_it_every_episode():
    env = gymnasium.make("wildwalk/OP3Court-v0", agent="blind", seed=3, reset_mode="teleport",
                         config=TaskConfig(clock_period_s=0.6, reset_mode="teleport"))
    assert env.observation_space["proprio"].shape == (264,) == (proprio_size(5, clock=True),)
    obs, _ = env.reset(seed=3)
    assert obs["proprio"].shape == (264,)
    assert np.allclose(obs["proprio"][-2:], [0.0, 1.0])
    hold = np.zeros(20, np.float32)
    for k in range(1, 5):
        obs, *_ = env.step(hold)
        assert np.allclose(obs["proprio"][-2:], clock_features(k, 0.05, 0.6), atol=1e-6), k
    # the paper's slices are where they were: the heading change still sits right before the clock
    assert PROPRIO_LAYOUT["heading_change"].stop == 262
    obs, _ = env.reset()
    assert np.allclose(obs["proprio"][-2:], [0.0, 1.0])
    env.close()


def test_without_the_clock_the_observation_is_the_papers():
    env = gymnasium.make("wildwalk/OP3Court-v0", agent="blind", seed=3)
    assert env.observation_space["proprio"].shape == (262,)
    env.close()


def test_a_negative_period_is_refused_by_name():
    with pytest.raises(ConfigError, match="clock_period_s"):
        TaskConfig(clock_period_s=-0.6)


def test_relabelling_from_proprio_knows_the_clock():
    rng = np.random.default_rng(0)
    proprio = np.zeros((4, 264))
    proprio[:, PROPRIO_LAYOUT["gravity"]] = np.tile([0.0, 0.0, -1.0], 5)
    proprio[:, PROPRIO_LAYOUT["heading_change"]] = [1.0, 0.0]
    proprio[:, 262:] = rng.standard_normal((4, 2))
    with pytest.raises(ValueError, match="gait clock"):
        inputs_from_proprio(proprio[:, :263], np.ones(3), 5, clock=True)
    with_clock = inputs_from_proprio(proprio, np.ones(3), 5, clock=True)
    without = inputs_from_proprio(proprio[:, :262], np.ones(3), 5)
    # the clock enters the reward's inputs only as the stepping term's sin φ, read off each step's observation
    assert np.array_equal(with_clock[:, :-1], without[:, :-1])
    assert np.array_equal(with_clock[:, -1], proprio[1:, 262]) and np.all(without[:, -1] == 0.0)
