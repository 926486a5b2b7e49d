"""``wildwalk calibrate`` recovers a simulated robot's perturbations by replaying its logged commands."""

import json

import numpy as np
import pytest

from wildwalk import cli
from wildwalk.config import RunConfig
from wildwalk.health.calibrate import calibrate
from wildwalk.health.run import run_episodes
from wildwalk.robot.sim_op3 import SimOP3

pytestmark = pytest.mark.slow  # collects the fleet and replays it: a few minutes on the 2-core machine


@pytest.fixture(scope="module")
def by_robot(fleet_run):
    out: dict[str, list] = {}
    for info, signals in run_episodes(fleet_run):
        out.setdefault(info["robot"], []).append(signals)
    return out


def test_robot3s_wear_is_recovered_and_the_residual_cut(fleet_run, tmp_path, capsys):
    out = tmp_path / "sim.json"
    assert cli.main(["calibrate", "--run-dir", str(fleet_run), "--robot", "robot3", "--out", str(out),
                     "--episodes", "4", "--segments", "80", "--max-iters", "25"]) == 0
    record = json.loads((fleet_run / "calibration-robot3.json").read_text())
    values = record["values"]
    # robot3: kp x0.9, damping x1.15, friction loss x1.8, latency 20 ms
    assert values["kp_scale"] == pytest.approx(0.9, abs=0.05)
    assert values["damping_scale"] == pytest.approx(1.15, abs=0.08)
    assert values["frictionloss_scale"] == pytest.approx(1.8, abs=0.3)
    assert values["latency_s"] == pytest.approx(0.020, abs=0.004)
    before, after = record["residual_before"], record["residual_after"]
    assert before["joints"] / after["joints"] > 2.0 and after["gyro"] < before["gyro"]
    assert "x" in capsys.readouterr().out
    # the written config is one wildwalk train --config accepts, and it makes the calibrated simulator
    config = RunConfig.load(out)
    assert config.sim.kp_scale == pytest.approx(values["kp_scale"]) and len(config.sim.joint_offsets) == 20
    robot = SimOP3(config.sim.__class__(**{**config.sim.__dict__, "camera": False}), seed=0)
    try:
        assert robot.model.actuator_gainprm[0, 0] == pytest.approx(21.1 * values["kp_scale"])
        assert robot.config.latency_s == pytest.approx(values["latency_s"])
    finally:
        robot.close()
    assert (fleet_run / "plots" / "calibrate-robot3.png").stat().st_size > 10_000


def test_a_nominal_robot_stays_nominal_and_the_slow_links_latency_is_found(by_robot):
    fit = ("kp_scale", "damping_scale", "latency_s")
    nominal = calibrate(by_robot["nominal-a"][:2], fit, offsets=False, max_iters=20, max_segments=40)
    slow = calibrate(by_robot["slow-link"][:2], fit, offsets=False, max_iters=20, max_segments=40)
    assert nominal.values["kp_scale"] == pytest.approx(1.0, abs=0.03)
    assert nominal.values["damping_scale"] == pytest.approx(1.0, abs=0.05)
    assert nominal.values["latency_s"] == pytest.approx(0.020, abs=0.003)
    assert slow.values["latency_s"] == pytest.approx(0.035, abs=0.004)
    assert slow.before["upper_joints"] / slow.after["upper_joints"] > 2.0
    assert np.isfinite(list(slow.intervals.values())).all()
