"""The velocity term pays net forward motion, not sway: the estimate is averaged over 0.5 s before it is clipped."""

from __future__ import annotations

import numpy as np
import pytest

from wildwalk.task import reward as R
from wildwalk.task.config import TaskConfig

CFG = TaskConfig()
STEPS = round(CFG.velocity_window_s / 0.05)


def paid(estimates, steps=STEPS):
    """Mean velocity term the reward function pays for these per-step estimates, standing upright on its feet."""
    reward = R.RewardFunction(CFG.replace(velocity_window_s=steps * 0.05), 0.05)
    return float(np.mean([reward.step(v, 0.245, 1.0, 0.0, False).terms.velocity for v in estimates]))


def test_rocking_on_the_spot_earns_almost_nothing_while_walking_earns_its_speed():
    rng = np.random.default_rng(0)
    # A robot rocking in place: per-step no-slip estimates with zero mean and ~0.2 m/s spread (as measured on a
    # DMPO agent that stood still) — per-step clipping would pay it about 0.4 sigma = 0.08 m/s.
    sway = 0.2 * np.sin(np.arange(1000) * 2 * np.pi / 8) + 0.05 * rng.standard_normal(1000)
    assert paid(sway, steps=1) > 0.06  # the old, per-step clipping: sway paid like a slow walk
    assert paid(sway) < 0.02  # a sixth of it (sway at 2.5 Hz does not fit the window exactly)
    walk = 0.1 + sway  # the same sway on top of a 0.1 m/s walk
    assert paid(walk) == pytest.approx(0.1, abs=0.01)
    assert paid(-0.1 + sway) < 0.001  # backward is not paid (the first steps of the window aside)


def test_window_starts_empty_each_episode_and_ignores_non_finite_estimates():
    window = R.ForwardSpeedWindow(4)
    assert window.update(0.4) == pytest.approx(0.4)  # fewer steps at the start: their mean
    assert window.update(float("nan")) == pytest.approx(0.2)  # unknown counts as 0
    window.reset()
    assert window.update(-0.1) == pytest.approx(-0.1)
    with pytest.raises(ValueError, match="steps must be >= 1, got 0"):
        R.ForwardSpeedWindow(0)
