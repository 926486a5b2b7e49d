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


def test_show_of_a_calibrated_run_draws_the_named_contexts_robot(tmp_path):
    """``wildwalk show --run-dir RUN --context robot3`` walks robot3 as the context describes it, not the run's
    calibration on top (the rule of ``wildwalk eval``). (Catches show building its court from the run's sim
    settings unchanged.)"""
    import argparse
    import json
    import shutil

    from wildwalk.commands.show import _walk
    from wildwalk.pretrained import source

    run = tmp_path / "calibrated-run"
    shutil.copytree(source("blind-walk"), run)
    config = json.loads((run / "config.json").read_text())
    config["sim"].update(kp_scale=0.8, frictionloss_scale=1.5)
    (run / "config.json").write_text(json.dumps(config))
    args = argparse.Namespace(run_dir=run, pretrained=None, context="robot3", location="lab", seed=0, seconds=0.1)
    _, env, _ = _walk(args)
    kp, friction = env.unwrapped.robot.model.actuator_gainprm[:, 0].copy(), env.unwrapped.robot.model.dof_frictionloss.copy()
    env.close()
    want_kp, want_friction, _ = _reference(context="robot3")
    np.testing.assert_allclose(kp, want_kp)
    np.testing.assert_allclose(friction, want_friction)
