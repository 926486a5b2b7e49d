"""The code as it is learns to walk forward, straight and without falling, from the task's own reward — in minutes.

Learning to walk on the simulated OP3 takes hundreds of thousands of env steps (hours), too long for CI; the walking
test evaluates shipped weights, which shows nothing about the code of today. This stand-in keeps every part that
turns sensors into a reward exactly as the OP3 task runs it — the no-slip :class:`VelocityEstimator` (forward
kinematics of the OP3's legs), the gyro-integrated :class:`HeadingEstimator`, :class:`RewardFunction` (gate, window,
clip, upright, turning, fall penalty) with the reset-free preset's weights, and the fall test of
``task/termination`` — and replaces only the body: the legs play ROBOTIS-like scripted gait kinematics
(``velocity_eval.scripted_walk``) at a speed the policy chooses, the torso yaws at a rate it chooses, and jerky
changes of pace tip the torso forward (every change adds to the lean, which rights itself at 20 % per step when the
pace is steady; past 60° the robot has fallen: pacing back and forth at full stride gets there in a few steps,
while exploration noise of 0.5 keeps the lean near 20°, where the velocity gate still pays in full). The learner, replay, actor and policy are the real
ones (DMPO, n-step replay, actor loop).

The best policy is to stride forward at full pace, hold it steady and not turn. What each kind of bug does:
- velocity sign or estimator direction flipped: it learns to walk backwards (the pace check fails: the checks
  use the stand-in's ground truth, never the estimates under test);
- turning term's sign flipped: it spins (the turning check fails);
- fall penalty or termination broken: jerky pacing costs nothing (the fall check can fail);
- learner broken (no update, discounting or policy loss wrong): it stays near the untrained policy, which misses
  the bar — measured here too, before learning.
"""

from __future__ import annotations

import math
import time

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from wildwalk.actor import Actor
from wildwalk.agents.dmpo import DMPOAgent, DMPOConfig
from wildwalk.replay.buffer import ReplayBuffer
from wildwalk.robot.base import CONTROL_DT, SensorFrame
from wildwalk.task import termination
from wildwalk.task.attitude import up_z
from wildwalk.task.config import TaskConfig
from wildwalk.task.heading import HeadingEstimator, heading_change_features
from wildwalk.task.reward import RewardFunction
from wildwalk.task.velocity import VelocityEstimator
from wildwalk.task.velocity_eval import scripted_walk

# The reset-free preset's reward (experiments/blind_reset_free.json).
TASK = TaskConfig(fall_penalty=20.0, w_velocity=3.0, max_reward_speed=0.25, stance_gates_upright=True)
MAX_YAW_RATE = 1.5  # rad/s at |turn| = 1
LEAN_GAIN = 0.12  # rad of forward torso pitch per unit change of pace (either way) in one step
LEAN_DECAY = 0.8  # per step: the torso rights itself when the pace is steady
EPISODE_STEPS = 200  # 10 s


class ScriptedGaitWalker(gym.Env):
    """Actions: (pace, turn) in [-1, 1]². The legs follow ``scripted_walk`` with its clock advanced by pace·dt (a
    negative pace plays the gait backwards), so pace 1 gives the estimator's 0.136 m/s and 0 stands still."""

    def __init__(self, seed: int = 0):
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.observation_space = spaces.Dict({"proprio": spaces.Box(-np.inf, np.inf, (10,), np.float32)})
        self.dt = CONTROL_DT
        self._rng = np.random.default_rng(seed)
        self._reward = RewardFunction(TASK, self.dt)
        self._window = max(1, int(round(TASK.heading_window_s / self.dt)))

    def _frame(self) -> SensorFrame:
        pitch = self._lean  # the orientation estimate has no yaw (as on the OP3); the gyro has the yaw rate
        q = np.array([math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0])
        return SensorFrame(time=self._t, joint_pos=scripted_walk(self._clock),
                           accel=9.81 * np.array([-math.sin(pitch), 0.0, math.cos(pitch)]),
                           gyro=np.array([0.0, self._lean_rate, self._yaw_rate]), orientation=q, image=None)

    def _obs(self, velocity: np.ndarray) -> dict[str, np.ndarray]:
        phase = 2 * math.pi * 2.0 * self._clock  # scripted_walk's 2 Hz cycle
        x = np.concatenate([self._previous, [self._lean, self._lean_rate], heading_change_features(
            self._heading.window_change), [velocity[0], self._velocity.support_height, math.sin(phase),
                                           math.cos(phase)]])
        return {"proprio": x[:10].astype(np.float32)}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._t, self._clock, self._steps = 0.0, 0.0, 0
        self._lean, self._lean_rate, self._yaw_rate = float(self._rng.normal(0.0, 0.05)), 0.0, 0.0
        self._previous = np.zeros(2)
        self._heading, self._velocity = HeadingEstimator(self._window, self.dt), VelocityEstimator(self.dt)
        frame = self._frame()
        self._heading.reset(frame)
        self._velocity.reset(frame)
        self._reward.reset()
        self.heading, self.gait_time = 0.0, 0.0  # ground truth, for judging only
        return self._obs(np.zeros(3)), {}

    def step(self, action):
        pace, turn = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        lean = LEAN_DECAY * self._lean + LEAN_GAIN * abs(pace - self._previous[0])
        self._lean_rate, self._lean = (lean - self._lean) / self.dt, lean
        self._yaw_rate = MAX_YAW_RATE * turn
        self.heading += self._yaw_rate * self.dt
        self._previous = np.array([pace, turn])
        self._clock += pace * self.dt
        self.gait_time += pace * self.dt
        self._t += self.dt
        self._steps += 1
        frame = self._frame()
        self._heading.update(frame)
        velocity = self._velocity.update(frame, self._heading.last_delta)
        uz = up_z(frame.orientation)
        fell = termination.terminated(uz, TASK)
        paid = self._reward.step(float(velocity[0]), self._velocity.support_height, uz,
                                 self._heading.window_change, fell)
        info = {"speed_estimate": float(velocity[0]), "heading": self.heading}
        return self._obs(velocity), paid.reward, fell, self._steps >= EPISODE_STEPS, info


