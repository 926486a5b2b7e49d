"""Termination at the inclination threshold and the step limit; experiment time; config validation."""

from __future__ import annotations

import math

import pytest

from wildwalk.errors import ConfigError
from wildwalk.task import termination
from wildwalk.task.attitude import up_z
from wildwalk.task.clock import ExperimentClock
from wildwalk.task.config import TaskConfig

CFG = TaskConfig()


@pytest.mark.parametrize("axis", [(1, 0, 0), (0, 1, 0), (0, -1, 0), (1, 1, 0)])
def test_inclination_threshold(quat, axis):
    assert math.degrees(CFG.max_inclination) == pytest.approx(60.0)
    assert not termination.terminated(up_z(quat(axis, math.radians(55))), CFG)
    assert termination.terminated(up_z(quat(axis, math.radians(65))), CFG)
    assert termination.terminated(up_z(quat(axis, math.radians(180))), CFG)
    assert termination.terminated(float("nan"), CFG)


def test_step_limit():
    cfg = TaskConfig(max_episode_steps=10)
    assert not termination.truncated(9, cfg)
    assert termination.truncated(10, cfg)


def test_experiment_clock_counts_robot_time_pauses_and_batteries():
    cfg = TaskConfig(inter_episode_pause_s=2.0, battery_change_every_s=100.0, battery_change_s=30.0)
    clock = ExperimentClock(cfg)
    clock.observe(5.0)  # first frame: the reference
    clock.observe(55.0)
    assert clock.elapsed == pytest.approx(50.0)
    clock.pause()
    assert clock.elapsed == pytest.approx(52.0)
    clock.observe(10.0)  # the robot's clock restarted: re-synchronise, never subtract
    clock.observe(70.0)  # +60 s: passes 100 s of on-time → one battery change
    assert clock.battery_changes == 1
    assert clock.elapsed == pytest.approx(52.0 + 60.0 + 30.0)
    assert TaskConfig().battery_change_s == 0.0  # off by default


@pytest.mark.parametrize(
    "field,value",
    [("reset_mode", "magic"), ("action_filter", 1.0), ("max_inclination", 2.0), ("history_length", 0),
     ("w_upright", -1.0), ("standup_attempts", 1.5)],
)
def test_bad_config_names_the_field(field, value):
    with pytest.raises(ConfigError, match=field):
        TaskConfig(**{field: value})


def test_a_tilt_exactly_at_the_threshold_is_not_yet_a_fall():
    """"Fallen" is a tilt that *exceeds* the limit (60°, ROBOTIS's own rule): at exactly the limit the robot is
    still up. Mutation killed: ``<`` turned into ``<=`` in the comparison."""
    limit = math.radians(60)
    assert not termination.fallen(math.cos(limit), limit)
    assert termination.fallen(math.cos(limit) - 1e-12, limit)
