"""The acting noise fades out as the torso tilts (``dmpo.noise_fade_from_deg`` / ``noise_fade_to_deg``): all of it at
or below the first inclination, none at or above the second, linear between, read from the step before's
``info["inclination"]`` — on the real OP3 task env as on a test env that reports the key — and never in evaluation."""

from __future__ import annotations

import math

import gymnasium
import numpy as np
import pytest

from wildwalk.exploration import ColoredNoise, Exploration


def test_the_gain_is_one_below_the_fade_zero_above_it_and_linear_between():
    fade = Exploration(1.0, 1.0, (0.2, 0.4))
    for inclination, gain in ((0.0, 1.0), (0.2, 1.0), (0.25, 0.75), (0.3, 0.5), (0.4, 0.0), (1.2, 0.0)):
        assert fade.gain({"inclination": inclination}) == pytest.approx(gain)
    assert Exploration(1.0).gain({}) == 1.0  # no fade: nothing read, any env
    from wildwalk.errors import WildwalkError

    with pytest.raises(WildwalkError, match="noise_fade_from_deg.*inclination"):
        fade.gain({"reward_terms": None})
    for bad in ((0.4, 0.2), (0.0, 0.2), (0.2, 2.0), (0.2, math.nan)):
        with pytest.raises(ValueError, match="noise fade"):
            Exploration(1.0, 1.0, bad)
    # A fade needs the noise source it scales, even for the paper's white noise at scale 1.
    assert isinstance(Exploration(0.0, 1.0, (0.2, 0.4)).source(3, np.random.default_rng(0)), ColoredNoise)


def test_the_settings_are_degrees_refused_by_name_and_reach_the_actors_as_radians():
    from wildwalk.agents.dmpo.config import DMPOConfig
    from wildwalk.builders import build_exploration
    from wildwalk.config import RunConfig
    from wildwalk.errors import ConfigError

    config = RunConfig(dmpo=DMPOConfig(exploration_noise_exponent=1.0, noise_fade_from_deg=12.0, noise_fade_to_deg=20.0))
    built = build_exploration(config)
    assert built.fade == pytest.approx((math.radians(12.0), math.radians(20.0)))
    assert build_exploration(RunConfig()).fade is None
    for lo, hi in ((20.0, 12.0), (0.0, 20.0), (12.0, 95.0), (12.0, 0.0), (-5.0, 10.0)):
        with pytest.raises(ConfigError, match="noise_fade_to_deg"):
            DMPOConfig(noise_fade_from_deg=lo, noise_fade_to_deg=hi)
    with pytest.raises(ConfigError, match="noise_fade_from_deg"):
        DMPOConfig(noise_fade_from_deg=math.inf, noise_fade_to_deg=20.0)


class _AngleAsInclination(gymnasium.Wrapper):
    """Pendulum reporting half its angle from upright as ``info["inclination"]`` (hanging: 90°), so that its swings,
    which keep the energy of their random start, sweep a fade from one end to the other."""

    def _angle(self) -> float:
        return abs(float(self.env.unwrapped.state[0] + math.pi) % (2 * math.pi) - math.pi) / 2

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return obs, {**info, "inclination": self._angle()}

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, {**info, "inclination": self._angle()}


def _pendulum(report_inclination: bool):
    env = gymnasium.wrappers.RescaleAction(gymnasium.make("Pendulum-v1", max_episode_steps=200), -1.0, 1.0)
    if report_inclination:
        env = _AngleAsInclination(env)
    return gymnasium.wrappers.TransformObservation(
        env, lambda o: {"proprio": np.asarray(o, np.float32)},
        gymnasium.spaces.Dict({"proprio": gymnasium.spaces.Box(-np.inf, np.inf, (3,), np.float32)}))