CONFIG = DMPOConfig(
    policy_learning_rate=3e-4,  # a 2-D task and a few thousand steps (the OP3 runs use 1e-4)
    critic_learning_rate=3e-4,
    batch_size=128,
    epsilon_mean=0.01,  # as in the Pendulum test: the mean may move faster in a short run
    epsilon_stddev=1e-4,
    v_min=-50.0,  # returns: about -20 for a fall, up to about +40 for a whole walk
    v_max=60.0,
    policy_hidden=(64, 64),
    critic_hidden=(128, 128),
)
SEED = 0
TRAIN_EPISODES = 30  # at most 6,000 env steps
WARMUP_EPISODES = 2
EVAL_EPISODES = 3
# Pass: a mean pace ≥ 0.75 (the estimator then reads ≥ 0.1 m/s), |heading change| ≤ 8 rad in 10 s, no fall.
# The heading bound is what the turning term enforces: it charges fast turns (spinning at 1.5 rad/s, 15 rad in
# 10 s, costs 0.54 per step) and leaves slow ones almost free by design (0.4 rad/s costs 0.04), so a policy
# learned in 6,000 steps still drifts (seed 0: 4.1 rad in 10 s); one paid for turning spins at full rate.
MIN_PACE, MAX_HEADING_CHANGE = 0.75, 8.0


def evaluate(env: ScriptedGaitWalker, actor: Actor) -> dict:
    """Judged by the stand-in's ground truth — how far the gait clock ran forward, the true heading — never by the
    estimates under test."""
    paces, headings, falls = [], [], 0
    for _ in range(EVAL_EPISODES):
        episode = actor.run_episode(deterministic=True)
        falls += int(episode.discounts[-1] == 0.0)
        paces.append(env.gait_time / (len(episode) * env.dt))
        headings.append(abs(env.heading))
    return {"pace": float(np.mean(paces)), "heading_change": float(max(headings)), "falls": falls}


def train(config: DMPOConfig, episodes: int, seed: int = SEED) -> dict:
    env, eval_env = ScriptedGaitWalker(seed), ScriptedGaitWalker(seed + 1000)
    agent = DMPOAgent(config, env.observation_space, env.action_space, seed=seed)
    actor = Actor(env, agent.make_policy(), agent.learner, seed=seed)
    evaluator = Actor(eval_env, agent.make_policy(), agent.learner, seed=seed + 1000)
    replay = ReplayBuffer(100_000, n_step=config.n_step, discount=config.discount, seed=seed)
    before = evaluate(eval_env, evaluator)
    start, steps = time.time(), 0
    for index in range(episodes):
        episode = actor.run_episode()
        replay.insert(episode)
        steps += len(episode)
        if index + 1 < WARMUP_EPISODES:
            continue
        for _ in range(len(episode)):
            agent.learner.step(replay.sample(config.batch_size))
    return {"before": before, "after": evaluate(eval_env, evaluator), "env_steps": steps,
            "seconds": time.time() - start}


def passes(result: dict) -> bool:
    return (result["pace"] >= MIN_PACE and result["heading_change"] <= MAX_HEADING_CHANGE
            and result["falls"] == 0)


def test_the_stand_in_pays_what_the_op3_task_pays():
    """The body is a stand-in, the reward is not: pace 1 straight earns the velocity term (0.136 m/s of no-slip
    estimate through the gate), standing earns only the upright term, turning is charged, a jerk falls."""
    env = ScriptedGaitWalker()
    env.reset(seed=0)
    walk = [env.step(np.array([1.0, 0.0]))[1] for _ in range(60)][20:]
    env.reset(seed=0)
    stand = [env.step(np.array([0.0, 0.0]))[1] for _ in range(60)][20:]
    env.reset(seed=0)
    spin = [env.step(np.array([0.0, 1.0]))[1] for _ in range(60)][20:]
    assert np.mean(walk) == pytest.approx(TASK.w_velocity * 0.136 + TASK.w_upright, abs=0.05)
    assert np.mean(stand) == pytest.approx(TASK.w_upright, abs=2e-3)  # the start's small lean settling
    # 1.5 rad/s: 0.75 rad per 500 ms, charged w_turning · (1 − cos 0.75) = 0.54 per step, the upright term paid
    assert np.mean(spin) == pytest.approx(TASK.w_upright - TASK.w_turning * (1 - math.cos(0.75)), abs=0.01)
    env.reset(seed=0)
    falls = [env.step(np.array([pace, 0.0]))[2] for pace in [1.0, -1.0] * 8]
    assert any(falls)


@pytest.mark.slow
def test_dmpo_learns_to_walk_forward_straight_from_the_task_reward():
    result = train(CONFIG, TRAIN_EPISODES)
    print(f"\nbefore learning {result['before']}  after {result['after']}  "
          f"({result['env_steps']} env steps, {result['seconds']:.0f} s)")
    assert not passes(result["before"]), "the untrained agent (what a broken learner keeps) should miss the bar"
    assert passes(result["after"]), f"DMPO did not learn to walk straight ahead: {result['after']}"
