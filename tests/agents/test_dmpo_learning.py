"""DMPO learns: Pendulum-v1 swing-up (actions rescaled to [-1, 1], observations as {"proprio": obs}).

Runs the real pieces end to end — the env factory, the actor loop, the replay buffer with n-step returns, the
jitted learner step and the actor-side policy. Pass criterion: the mean deterministic evaluation return over
EVAL_EPISODES is above THRESHOLD, which the same agent before learning (what a zero-learning-rate agent keeps for
ever: its parameters never change) and a uniformly random agent clearly miss — both are measured here too.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from wildwalk.actor import Actor
from wildwalk.agents.dmpo import DMPOAgent, DMPOConfig
from wildwalk.envs import make_gym_env
from wildwalk.replay.buffer import ReplayBuffer

# Hyperparameters of this test, all visible. The MPO duals, bounds and update periods are the OP3 defaults except
# where a 1-D, 200-step task wants otherwise (noted).
CONFIG = DMPOConfig(
    policy_learning_rate=3e-4,  # faster than the OP3's 1e-4: a tiny task, a few thousand steps
    critic_learning_rate=3e-4,
    batch_size=128,
    n_step=5,
    discount=0.99,
    epsilon_mean=0.01,  # 4x the OP3's 0.0025: the mean may move faster (seed 1 failed at 0.0025 in 25 episodes)
    epsilon_stddev=1e-4,  # the OP3's 1e-6 is for 20 joints and a million steps; here std must shrink in minutes
    v_min=-1000.0,  # Pendulum rewards are in [-16.3, 0]; discounted returns reach about -1000
    v_max=10.0,
    policy_hidden=(64, 64),
    critic_hidden=(128, 128),
)
SEED = 0
TRAIN_EPISODES = 30  # 200 steps each: 6,000 environment steps, 5,800 SGD steps
SGD_PER_ENV_STEP = 1.0
WARMUP_EPISODES = 2
EVAL_EPISODES = 10
# Mean deterministic evaluation return. Observed on the 2-core dev machine with this file's settings: seeds 0-4
# ended at -292, -216, -165, -252, -287; the same agents before learning -1242 ... -1458; random ≈ -1040.
THRESHOLD = -400.0


def evaluate(actor: Actor, episodes: int) -> float:
    return float(np.mean([actor.run_episode(deterministic=True).rewards.sum() for _ in range(episodes)]))


def random_return(episodes: int, seed: int) -> float:
    env = make_gym_env("gym:Pendulum-v1", seed=seed)
    returns = []
    for i in range(episodes):
        env.reset(seed=seed + i)
        total, done = 0.0, False
        while not done:
            _, r, term, trunc, _ = env.step(env.action_space.sample())
            total, done = total + r, term or trunc
        returns.append(total)
    return float(np.mean(returns))


def train_pendulum(config: DMPOConfig, train_episodes: int, seed: int = SEED) -> dict:
    env, eval_env = make_gym_env("gym:Pendulum-v1", seed=seed), make_gym_env("gym:Pendulum-v1", seed=seed + 1000)
    agent = DMPOAgent(config, env.observation_space, env.action_space, seed=seed)
    actor = Actor(env, agent.make_policy(), agent.learner, seed=seed)
    evaluator = Actor(eval_env, agent.make_policy(), agent.learner, seed=seed + 1000)
    replay = ReplayBuffer(100_000, n_step=config.n_step, discount=config.discount, seed=seed)

    before = evaluate(evaluator, EVAL_EPISODES)
    start, metrics, curve = time.time(), {}, []
    for episode_index in range(train_episodes):
        episode = actor.run_episode()
        replay.insert(episode)
        curve.append(float(episode.rewards.sum()))
        if episode_index + 1 < WARMUP_EPISODES:
            continue
        for _ in range(int(len(episode) * SGD_PER_ENV_STEP)):
            metrics = agent.learner.step(replay.sample(config.batch_size))
    after = evaluate(evaluator, EVAL_EPISODES)
    return {"before": before, "after": after, "curve": curve, "metrics": metrics,
            "seconds": time.time() - start, "sgd_steps": agent.learner.sgd_steps}


@pytest.mark.slow
def test_dmpo_learns_pendulum_swing_up():
    result = train_pendulum(CONFIG, TRAIN_EPISODES)
    random = random_return(EVAL_EPISODES, SEED + 2000)
    print(f"\nrandom {random:.0f}  before learning {result['before']:.0f}  after {result['after']:.0f}  "
          f"threshold {THRESHOLD:.0f}  ({result['sgd_steps']} SGD steps, {result['seconds']:.0f} s)\n"
          f"training returns {[round(r) for r in result['curve']]}\nlast metrics {result['metrics']}")
    assert result["metrics"]["skipped_updates"] == 0
    assert random < THRESHOLD - 300, "the task is too easy for this threshold to mean anything"
    assert result["before"] < THRESHOLD - 300, "the untrained (zero-learning-rate) agent should fail clearly"
    assert result["after"] > THRESHOLD, f"DMPO did not learn: {result['after']:.0f} <= {THRESHOLD}"


@pytest.mark.slow
def test_crossq_dmpo_learns_pendulum_swing_up():
    """The same task and threshold with CrossQ's critic (batch renorm, no target critic, Adam β1 0.5): the joint
    pass must learn at least as well as the target-critic learner (seeds 0-4 above: -292 ... -165). Observed on
    the 2-core dev machine: seeds 0 and 1 ended at -160 and -201, the same agents untrained at -1242 and -1387."""
    config = CONFIG.replace(critic_batch_renorm=True, batch_renorm_warmup=1000, adam_beta1=0.5)
    result = train_pendulum(config, TRAIN_EPISODES)
    print(f"\nbefore learning {result['before']:.0f}  after {result['after']:.0f}  threshold {THRESHOLD:.0f}  "
          f"({result['sgd_steps']} SGD steps, {result['seconds']:.0f} s)")
    assert result["metrics"]["skipped_updates"] == 0
    assert result["before"] < THRESHOLD - 300, "the untrained (zero-learning-rate) agent should fail clearly"
    assert result["after"] > THRESHOLD, f"CrossQ-DMPO did not learn: {result['after']:.0f} <= {THRESHOLD}"


@pytest.mark.slow
def test_pessimistic_ensemble_dmpo_learns_pendulum_swing_up():
    """The same task and threshold with two critics and the bootstrap from the lower-valued of the two (TD3's
    clipped double Q in REDQ's form): pessimism must not stop DMPO from learning a task it learns alone."""
    config = CONFIG.replace(num_critics=2, critic_min_over=2)
    result = train_pendulum(config, TRAIN_EPISODES)
    print(f"\nbefore learning {result['before']:.0f}  after {result['after']:.0f}  threshold {THRESHOLD:.0f}  "
          f"({result['sgd_steps']} SGD steps, {result['seconds']:.0f} s, members apart by "
          f"{result['metrics']['q_member_spread']:.1f})")
    assert result["metrics"]["skipped_updates"] == 0
    assert result["metrics"]["q_member_spread"] > 0.0, "two critics that agree exactly are one critic"
    assert result["before"] < THRESHOLD - 300, "the untrained (zero-learning-rate) agent should fail clearly"
    assert result["after"] > THRESHOLD, f"ensemble DMPO did not learn: {result['after']:.0f} <= {THRESHOLD}"


if __name__ == "__main__":
    test_dmpo_learns_pendulum_swing_up()
