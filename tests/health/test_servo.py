"""The servo fits recover known servos: a second-order position servo with command delay and dead band, simulated
finely (0.5 ms) between 20 Hz ticks, its encoder quantised as the XM430's — the model wildwalk.health.servo
assumes, so the estimates must come back close to the truth."""

import numpy as np
import pytest

from wildwalk.health.servo import ServoStats, input_coefficients, servo_parameters
from wildwalk.health.signals import JointSignals
from wildwalk.robot.joint_limits import WALK_READY
from wildwalk.robot.sim_op3 import ENCODER_RESOLUTION

DT, FINE = 0.05, 0.0005


def simulate(omega, zeta, delay, gap, steps=1500, seed=0, load=0.0):
    """(measured (T+1, 20), command (T+1, 20)) of 20 servos; per-joint parameters as (20,) arrays."""
    rng = np.random.default_rng(seed)
    n = len(omega)
    command = np.empty((steps + 1, n))
    command[0] = WALK_READY
    u = WALK_READY.copy()
    for k in range(1, steps + 1):  # the task's filtered noise about walk-ready
        u = 0.64 * u + 0.36 * (WALK_READY + rng.normal(0, 0.08, n))
        command[k] = u
    q, v = WALK_READY.copy(), np.zeros(n)
    measured = np.empty_like(command)
    measured[0] = q
    sub = round(DT / FINE)
    for k in range(1, steps + 1):
        for i in range(sub):
            target = np.where(i * FINE < delay, command[k - 1], command[k])
            e = target - q
            push = np.sign(e) * np.maximum(np.abs(e) - gap, 0.0)
            acc = omega**2 * push - 2 * zeta * omega * v + load
            v = v + FINE * acc  # semi-implicit Euler
            q = q + FINE * v
        measured[k] = np.round(q / ENCODER_RESOLUTION) * ENCODER_RESOLUTION
    return measured, command


def _signals(measured, command):
    z = np.zeros((len(measured), 3))
    return JointSignals(measured=measured, command=command, accel=z, gyro=z, gravity=z)


@pytest.fixture(scope="module")
def truth():
    rng = np.random.default_rng(3)
    omega = rng.uniform(12, 30, 20)
    zeta = rng.uniform(0.4, 0.8, 20)
    delay = rng.uniform(0.0, 0.045, 20)
    gap = np.zeros(20)
    gap[[4, 11]] = [0.02, 0.05]
    return omega, zeta, delay, gap


def test_stiffness_damping_and_delay_come_back(truth):
    omega, zeta, delay, gap = truth
    stats = ServoStats()
    stats.add(_signals(*simulate(omega, zeta, delay, gap)))
    est = stats.estimates()
    tight = gap == 0
    np.testing.assert_allclose(est["stiffness"][tight], omega[tight], rtol=0.05)
    np.testing.assert_allclose(est["damping_ratio"][tight], zeta[tight], rtol=0.08)
    np.testing.assert_allclose(est["delay_ms"][tight], delay[tight] * 1000, atol=2.5)
    assert np.all(est["dead_band"][tight] < 0.004)
    np.testing.assert_allclose(est["dead_band"][~tight], gap[~tight], atol=0.005)


def test_tracking_error_is_what_it_says(truth):
    omega, zeta, delay, gap = truth
    measured, command = simulate(omega, zeta, delay, gap, steps=400, seed=1)
    stats = ServoStats()
    stats.add(_signals(measured, command))
    est = stats.estimates()
    k = np.arange(5, 401)  # the lag sums use ticks 5 … T
    np.testing.assert_allclose(est["tracking_rms"], np.sqrt(np.mean((command[k] - measured[k]) ** 2, axis=0)))
    assert np.all(est["tracking_rms_comp"] <= est["tracking_rms"] + 1e-12)
    assert np.median(est["tracking_rms_comp"] / est["tracking_rms"]) < 0.6  # a lagging servo: alignment helps
    assert np.all(est["tracking_lag_ms"] > 0)


def test_statistics_add_up_and_merge(truth):
    omega, zeta, delay, gap = truth
    a = _signals(*simulate(omega, zeta, delay, gap, steps=300, seed=4))
    b = _signals(*simulate(omega, zeta, delay, gap, steps=300, seed=5))
    one, sa, sb = ServoStats(), ServoStats(), ServoStats()
    one.add(a)
    one.add(b)
    sa.add(a)
    sb.add(b)
    merged = sa.merge(sb)
    for name in ("stiffness", "delay_ms", "dead_band", "tracking_rms"):
        np.testing.assert_allclose(merged.estimates()[name], one.estimates()[name])
    assert merged.steps == one.steps == 2 * 298  # transitions k = 3 … 300 of each


def test_too_little_data_or_a_still_joint_gives_no_estimate(truth):
    omega, zeta, delay, gap = truth
    measured, command = simulate(omega, zeta, delay, gap, steps=400)
    command[:, 0] = measured[:, 0] = WALK_READY[0]  # the head never moved
    stats = ServoStats()
    stats.add(_signals(measured, command))
    est = stats.estimates()
    assert np.isnan(est["stiffness"][0]) and np.isfinite(est["stiffness"][1:]).all()
    short = ServoStats()
    short.add(_signals(measured[:50], command[:50]))
    assert np.isnan(short.estimates()["stiffness"]).all()


def test_servo_parameters_invert_the_sampled_model():
    for omega, zeta, delay in [(21.0, 0.6, 0.02), (10.0, 0.9, 0.035), (30.0, 0.3, 0.005), (15.0, 1.4, 0.01)]:
        b = input_coefficients(omega, zeta, np.array([delay]))[0]
        a = np.array([[0.0, 1.0], [-omega**2, -2 * zeta * omega]])
        from scipy.linalg import expm

        phi = expm(a * DT)
        a1, a2 = np.trace(phi), -np.linalg.det(phi)
        assert a1 + a2 + b.sum() == pytest.approx(1.0, abs=1e-9)  # a servo holds its target
        w, z, d = servo_parameters(a1, a2, tuple(b))
        assert (w, z) == pytest.approx((omega, zeta), rel=1e-6)
        assert d == pytest.approx(delay, abs=2e-4)
