"""The court task's mirror (wildwalk.task.mirror) and the learner's use of it (dmpo.mirror_probability).

Why: a mirrored transition is fed to the learner with the reward of the original. If any block of the observation
reflected wrongly — a history slice off by one, the heading's sign, the velocity estimate's axis, the clock — the
learner would see states no robot produces, paid as if they were good: a silent poison. So the reflection is
checked through the task's own estimators (forward kinematics, heading, velocity, reward) on a sequence of sensor
frames and their mirror images, and the action map through the env's own scaler.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from tests.task.conftest import frame, quat_axis_angle
from wildwalk.agents.dmpo.augment import mirror_actions, mirror_transitions
from wildwalk.errors import ConfigError
from wildwalk.robot.joint_limits import JOINT_LOWER, JOINT_UPPER, WALK_READY
from wildwalk.robot.symmetry import AXIAL_MIRROR_SIGN, POLAR_MIRROR_SIGN, mirror_joints
from wildwalk.task import reward as reward_fns
from wildwalk.task.actions import SafeActionPipeline
from wildwalk.task.attitude import gravity_in_body, up_z
from wildwalk.task.config import TaskConfig
from wildwalk.task.heading import HeadingEstimator, heading_change_features
from wildwalk.task.history import ProprioHistory, clock_features
from wildwalk.task.mirror import court_mirror, proprio_mirror
from wildwalk.task.velocity import VelocityEstimator

DT = 0.05


def mirrored_frame(f):
    w, x, y, z = f.orientation
    return frame(t=f.time, joint_pos=mirror_joints(f.joint_pos), gyro=AXIAL_MIRROR_SIGN * f.gyro,
                 orientation=(w, -x, y, -z), accel=POLAR_MIRROR_SIGN * f.accel)


def observe(frames, commands):
    """The env's observation and reward pipeline (wildwalk.task.env.step) over a sequence of frames."""
    heading, velocity, history = HeadingEstimator(10, DT), VelocityEstimator(DT), ProprioHistory(5)
    reward = reward_fns.RewardFunction(TaskConfig(w_tilt_rate=0.05), DT)
    paid = []
    for f, command in zip(frames, commands):
        heading.update(f)
        v = velocity.update(f, heading.last_delta)
        entry = {"joint_pos": f.joint_pos, "accel": f.accel, "gyro": f.gyro, "gravity": gravity_in_body(f.orientation),
                 "command": command, "velocity": v}
        if not paid:
            history.reset(**entry)
        history.push(heading_change_features(heading.window_change), **entry)
        paid.append(reward.step(float(v[0]), velocity.support_height, up_z(f.orientation), heading.window_change,
                                False, tilt_rate=reward_fns.roll_pitch_rate(f.gyro)).reward)
    return history.vector(), np.array(paid)


def test_the_mirror_of_a_sensor_sequence_gives_the_mirrored_observation_and_the_same_reward():
    rng = np.random.default_rng(1)
    frames, commands = [], []
    for k in range(30):  # a swaying, stepping, turning robot (joint motion moves the feet: FK velocity)
        q = np.clip(WALK_READY + 0.15 * np.sin(0.7 * k + np.arange(20)), JOINT_LOWER, JOINT_UPPER)
        tilt = quat_axis_angle([1.0, 0.5, 0.3], 0.1 * np.sin(0.4 * k))
        frames.append(frame(t=k * DT, joint_pos=q, gyro=rng.normal(0, 0.5, 3), orientation=tilt))
        commands.append(np.clip(q + rng.normal(0, 0.05, 20), JOINT_LOWER, JOINT_UPPER))
    v, r = observe(frames, commands)
    v_m, r_m = observe([mirrored_frame(f) for f in frames], [mirror_joints(c) for c in commands])
    index, sign = proprio_mirror(5, clock=False)
    assert np.any(np.abs(v[245:260]) > 1e-3)  # the velocity block is non-trivial (the check below means something)
    assert np.allclose(sign * v[index], v_m, atol=1e-5)
    assert np.allclose(r, r_m, atol=1e-6) and np.ptp(r) > 0
    assert np.array_equal(index[index], np.arange(index.size)) and np.all(sign[index] * sign == 1)  # an involution


