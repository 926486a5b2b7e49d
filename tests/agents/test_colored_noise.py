"""Colored exploration noise: unit variance per step, correlated across steps for pink, white for exponent 0, a
fresh draw per episode, and reproducible per actor seed; deterministic (evaluation) actions use none."""

from __future__ import annotations

import numpy as np
import pytest

from wildwalk.exploration import ColoredNoise, Exploration


def _sequence(noise: ColoredNoise, steps: int) -> np.ndarray:
    return np.stack([noise.standard_normal(noise.action_dim, dtype=np.float32) for _ in range(steps)])


def _lag1(x: np.ndarray) -> float:
    return float(np.mean([np.corrcoef(x[:-1, i], x[1:, i])[0, 1] for i in range(x.shape[1])]))


def test_pink_noise_is_unit_variance_and_correlated_in_time_white_is_not():
    pink = ColoredNoise(1.0, 20, np.random.default_rng(0))
    white = ColoredNoise(0.0, 20, np.random.default_rng(0))
    pink.new_episode()
    white.new_episode()
    p, w = _sequence(pink, 1000), _sequence(white, 1000)
    assert p.shape == (1000, 20) and p.dtype == np.float32
    assert np.std(p) == pytest.approx(1.0, abs=0.15) and np.std(w) == pytest.approx(1.0, abs=0.05)
    assert _lag1(p) > 0.4  # neighbouring steps move together ...
    assert abs(_lag1(w)) < 0.05  # ... white noise does not


def test_each_episode_draws_new_noise_and_a_seed_reproduces_it():
    a = ColoredNoise(1.0, 4, np.random.default_rng(7), chunk_steps=50)
    b = ColoredNoise(1.0, 4, np.random.default_rng(7), chunk_steps=50)
    a.new_episode()
    b.new_episode()
    first_a, first_b = _sequence(a, 30), _sequence(b, 30)
    np.testing.assert_array_equal(first_a, first_b)
    a.new_episode()
    assert not np.allclose(_sequence(a, 30), first_a)
    assert _sequence(b, 60).shape == (60, 4)  # past the chunk: a new chunk is drawn, never an error
    with pytest.raises(ValueError, match="4 action dimensions"):
        b.standard_normal(3)
    with pytest.raises(ValueError):
        ColoredNoise(3.0, 4, np.random.default_rng(0))


def _pendulum():
    import gymnasium

    return gymnasium.wrappers.TransformObservation(
        gymnasium.wrappers.RescaleAction(gymnasium.make("Pendulum-v1", max_episode_steps=200), -1.0, 1.0),
        lambda o: {"proprio": np.asarray(o, np.float32)},
        gymnasium.spaces.Dict({"proprio": gymnasium.spaces.Box(-np.inf, np.inf, (3,), np.float32)}),
    )


def _agent(env, init_policy_std: float):
    from wildwalk.agents.dmpo.agent import DMPOAgent
    from wildwalk.agents.dmpo.config import DMPOConfig

    return DMPOAgent(DMPOConfig(policy_hidden=(8,), critic_hidden=(8,), init_policy_std=init_policy_std),
                     env.observation_space, env.action_space, seed=0)


def test_actor_explores_with_pink_noise_but_evaluates_without_noise():
    from wildwalk.actor import Actor

    env = _pendulum()
    agent = _agent(env, 0.5)
    pink = Actor(env, agent.make_policy(), None, seed=1, exploration=Exploration(exponent=1.0))
    white = Actor(env, agent.make_policy(), None, seed=1)
    lag, explored = {}, {}
    for name, actor in (("pink", pink), ("white", white)):
        ep = explored[name] = actor.run_episode()
        mean = ep.actions.mean()
        lag[name] = float(np.corrcoef(ep.actions[:-1, 0] - mean, ep.actions[1:, 0] - mean)[0, 1])
    assert lag["pink"] > lag["white"] + 0.2
    # Evaluation: every action is the policy's mean at the observation it was taken on — no noise of either kind.
    # (Mutation killed: the actor not passing ``deterministic`` on, so evaluation acts with exploration noise.)
    def means(ep):
        return np.stack([actor.policy.act({"proprio": o}, 0, deterministic=True)
                         for o in ep.observations["proprio"][:-1]])

    for name, actor in (("pink", pink), ("white", white)):
        ep = actor.run_episode(deterministic=True)
        np.testing.assert_allclose(ep.actions, means(ep), atol=1e-6)
        # The check can tell: exploring, the same actor's actions lie far from the means (init std 0.5).
        assert np.mean(np.abs(explored[name].actions - means(explored[name]))) > 0.1
    env.close()


def test_the_noise_scale_sizes_the_acting_noise_against_the_policys_std():
    """scale 0.5 acts with half the policy's σ: the actions' spread about the policy's mean halves, white or pink."""
    from wildwalk.actor import Actor

    env = _pendulum()
    agent = _agent(env, 0.2)  # small enough that clipping at ±1 leaves the spread alone
    policy = agent.make_policy()

    def spread(exploration: Exploration) -> float:
        ep = Actor(env, policy, None, seed=3, exploration=exploration).run_episode()
        means = np.stack([policy.act({"proprio": o}, 0, deterministic=True) for o in ep.observations["proprio"][:-1]])
        return float(np.std(ep.actions - means))

    for exponent in (0.0, 1.0):
        full, half = spread(Exploration(exponent, 1.0)), spread(Exploration(exponent, 0.5))
        assert full == pytest.approx(0.2, rel=0.35)
        assert half / full == pytest.approx(0.5, abs=0.1)


def test_the_paper_s_noise_is_the_generator_itself_and_bad_settings_are_refused_by_name():
    from wildwalk.agents.dmpo.config import DMPOConfig
    from wildwalk.builders import build_exploration
    from wildwalk.config import RunConfig
    from wildwalk.errors import ConfigError

    rng = np.random.default_rng(0)
    assert Exploration().source(4, rng) is rng  # white at scale 1: a plain Gaussian policy's random stream
    assert isinstance(Exploration(0.0, 0.5).source(4, rng), ColoredNoise)
    config = RunConfig(dmpo=DMPOConfig(exploration_noise_exponent=1.0, exploration_noise_scale=0.5))
    assert build_exploration(config) == Exploration(1.0, 0.5)
    for bad in (0.0, -1.0, 5.0, True):
        with pytest.raises(ConfigError, match="exploration_noise_scale"):
            DMPOConfig(exploration_noise_scale=bad)
        if bad is not True:
            with pytest.raises(ValueError, match="noise scale"):
                Exploration(1.0, bad)
