"""The safety layer's bounds at their edges (no ROS): the largest step the task's filter can make passes, a bigger
one in either direction is clamped to it; every faulty orientation holds; the counters count what was sent.

Each test names the mutations of ``wildwalk/robot/safety.py`` it fails on (``make mutation``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from wildwalk.errors import ConfigError
from wildwalk.robot.base import JOINT_NAMES
from wildwalk.robot.joint_limits import JOINT_LOWER, JOINT_UPPER, WALK_READY
from wildwalk.robot.safety import SafetyConfig, SafetyLayer
from wildwalk.task.actions import SafeActionPipeline
from wildwalk.task.config import TaskConfig

UPRIGHT = np.array([1.0, 0.0, 0.0, 0.0])
KNEE = list(JOINT_NAMES).index("l_knee")


def _tilted(deg: float, norm: float = 1.0) -> np.ndarray:
    a = math.radians(deg)
    return norm * np.array([math.cos(a / 2), 0.0, math.sin(a / 2), 0.0])  # pitched about y


def test_the_largest_step_of_the_tasks_filter_passes_unclamped():
    """The filter's largest step is a whole range in one tick's share, (1 − α)(upper − lower): filter state at
    one range end, action to the other. It must pass as is (the layer never changes what the task could send).
    Mutations killed: the rate margin divided instead of multiplied, or the bound's ``1 − α`` changed."""
    alpha = TaskConfig().action_filter
    for start, action in ((JOINT_LOWER, 1.0), (JOINT_UPPER, -1.0)):
        pipeline = SafeActionPipeline(JOINT_LOWER, JOINT_UPPER, WALK_READY, alpha)
        pipeline.reset(start)
        layer = SafetyLayer(initial_pose=start)
        command = pipeline(np.full(20, action))
        np.testing.assert_allclose(np.abs(command - start), (1 - alpha) * (JOINT_UPPER - JOINT_LOWER), rtol=1e-9)
        sent = layer.filter(command, UPRIGHT)
        assert sent.held is None and not sent.clipped
        np.testing.assert_array_equal(sent.targets, command)


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_a_step_bigger_than_the_filter_can_make_is_clamped_to_it_in_either_direction(direction):
    """A command that bypassed the filter, jumping 1.5 × the filter's largest step up or down from where the joints
    were commanded, moves them by that largest step (times the 0.1 % rounding margin) and no more. Mutations
    killed: either side of the rate clip's window moved (``−`` ↔ ``+``), the rate margin raised (1.001 → 2.001:
    twice the filter's pace would pass), the rate clip dropped."""
    alpha = TaskConfig().action_filter
    largest = (1 - alpha) * (JOINT_UPPER - JOINT_LOWER)
    mid = (JOINT_LOWER + JOINT_UPPER) / 2
    start = mid - direction * 0.5 * largest
    layer = SafetyLayer(initial_pose=start)
    request = mid + direction * largest  # 1.5 × the largest step away, inside every joint's range
    assert np.all((request > JOINT_LOWER) & (request < JOINT_UPPER))
    sent = layer.filter(request, UPRIGHT)
    assert sent.clipped and sent.held is None
    moved = sent.targets - start
    np.testing.assert_allclose(moved, direction * largest * 1.001, rtol=1e-9)
    sent = layer.filter(request, UPRIGHT)  # the rest of the way at the next tick
    np.testing.assert_allclose(sent.targets, request, rtol=0, atol=1e-12)
    assert not sent.clipped
    moved = np.abs(moved)
    assert np.all(moved <= largest * 1.0011)


def test_a_small_clamp_is_reported_as_clipped_and_counted():
    """The knee asked 0.2 rad past its upper limit from a pose at that limit: sent at the limit, reported clipped.
    Mutations killed: the ``clipped`` tolerance raised to ~1 rad, ``rtol`` 0 → 1; the counters' start values
    (0 → 1) and increments; the hold result's ``clipped`` False → True."""
    at_limit = WALK_READY.copy()
    at_limit[KNEE] = JOINT_UPPER[KNEE]
    layer = SafetyLayer(initial_pose=at_limit)
    past = at_limit.copy()
    past[KNEE] += 0.2
    sent = layer.filter(past, UPRIGHT)
    assert sent.clipped and sent.targets[KNEE] == JOINT_UPPER[KNEE]
    small = at_limit.copy()
    small[0] += 1e-3  # a small, legal move of the head is not a clip
    assert not layer.filter(small, UPRIGHT).clipped
    held = layer.filter(None, UPRIGHT)
    assert held.held == "no_command" and not held.clipped
    layer.filter(None, UPRIGHT)
    assert layer.counts == {"estop": 0, "stale_sensors": 0, "no_command": 2, "inclination": 0,
                            "bad_orientation": 0, "non_finite": 0, "clipped": 1, "sent": 2}
    np.testing.assert_array_equal(layer.last_safe, small)


@pytest.mark.parametrize("orientation", [
    None,                                    # no IMU message
    np.zeros(4),                             # a zeroed message
    np.array([np.nan, 0.0, 0.0, 0.0]),       # a garbled one
    np.array([1.0, 0.0, 0.0]),               # the wrong size
    np.array([1.3, 0.0, 0.0, 0.0]),          # 30 % off a unit quaternion
    np.array([0.7, 0.0, 0.0, 0.0]),
])
def test_every_faulty_orientation_holds_the_last_safe_pose(orientation):
    """The inclination stop cannot tell whether a robot with a faulty IMU is falling, so the layer fails closed.
    Mutations killed: the reason's name misspelt (its counter then raises), each ``or`` of the fault test turned
    into ``and``, the unit-norm test's 1.0 moved, the tolerance raised past 1 (a zeroed quaternion would pass)."""
    layer = SafetyLayer(initial_pose=WALK_READY)
    target = WALK_READY.copy()
    target[0] += 0.1
    sent = layer.filter(target, orientation)
    assert sent.held == "bad_orientation" and not sent.clipped
    np.testing.assert_array_equal(sent.targets, WALK_READY)
    assert layer.counts["bad_orientation"] == 1 and layer.counts["sent"] == 0