def test_the_clock_mirrors_to_half_a_period_later():
    index, sign = proprio_mirror(5, clock=True)
    period, half = 0.6, 6  # 0.6 s at 20 Hz: half a period is 6 steps
    for steps in (0, 3, 17):
        c, later = clock_features(steps, DT, period), clock_features(steps + half, DT, period)
        x = np.zeros(index.size, np.float32)
        x[-2:] = c
        assert np.allclose((sign * x[index])[-2:], later, atol=1e-6)


@pytest.mark.parametrize("max_offset", [np.pi, 0.5])
def test_mirrored_actions_command_the_mirrored_targets(max_offset):
    pipeline = SafeActionPipeline(JOINT_LOWER, JOINT_UPPER, WALK_READY, 0.64, max_offset)
    s = pipeline.scaler
    spec = court_mirror("blind", 5, False, s.lower, s.upper, s.center)
    a = np.random.default_rng(2).uniform(-1, 1, (64, 20)).astype(np.float32)
    flip = jnp.ones(64, bool)
    a_m = np.asarray(mirror_actions(jnp.asarray(a), spec, flip))
    assert np.all(np.abs(a_m) <= 1)
    targets, targets_m = s(a), s(a_m)
    inside = np.all((mirror_joints(targets) >= s.lower - 1e-6) & (mirror_joints(targets) <= s.upper + 1e-6), axis=1)
    assert inside.sum() > 0  # (a narrowed band about an asymmetric centre clips a few: they are left out here)
    assert np.allclose(targets_m[inside], mirror_joints(targets)[inside], atol=1e-5)
    assert np.array_equal(np.asarray(mirror_actions(jnp.asarray(a), spec, ~flip)), a)


def test_mirror_transitions_reflect_whole_samples_with_the_asked_share():
    s = SafeActionPipeline(JOINT_LOWER, JOINT_UPPER, WALK_READY, 0.64).scaler
    spec = court_mirror("vision", 5, True, s.lower, s.upper, s.center)
    rng = np.random.default_rng(3)
    n = 2000
    obs = {"proprio": jnp.asarray(rng.normal(size=(n, 264)), jnp.float32),
           "pixels": jnp.asarray(rng.integers(0, 256, (n, 2, 8, 8, 3)), jnp.uint8)}
    nxt = {"proprio": obs["proprio"] + 1.0, "pixels": obs["pixels"][:, ::-1]}
    act = jnp.asarray(rng.uniform(-1, 1, (n, 20)), jnp.float32)
    o, a, o2 = mirror_transitions(obs, act, nxt, spec, jax.random.PRNGKey(0), 0.5)
    index, sign = proprio_mirror(5, True)
    flipped = np.all(np.isclose(np.asarray(o["proprio"]), sign * np.asarray(obs["proprio"])[:, index]), axis=1)
    kept = np.all(np.asarray(o["proprio"]) == np.asarray(obs["proprio"]), axis=1)
    assert np.all(flipped ^ kept) and 0.45 < flipped.mean() < 0.55
    # o, a and o' of one sample together; images flipped along the width
    assert np.array_equal(np.all(np.asarray(o2["proprio"]) == np.asarray(nxt["proprio"]), axis=1), kept)
    assert np.array_equal(np.all(np.asarray(a) == np.asarray(act), axis=1), kept)
    assert np.array_equal(np.asarray(o["pixels"])[flipped], np.asarray(obs["pixels"])[flipped][..., ::-1, :])
    assert np.array_equal(np.asarray(o["pixels"])[kept], np.asarray(obs["pixels"])[kept])