def test_the_actor_shakes_the_upright_pendulum_and_not_the_tilted_one():
    """Each action's distance from the policy's mean is σ × the gain of the angle reported the step before: zero at
    or past the fade's end (exactly the mean), σ-sized below its start, in proportion between. (Mutations checked
    to fail it: the gain never set, and the fade inverted.)"""
    from wildwalk.actor import Actor
    from wildwalk.agents.dmpo.agent import DMPOAgent
    from wildwalk.agents.dmpo.config import DMPOConfig

    env = _pendulum(report_inclination=True)
    std = 0.1
    agent = DMPOAgent(DMPOConfig(policy_hidden=(8,), critic_hidden=(8,), init_policy_std=std),
                      env.observation_space, env.action_space, seed=0)
    policy = agent.make_policy()
    lo, hi = 1.1, 1.4  # half-angles from upright: hanging (π/2) is past the end, a swing's top is before the start
    actor = Actor(env, policy, None, seed=5, exploration=Exploration(0.0, 1.0, (lo, hi)))
    quiet, full, partial = [], [], []
    for _ in range(8):
        ep = actor.run_episode()
        obs = ep.observations["proprio"]
        angles = np.abs(np.arctan2(obs[:, 1], obs[:, 0])) / 2  # the inclination reported before each action
        means = np.stack([policy.act({"proprio": o}, 0, deterministic=True) for o in obs[:-1]])
        for a, m, angle in zip(ep.actions[:, 0], means[:, 0], angles[:-1]):
            gain = min(1.0, max(0.0, (hi - angle) / (hi - lo)))
            (quiet if gain == 0 else full if gain == 1 else partial).append((a - m, gain))
    assert len(quiet) > 100 and len(full) > 30 and len(partial) > 10  # the pendulum visits all three
    np.testing.assert_allclose([d for d, _ in quiet], 0.0, atol=1e-6)
    assert np.std([d for d, _ in full]) == pytest.approx(std, rel=0.35)
    assert np.std([d / g for d, g in partial if g > 0.2]) == pytest.approx(std, rel=0.5)
    env.close()


def test_a_fade_on_an_env_without_an_inclination_is_refused_by_name():
    from wildwalk.actor import Actor
    from wildwalk.agents.dmpo.agent import DMPOAgent
    from wildwalk.agents.dmpo.config import DMPOConfig
    from wildwalk.errors import WildwalkError

    env = _pendulum(report_inclination=False)
    agent = DMPOAgent(DMPOConfig(policy_hidden=(8,), critic_hidden=(8,)), env.observation_space, env.action_space,
                      seed=0)
    actor = Actor(env, agent.make_policy(), None, seed=0, exploration=Exploration(1.0, 1.0, (0.2, 0.4)))
    with pytest.raises(WildwalkError, match="noise_fade_from_deg"):
        actor.run_episode()
    actor.run_episode(deterministic=True)  # evaluation uses no noise and reads no inclination
    env.close()


def test_on_the_op3_the_first_action_is_faded_by_the_standing_robot_s_own_imu_tilt():
    """The real task env reports the IMU's inclination at reset and every step; the walk-ready OP3 stands about 7°
    from vertical, so a fade that ends at 5° acts on the mean from the first step and one that starts at 15° does not."""
    from wildwalk.actor import Actor
    from wildwalk.builders import build_agent, build_env, build_exploration
    from wildwalk.presets import starting_config
    import dataclasses

    base = starting_config("op3-court", "blind")
    runs = {}
    for name, (lo, hi) in (("quiet", (3.0, 5.0)), ("full", (15.0, 25.0))):
        config = dataclasses.replace(base, dmpo=dataclasses.replace(base.dmpo, noise_fade_from_deg=lo,
                                                                    noise_fade_to_deg=hi))
        env = build_env(config, seed=0)
        policy = build_agent(config, env).make_policy()
        ep = Actor(env, policy, None, seed=1, max_episode_steps=3, exploration=build_exploration(config)).run_episode()
        assert math.degrees(ep.info["reset_info"]["inclination"]) == pytest.approx(7.4, abs=2.0)
        mean = policy.act({k: v[0] for k, v in ep.observations.items()}, 0, deterministic=True)
        runs[name] = float(np.max(np.abs(ep.actions[0] - mean)))
        env.close()
    assert runs["quiet"] < 1e-6
    assert runs["full"] > 0.02  # σ 0.1 of noise on 20 joints
