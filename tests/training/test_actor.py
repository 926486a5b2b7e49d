"""The actor loop on a real Gymnasium env with a trivial random policy (not a stand-in for DMPO's)."""

import threading

import numpy as np
import pytest

from wildwalk.actor import Actor
from wildwalk.envs import make_gym_env
from wildwalk.errors import ConfigError


class RandomPolicy:
    """Uniform random actions in [-1, 1]; records which weights version it was given."""

    def __init__(self, action_dim, seed=0):
        self.rng = np.random.default_rng(seed)
        self.action_dim = action_dim
        self.versions = []

    def update(self, version, params):
        self.versions.append(version)

    def act(self, obs, rng, deterministic=False):
        assert isinstance(rng, np.random.Generator)
        return np.zeros(self.action_dim) if deterministic else self.rng.uniform(-1, 1, self.action_dim)


class CountingWeights:
    def __init__(self):
        self.version = 0
        self.calls = 0

    def get_weights(self):
        self.calls += 1
        self.version += 1
        return self.version, {"w": self.version}


def test_episode_shapes_truncation_and_weights_per_episode():
    env = make_gym_env("gym:Pendulum-v1", seed=0)
    weights = CountingWeights()
    policy = RandomPolicy(1)
    actor = Actor(env, policy, weights, actor_id=3, seed=1, location="lab")
    episodes = []
    actor.run(episodes.append, threading.Event(), max_episodes=2)
    assert weights.calls == 2 and policy.versions == [1, 2]
    for i, e in enumerate(episodes):
        assert len(e) == 200  # Pendulum truncates at 200 steps
        assert e.observations["proprio"].shape == (201, 3)
        assert e.actions.shape == (200, 1) and np.all(np.abs(e.actions) <= 1)
        assert np.all(e.discounts == 1.0)  # truncation bootstraps
        assert e.info["actor"] == 3 and e.info["location"] == "lab" and e.info["policy_version"] == i + 1
        assert e.info["truncated"] and not e.info["terminated"]
        np.testing.assert_allclose(e.info["episode_return"], e.rewards.sum(), rtol=1e-5)
    assert episodes[0].info["episode_id"] != episodes[1].info["episode_id"]
    # observations chain: o_{t+1} is what the env returned after a_t (not a shared, overwritten buffer)
    assert not np.allclose(episodes[0].observations["proprio"][0], episodes[0].observations["proprio"][-1])


def test_termination_sets_discount_zero():
    env = make_gym_env("gym:MountainCarContinuous-v0", seed=0)

    class PushRight(RandomPolicy):
        def act(self, obs, rng, deterministic=False):  # bang-bang on velocity reaches the flag
            return np.array([1.0 if obs["proprio"][1] >= 0 else -1.0])

    e = Actor(env, PushRight(1), None, seed=0).run_episode()
    assert e.info["terminated"] and e.discounts[-1] == 0.0 and np.all(e.discounts[:-1] == 1.0)


def test_actions_rescaled_to_unit_box():
    env = make_gym_env("gym:Pendulum-v1")
    assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)


def test_bad_env_name_names_field():
    with pytest.raises(ConfigError, match="'env'"):
        make_gym_env("pendulum")


def test_nan_observation_stops_and_flags_the_episode():
    import gymnasium

    class NaNAt(gymnasium.ObservationWrapper):
        """A sensor that starts reporting NaN at step 5."""

        def __init__(self, env):
            super().__init__(env)
            self.t = 0

        def reset(self, **kw):
            self.t = 0
            return super().reset(**kw)

        def step(self, action):
            self.t += 1
            return super().step(action)

        def observation(self, obs):
            return {"proprio": np.full(3, np.nan, np.float32)} if self.t >= 5 else obs

    env = NaNAt(make_gym_env("gym:Pendulum-v1"))
    e = Actor(env, RandomPolicy(1), None, seed=0).run_episode()
    assert len(e) == 5 and e.info["invalid"] and e.info["fault"]