def test_a_slightly_unnormalised_quaternion_is_judged_by_its_direction():
    """An IMU estimate 8 % off unit length is still an estimate: its inclination is that of the normalised
    quaternion — 65° passes (a stumble the policy may catch), 75° holds. (The layer's own normalisation is
    redundant: ``attitude.rotation_matrix`` normalises too, so ``q * |q|`` for ``q / |q|`` survives, equivalent;
    this pins the behaviour either way.)"""
    layer = SafetyLayer(initial_pose=WALK_READY)
    assert layer.filter(WALK_READY, _tilted(65, norm=1.08)).held is None
    assert layer.filter(WALK_READY, _tilted(65, norm=0.93)).held is None
    assert layer.filter(WALK_READY, _tilted(75, norm=1.08)).held == "inclination"
    assert layer.filter(WALK_READY, _tilted(75, norm=0.93)).held == "inclination"


def test_an_outside_hold_wins_over_a_missing_command_and_every_hold_is_counted():
    """An emergency stop with no command pending is reported as the stop. Mutations killed: ``and`` → ``or`` in
    the no-command test (the stop would be reported as no_command, or every command held); ``+= 1`` → ``= 1``."""
    layer = SafetyLayer(initial_pose=WALK_READY)
    assert layer.filter(None, UPRIGHT, hold="estop").held == "estop"
    assert layer.filter(WALK_READY, UPRIGHT, hold="estop").held == "estop"
    assert layer.filter(None, None, hold="stale_sensors").held == "stale_sensors"
    assert layer.counts["estop"] == 2 and layer.counts["stale_sensors"] == 1 and layer.counts["no_command"] == 0
    assert layer.filter(WALK_READY, UPRIGHT).held is None


def test_a_command_of_the_wrong_size_is_refused_not_sent():
    """Mutation killed: the shape check inverted or dropped."""
    layer = SafetyLayer(initial_pose=WALK_READY)
    with pytest.raises(ValueError, match="shape"):
        layer.filter(np.zeros(19), UPRIGHT)
    layer.filter(np.array(WALK_READY), UPRIGHT)


def test_hold_pose_makes_a_faulty_measurement_finite_and_in_range():
    """After a get-up whose encoders report NaN or ±inf on a joint, the hold pose is still finite and in range.
    Mutation killed: the NaN/inf replacement dropped."""
    layer = SafetyLayer(initial_pose=WALK_READY)
    measured = np.array(WALK_READY)
    measured[[0, 5, 11]] = [np.nan, np.inf, -np.inf]
    layer.hold_pose(measured)
    pose = layer.filter(None, UPRIGHT).targets
    assert np.all(np.isfinite(pose)) and np.all(pose >= JOINT_LOWER) and np.all(pose <= JOINT_UPPER)
    np.testing.assert_array_equal(np.delete(pose, [0, 5, 11]), np.delete(np.array(WALK_READY), [0, 5, 11]))


def test_the_configs_edges_are_accepted_and_what_lies_beyond_refused():
    """α = 0 (no filter), a margin of exactly 1 and a stop at exactly π (never stop) are valid; α < 0, a margin
    under 1, a stop ≤ 0 or past π, and non-numbers are not, each refused under its own field name. Mutations
    killed: every bound of the checks moved by ``<`` ↔ ``<=``, their ``and`` / ``not`` dropped, a field name
    misspelt in its ``ConfigError``."""
    SafetyConfig(action_filter=0.0)
    SafetyConfig(rate_margin=1.0)
    SafetyConfig(max_inclination=math.pi)
    SafetyConfig(action_filter=0.999, rate_margin=3, max_inclination=1)
    for bad in ({"action_filter": -0.01}, {"action_filter": 1.0}, {"action_filter": "0.5"},
                {"rate_margin": 0.999}, {"rate_margin": None}, {"max_inclination": 0.0},
                {"max_inclination": -1.0}, {"max_inclination": math.pi + 0.01}, {"max_inclination": "1"}):
        (name,) = bad
        with pytest.raises(ConfigError, match=name) as refused:
            SafetyConfig(**bad)
        assert refused.value.field == name  # the field a config loader reports it under (config.py prefixes it)
    layer = SafetyLayer(SafetyConfig(max_inclination=math.pi), initial_pose=WALK_READY)
    assert layer.filter(WALK_READY, _tilted(179)).held is None  # a stop at π never stops


def test_the_config_and_each_command_are_immutable():
    """The layer takes its rate bound from its config once, at construction: a config changed afterwards would
    leave the layer enforcing a bound its config no longer states, so a config cannot be changed (a new one is
    made with ``dataclasses.replace``); nor can a command the layer returned, which the control loop keeps
    (``last_command``) and counts holds from.
    Mutations killed: ``frozen=True`` → ``False`` on either dataclass."""
    import dataclasses

    config = SafetyConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.action_filter = 0.0
    assert dataclasses.replace(config, action_filter=0.3).max_step[0] > config.max_step[0]
    sent = SafetyLayer(config, initial_pose=WALK_READY).filter(WALK_READY, UPRIGHT)
    with pytest.raises(dataclasses.FrozenInstanceError):
        sent.held = "estop"
