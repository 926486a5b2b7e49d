"""Action scaling, the exponential filter's arithmetic, and the safe ranges never being exceeded."""

from __future__ import annotations

import numpy as np
import pytest

from wildwalk.robot.base import JOINT_NAMES
from wildwalk.robot.joint_limits import JOINT_LOWER, JOINT_UPPER, WALK_READY
from wildwalk.task.actions import ActionScaler, ExponentialFilter, SafeActionPipeline
from wildwalk.task.config import TaskConfig


def test_scaler_maps_zero_to_walk_ready_and_ends_to_limits():
    s = ActionScaler(JOINT_LOWER, JOINT_UPPER, WALK_READY)
    assert np.allclose(s(np.zeros(20)), WALK_READY)
    assert np.allclose(s(np.ones(20)), JOINT_UPPER)
    assert np.allclose(s(-np.ones(20)), JOINT_LOWER)
    a = np.random.default_rng(0).uniform(-1, 1, 20)
    assert np.allclose(s.inverse(s(a)), a)


def test_filter_arithmetic():
    f = ExponentialFilter(0.64, 2)
    f.reset(np.array([0.0, 1.0]))
    assert np.allclose(f(np.array([1.0, 1.0])), [0.36, 1.0])
    assert np.allclose(f(np.array([1.0, 1.0])), [0.36 + 0.64 * 0.36, 1.0])
    # A step input reaches 1 − α^n after n steps.
    f.reset(np.zeros(1))
    for _ in range(5):
        out = f(np.ones(1))
    assert out[0] == pytest.approx(1 - 0.64**5)


def test_default_filter_matches_the_40hz_time_constant():
    """0.8 at 40 Hz and our coefficient at 20 Hz must have the same time constant (same smoothing in seconds)."""
    alpha = TaskConfig().action_filter
    tau_40 = -0.025 / np.log(0.8)
    tau_20 = -0.05 / np.log(alpha)
    assert tau_20 == pytest.approx(tau_40, rel=0.01)


def test_commands_never_leave_the_safe_ranges():
    rng = np.random.default_rng(1)
    pipe = SafeActionPipeline(JOINT_LOWER, JOINT_UPPER, WALK_READY, 0.64)
    # Start the filter far outside the ranges, as after a get-up motion (arms at ±2 rad, knees folded).
    pipe.reset(np.where(rng.random(20) < 0.5, JOINT_LOWER - 1.5, JOINT_UPPER + 1.5))
    for _ in range(500):
        a = rng.choice([-5.0, -1.0, 1.0, 5.0], size=20) * rng.random(20) * 2
        u = pipe(a)
        assert np.all(u >= JOINT_LOWER) and np.all(u <= JOINT_UPPER)


def test_nan_action_is_rejected():
    pipe = SafeActionPipeline(JOINT_LOWER, JOINT_UPPER, WALK_READY, 0.64)
    pipe.reset(WALK_READY)
    a = np.zeros(20)
    a[3] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        pipe(a)


def test_scaler_saturates_at_the_range_ends_and_refuses_bad_ranges():
    """An action past ±1 commands the range end, never beyond it — the clip is what keeps a diverging policy's
    output inside the joint's range before filtering. Mutations killed: either clip bound widened to 2; the range
    check's ``&`` turned into ``|``, or ``lower < upper`` into ``<=``."""
    lower, upper, center = np.array([-1.0, 0.0]), np.array([2.0, 4.0]), np.array([0.0, 1.0])
    scaler = ActionScaler(lower, upper, center)
    np.testing.assert_allclose(scaler(np.array([-1.5, 1.5])), [-1.0, 4.0])
    np.testing.assert_allclose(scaler(np.array([1.5, -1.5])), [2.0, 0.0])
    for lo, hi, c in (([0.0, 0.0], [1.0, 0.0], [0.5, 0.0]),  # lower == upper on one joint
                      ([0.0, 0.0], [1.0, 1.0], [2.0, 0.5]),  # centre above upper
                      ([0.0, 0.0], [1.0, 1.0], [-1.0, 0.5])):  # centre below lower
        with pytest.raises(ValueError, match="lower <= center <= upper"):
            ActionScaler(np.array(lo), np.array(hi), np.array(c))


def test_filter_follows_its_equation_and_its_coefficient_range():
    """y_t = α y_{t−1} + (1 − α) x_t, checked by hand for α = 0.5; α must lie in [0, 1) (0: no filtering, 1 would
    freeze the command). Mutations killed: the equation's product turned into a quotient; the bounds of the check."""
    f = ExponentialFilter(0.5, 2)
    f.reset(np.array([0.0, 2.0]))
    np.testing.assert_allclose(f(np.array([4.0, 4.0])), [2.0, 3.0])
    np.testing.assert_allclose(f(np.array([4.0, 0.0])), [3.0, 1.5])
    np.testing.assert_allclose(ExponentialFilter(0.0, 1)(np.array([3.0])), [3.0])  # α = 0 is allowed: no filter
    for alpha in (1.0, 1.5, -0.1):
        with pytest.raises(ValueError, match=r"filter coefficient must be in \[0, 1\)"):
            ExponentialFilter(alpha, 2)