def test_the_pose_agent_mirrors_only_in_a_symmetric_court_and_an_env_without_a_mirror_is_refused():
    import gymnasium

    import wildwalk  # noqa: F401 — registers the court env
    from wildwalk.agents.dmpo.agent import DMPOAgent
    from wildwalk.agents.dmpo.config import DMPOConfig

    open_court = gymnasium.make("wildwalk/OP3Court-v0", agent="pose", context="nominal").unwrapped
    spec = open_court.mirror_spec()
    keys = [k for k, _, _ in spec.vectors]
    assert keys == ["proprio", "pose"] and spec.images == ()
    _, index, sign = spec.vectors[1]
    pose = np.array([0.3, 0.7, 0.25, 0.9, 0.1, 0.2, 0.3], np.float32)  # (x, y, z), (w, x, y, z)
    assert np.allclose(sign * pose[index], [0.3, -0.7, 0.25, 0.9, -0.1, 0.2, -0.3])  # as the physics test reflects
    with pytest.raises(ConfigError, match="pose"):
        gymnasium.make("wildwalk/OP3Court-v0", agent="pose", context="extra-wall").unwrapped.mirror_spec()
    space = gymnasium.spaces.Dict({"proprio": gymnasium.spaces.Box(-1, 1, (3,))})
    with pytest.raises(ConfigError, match="mirror_probability"):
        DMPOAgent(DMPOConfig(mirror_probability=0.5, policy_hidden=(8,), critic_hidden=(8,)), space,
                  gymnasium.spaces.Box(-1, 1, (2,)), seed=0)



def test_the_learner_trains_on_the_reflected_batch():
    """With mirror_probability 1 every sample is reflected: a step on M(B) equals a step on B under an identity
    "mirror" (the same random keys consumed), and a step on B itself differs."""
    import dataclasses

    import gymnasium

    from wildwalk.agents.dmpo.agent import DMPOAgent
    from wildwalk.agents.dmpo.config import DMPOConfig
    from wildwalk.types import Batch

    s = SafeActionPipeline(JOINT_LOWER, JOINT_UPPER, WALK_READY, 0.64).scaler
    spec = court_mirror("blind", 5, False, s.lower, s.upper, s.center)
    same = ("proprio", np.arange(262, dtype=np.int32), np.ones(262, np.float32))
    identity = dataclasses.replace(spec, vectors=(same,),
                                   action_index=np.arange(20, dtype=np.int32), action_sign=np.ones(20, np.float32))
    space = gymnasium.spaces.Dict({"proprio": gymnasium.spaces.Box(-np.inf, np.inf, (262,), np.float32)})
    actions = gymnasium.spaces.Box(-1, 1, (20,), np.float32)
    rng = np.random.default_rng(4)
    b = 16
    batch = Batch({"proprio": rng.normal(size=(b, 262)).astype(np.float32)},
                  rng.uniform(-0.9, 0.9, (b, 20)).astype(np.float32), rng.normal(size=b).astype(np.float32),
                  np.full(b, 0.95, np.float32), {"proprio": rng.normal(size=(b, 262)).astype(np.float32)})
    o, a, o2 = mirror_transitions(batch.observation, jnp.asarray(batch.action), batch.next_observation, spec,
                                  jax.random.PRNGKey(9), 1.0)
    mirrored = Batch({k: np.asarray(v) for k, v in o.items()}, np.asarray(a), batch.reward, batch.discount,
                     {k: np.asarray(v) for k, v in o2.items()})

    def critic_after_step(mirror, data):
        config = DMPOConfig(mirror_probability=1.0, policy_hidden=(32,), critic_hidden=(32,), batch_size=b,
                            num_samples=4, num_atoms=11)
        agent = DMPOAgent(config, space, actions, seed=0, mirror=mirror)
        agent.learner.step(data)
        return jax.tree.leaves(agent.learner.state.params["critic"])

    reflected_twice = critic_after_step(spec, mirrored)  # trains on M(M(B)) = B
    as_is = critic_after_step(identity, batch)  # trains on B
    reflected_once = critic_after_step(spec, batch)  # trains on M(B)
    assert all(np.allclose(x, y, atol=1e-5) for x, y in zip(reflected_twice, as_is))
    assert not all(np.allclose(x, y, atol=1e-5) for x, y in zip(reflected_once, as_is))
