"""The stepping term (TaskConfig.w_step): the feet paid for taking turns with the gait clock, from the encoders.

What must hold for it to teach stepping and nothing else: the lifted foot is measured by forward kinematics of
the measured joints (a real lift reads as one, standing reads as none); the clock's foot lifted pays, the other
foot lifted costs as much, standing earns nothing; the env pays it from the same phase the policy observes; a
mirrored transition keeps its reward (the learner reuses it); and the term needs the clock.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.task.conftest import frame, quat_axis_angle
from tests.task.test_task_mirror import mirrored_frame
from wildwalk.errors import ConfigError
from wildwalk.robot.base import JOINT_NAMES
from wildwalk.robot.joint_limits import JOINT_LOWER, JOINT_UPPER, WALK_READY
from wildwalk.task import reward as R
from wildwalk.task.config import TaskConfig
from wildwalk.task.heading import HeadingEstimator
from wildwalk.task.history import clock_features
from wildwalk.task.velocity import VelocityEstimator

DT = 0.05
STEP = TaskConfig(clock_period_s=0.6, w_step=0.1)


def lifted(side: str, bend: float) -> np.ndarray:
    """Walk-ready with one leg folded by ``bend`` rad at hip and knee (ankle compensating): that foot rises."""
    q = WALK_READY.copy()
    for joint, factor in (("hip_pitch", 1.0), ("knee", -2.0), ("ank_pitch", 1.0)):
        i = JOINT_NAMES.index(f"{side}_{joint}")
        sign = np.sign(WALK_READY[i]) or 1.0
        q[i] = WALK_READY[i] + sign * abs(factor) * bend
    return np.clip(q, JOINT_LOWER, JOINT_UPPER)


def height_difference(joint_pos) -> float:
    estimator = VelocityEstimator(DT)
    estimator.reset(frame(joint_pos=joint_pos))
    return estimator.foot_height_difference


def test_the_lifted_foot_is_read_off_the_measured_joints():
    assert height_difference(WALK_READY) == pytest.approx(0.0, abs=2e-3)  # both feet down
    right, left = height_difference(lifted("r", 0.3)), height_difference(lifted("l", 0.3))
    assert right > 0.02 and left < -0.02  # a folded leg lifts its foot by centimetres
    assert right == pytest.approx(-left, rel=0.05)  # the OP3 is symmetric
    assert height_difference(lifted("r", 0.5)) > right  # more fold, more lift


def test_the_clocks_foot_lifted_pays_the_other_costs_and_standing_earns_nothing():
    c = STEP.step_clearance
    assert R.step_term(0.0, 1.0, c) == 0.0
    assert R.step_term(c / 2, 1.0, c) == pytest.approx(0.5)  # right foot in the first half-period: paid
    assert R.step_term(-c / 2, 1.0, c) == pytest.approx(-0.5)  # the wrong foot: charged as much
    assert R.step_term(c / 2, -1.0, c) == pytest.approx(-0.5)
    assert R.step_term(5 * c, 0.5, c) == 1.0 and R.step_term(-5 * c, 0.5, c) == -1.0  # clipped to ±1
    assert R.step_term(float("nan"), 1.0, c) == 0.0
    standing = R.RewardFunction(STEP, DT).step(0.0, 0.245, 1.0, 0.0, False, clock_sin=1.0)
    stepping = R.RewardFunction(STEP, DT).step(0.0, 0.245, 1.0, 0.0, False, foot_height_difference=c, clock_sin=1.0)
    assert stepping.terms.step == 1.0 and stepping.reward - standing.reward == pytest.approx(STEP.w_step)
    paper = R.RewardFunction(TaskConfig(), DT).step(0.0, 0.245, 1.0, 0.0, False, foot_height_difference=c,
                                                   clock_sin=1.0)
    assert paper.reward == pytest.approx(standing.reward)  # w_step 0 (the default) pays nothing for it


def test_the_stepping_term_needs_the_clock():
    with pytest.raises(ConfigError, match="w_step"):
        TaskConfig(w_step=0.1)
    with pytest.raises(ConfigError, match="step_clearance"):
        TaskConfig(clock_period_s=0.6, w_step=0.1, step_clearance=0.0)


def test_a_mirrored_stepping_sequence_keeps_its_stepping_reward():
    """The mirror swaps the feet and shifts the clock by half a period: the learner's reflected transition must
    be paid what the original was."""
    rng = np.random.default_rng(2)
    half = round(STEP.clock_period_s / 2 / DT)
    frames = []
    for k in range(24):
        side = "r" if math.sin(2 * math.pi * k * DT / STEP.clock_period_s) > 0 else "l"
        q = lifted(side, 0.25) + rng.normal(0, 0.02, 20)
        frames.append(frame(t=k * DT, joint_pos=np.clip(q, JOINT_LOWER, JOINT_UPPER),
                            orientation=quat_axis_angle([1.0, 0.4, 0.0], 0.05 * math.sin(0.5 * k))))

    def terms(frames, offset):
        heading, velocity, out = HeadingEstimator(10, DT), VelocityEstimator(DT), []
        for k, f in enumerate(frames):
            heading.update(f)
            velocity.update(f, heading.last_delta)
            sin = float(clock_features(k + offset, DT, STEP.clock_period_s)[0])
            out.append(R.step_term(velocity.foot_height_difference, sin, STEP.step_clearance))
        return np.array(out)

    original, mirrored = terms(frames, 0), terms([mirrored_frame(f) for f in frames], half)
    assert np.mean(original) > 0.5  # the sequence steps in time with the clock ...
    np.testing.assert_allclose(mirrored, original, atol=1e-6)  # ... and so does its mirror image


def test_the_env_pays_the_feet_it_measured_at_the_phase_the_policy_saw():
    """On the simulated OP3 under random actions: the stored stepping inputs are forward kinematics of the
    observed joints and the observed clock's sin (recomputed from the observation alone), and relabelling them
    gives the env's own rewards bit for bit; a file from before they were stored cannot pay the term."""
    from tests.training.test_prior_relabel import blind, collect
    from wildwalk.task.relabel import EXTRA_KEY, inputs_from_proprio, relabel

    config = blind(clock_period_s=0.6, w_step=0.1)
    episodes, _, _ = collect(config)
    for episode in episodes:
        inputs = episode.extras[EXTRA_KEY]
        np.testing.assert_array_equal(relabel(inputs, config.task), episode.rewards)
        recomputed = inputs_from_proprio(episode.observations["proprio"], episode.discounts, 5, clock=True)
        np.testing.assert_allclose(recomputed[:, 7:], inputs[:, 7:], atol=1e-5)
        np.testing.assert_array_equal(inputs[:, 8], episode.observations["proprio"][1:, -2])
        with pytest.raises(ValueError, match="w_step 0.1"):
            relabel(inputs[:, :7], config.task)
        np.testing.assert_array_equal(relabel(inputs[:, :7], blind(clock_period_s=0.6).task),
                                      relabel(inputs, blind(clock_period_s=0.6).task))
    steps = np.concatenate([e.extras[EXTRA_KEY] for e in episodes])
    paid = [R.step_term(dz, c, STEP.step_clearance) for dz, c in steps[:, 7:]]
    assert np.max(np.abs(steps[:, 7])) > 0.01 and np.max(np.abs(paid)) > 0.3  # the feet did move: a real test