def test_a_narrowed_reach_maps_the_action_ends_to_at_most_that_far_from_walk_ready():
    """Mutation it catches: the offset applied on one side only, or the clip after the filter narrowed too."""
    pipe = SafeActionPipeline(JOINT_LOWER, JOINT_UPPER, WALK_READY, 0.0, max_offset=0.5)
    pipe.reset(WALK_READY)
    up, down = pipe(np.ones(20)), pipe(-np.ones(20))
    np.testing.assert_allclose(up, np.minimum(JOINT_UPPER, WALK_READY + 0.5))
    np.testing.assert_allclose(down, np.maximum(JOINT_LOWER, WALK_READY - 0.5))
    # the hip pitch (±1.01 rad of range) is narrowed, the hip yaw (±0.3) keeps its whole range
    names = list(JOINT_NAMES)
    assert up[names.index("l_hip_pitch")] == pytest.approx(WALK_READY[names.index("l_hip_pitch")] + 0.5)
    assert up[names.index("l_hip_yaw")] == pytest.approx(JOINT_UPPER[names.index("l_hip_yaw")])
    np.testing.assert_allclose(pipe(np.zeros(20)), WALK_READY)

    # After a get-up the joints are outside the band: the command moves into it at the filter's pace, no jump.
    filtered = SafeActionPipeline(JOINT_LOWER, JOINT_UPPER, WALK_READY, 0.64, max_offset=0.5)
    start = np.clip(WALK_READY + 0.9, JOINT_LOWER, JOINT_UPPER)
    filtered.reset(start)
    first = filtered(np.ones(20))
    np.testing.assert_allclose(first, 0.64 * start + 0.36 * np.minimum(JOINT_UPPER, WALK_READY + 0.5))
    for _ in range(60):
        last = filtered(np.ones(20))
    np.testing.assert_allclose(last, np.minimum(JOINT_UPPER, WALK_READY + 0.5), atol=1e-6)


def test_the_default_reach_is_the_whole_safe_range_and_a_bad_reach_is_refused():
    pipe = SafeActionPipeline(JOINT_LOWER, JOINT_UPPER, WALK_READY, 0.0, max_offset=TaskConfig().action_max_offset)
    pipe.reset(WALK_READY)
    np.testing.assert_allclose(pipe(np.ones(20)), JOINT_UPPER)
    np.testing.assert_allclose(pipe(-np.ones(20)), JOINT_LOWER)
    with pytest.raises(ValueError, match="max_offset"):
        SafeActionPipeline(JOINT_LOWER, JOINT_UPPER, WALK_READY, 0.0, max_offset=0.0)
    from wildwalk.errors import ConfigError
    with pytest.raises(ConfigError, match="action_max_offset"):
        TaskConfig(action_max_offset=-0.1)


def test_the_walk_ready_pose_inverts_to_the_neutral_action_on_joints_whose_centre_is_a_range_end():
    """Scripted motions are played as actions through ``inverse`` (``velocity_eval``, the velocity-gate test), and
    the OP3 has two joints whose walk-ready value is a range end: head tilt at its upper end (0), right shoulder
    roll at its lower end (−0.8). Walk-ready, and any target beyond such an end (clipped onto it), must invert to
    the neutral action 0 on every joint — the action a = 0 ↦ centre — not to some other action that happens to
    command the same target. Mutation killed: the ``up`` fallback for a joint with no range above its centre
    0.0 → 1.0 (head tilt would be scripted at +1)."""
    names = list(JOINT_NAMES)
    tilt, roll = names.index("head_tilt"), names.index("r_sho_roll")
    assert WALK_READY[tilt] == JOINT_UPPER[tilt] and WALK_READY[roll] == JOINT_LOWER[roll]  # the case under test
    s = ActionScaler(JOINT_LOWER, JOINT_UPPER, WALK_READY)
    np.testing.assert_array_equal(s.inverse(WALK_READY), np.zeros(20))
    beyond = WALK_READY.copy()
    beyond[tilt] += 0.3  # past head tilt's upper end
    beyond[roll] -= 0.3  # past shoulder roll's lower end
    np.testing.assert_array_equal(s.inverse(beyond), np.zeros(20))
    # the other way on the same joints is the full range: −1 tilts the head fully down, +1 lifts the arm fully
    down, up = WALK_READY.copy(), WALK_READY.copy()
    down[tilt], up[roll] = JOINT_LOWER[tilt], JOINT_UPPER[roll]
    assert s.inverse(down)[tilt] == pytest.approx(-1.0) and s.inverse(up)[roll] == pytest.approx(1.0)
    np.testing.assert_allclose(s(s.inverse(beyond)), WALK_READY)
