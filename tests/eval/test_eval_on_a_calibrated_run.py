"""``wildwalk eval --context NAME`` on a run trained in a calibrated simulator: the context names the robot.

A run's calibration (``wildwalk calibrate``'s ``kp_scale`` ... ``joint_offsets`` in its sim settings) describes the
simulator it trains in; ``--context robot3`` means "on robot3", whose wear the context already carries. Applying
both wore robot3 twice (kp x0.9 x the calibration's, the encoder offsets added twice). Without ``--context`` the
evaluation runs in the run's own training simulator, calibration included, as the learner's evaluator does."""

from __future__ import annotations

import numpy as np
import pytest

from wildwalk.config import RunConfig
from wildwalk.eval.evaluate import make_eval_env
from wildwalk.robot.sim_op3 import SimConfig, SimOP3

OFFSETS = tuple(0.01 * (i % 3 - 1) for i in range(20))


def _robot_of(config: RunConfig, context: str | None):
    env, _ = make_eval_env(config, context, seed=0)
    robot = env.unwrapped.robot
    out = (robot.model.actuator_gainprm[:, 0].copy(), robot.model.dof_frictionloss.copy(), robot._offsets.copy())
    env.close()
    return out


def _reference(**sim):
    robot = SimOP3(SimConfig(camera=False, **sim), seed=0)
    out = (robot.model.actuator_gainprm[:, 0].copy(), robot.model.dof_frictionloss.copy(), robot._offsets.copy())
    robot.close()
    return out


def test_a_named_context_is_that_robot_and_the_default_is_the_runs_calibrated_simulator():
    calibrated = (RunConfig().replace("train", agent="blind")
                  .replace("sim", kp_scale=0.8, frictionloss_scale=1.5, joint_offsets=OFFSETS))
    for got, want in zip(_robot_of(calibrated, "robot3"), _reference(context="robot3")):
        np.testing.assert_allclose(got, want)  # robot3 as the context describes it, not calibration x robot3
    for got, want in zip(_robot_of(calibrated, "nominal"), _reference()):
        np.testing.assert_allclose(got, want)  # the nominal robot, not the calibrated simulator
    kp, friction, offsets = _robot_of(calibrated, None)  # the run's training simulator (context nominal)
    nominal_kp, nominal_friction, _ = _reference()
    np.testing.assert_allclose(kp, 0.8 * nominal_kp)
    np.testing.assert_allclose(friction[6:], 1.5 * nominal_friction[6:])
    np.testing.assert_allclose(offsets, OFFSETS)
    assert calibrated.sim.uncalibrated() == SimConfig()  # every calibration field back at its default
    assert calibrated.sim.uncalibrated().latency_s == pytest.approx(calibrated.sim.latency_s)
