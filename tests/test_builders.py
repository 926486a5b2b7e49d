"""The composition root: one env, agent and policy for one RunConfig, wherever they are built."""

from __future__ import annotations

import numpy as np
import pytest

import wildwalk.pretrained as pretrained
from wildwalk import builders
from wildwalk.config import RunConfig
from wildwalk.errors import ConfigError, WildwalkError


def test_the_camera_image_size_reaches_the_observation_and_the_networks():
    """--sim-image-size N: the robot renders N x N, the env's observation space says so, the encoder adapts."""
    config = RunConfig().replace("sim", image_size=32).replace("dmpo", encoder_channels=(4, 4, 4))
    env = builders.build_env(config, seed=0)
    try:
        assert env.observation_space["pixels"].shape == (2, 32, 32, 3)
        obs, _ = env.reset(seed=0)
        assert obs["pixels"].shape == (2, 32, 32, 3)
        policy = builders.build_agent(config, env).make_policy()
        action = policy.act(obs, rng=0, deterministic=True)
        assert action.shape == env.action_space.shape and np.all(np.abs(action) <= 1)
    finally:
        env.close()


def test_an_unsupported_image_size_is_refused_up_front():
    with pytest.raises(ConfigError, match="sim.image_size"):
        RunConfig().replace("sim", image_size=65)


def test_a_policy_loads_without_building_a_learner(monkeypatch):
    """Acting needs the encoder and the policy network only: no critic, target networks or optimiser state."""
    import wildwalk.agents.dmpo.agent as agent_module
    import wildwalk.agents.dmpo.learner as learner_module

    def refuse(*args, **kwargs):
        raise AssertionError("a learner was built to load a policy")

    monkeypatch.setattr(learner_module.DMPOLearner, "__init__", refuse)
    monkeypatch.setattr(agent_module.DMPOLearner, "__init__", refuse)
    run_dir = pretrained.source("blind-walk")
    config = RunConfig.load(run_dir / "config.json")
    env = builders.build_env(config, seed=0)
    try:
        policy, counters, path = builders.load_policy(run_dir, config, env)
        obs, _ = env.reset(seed=0)
        assert policy.act(obs, rng=0, deterministic=True).shape == env.action_space.shape
        assert path.name == "policy.msgpack" and policy.version == counters["sgd_steps"] > 0
    finally:
        env.close()


def test_actor_seeds_are_distinct_per_actor_and_per_run():
    seeds = {builders.actor_seed(run, i) for run in range(3) for i in (*range(5), builders.EVAL_ACTOR_INDEX)}
    assert len(seeds) == 3 * 6


def test_location_and_context_fall_back_to_the_sim_section_then_the_defaults():
    config = RunConfig().replace("sim", location="home", context="black-floor")
    assert (builders.run_location(config), builders.run_context(config)) == ("home", "black-floor")
    config = config.replace("train", location="lab", context="robot3")
    assert (builders.run_location(config), builders.run_context(config)) == ("lab", "robot3")
    env = builders.build_env(config, seed=1, context="extra-wall")
    try:
        assert (env.unwrapped.location, env.unwrapped.context) == ("lab", "extra-wall")
    finally:
        env.close()


def test_an_unknown_robot_kind_is_a_clear_error():
    with pytest.raises(WildwalkError, match="--robot must be 'sim' or 'ros'"):
        builders.build_env(RunConfig(), seed=0, robot="mars")
