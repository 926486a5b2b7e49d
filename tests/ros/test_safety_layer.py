"""The safety layer alone (no ROS): what it lets through, what it clamps, and when it holds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wildwalk.errors import ConfigError
from wildwalk.robot.joint_limits import JOINT_LOWER, JOINT_UPPER, WALK_READY
from wildwalk.robot.safety import SafetyConfig, SafetyLayer
from wildwalk.task.actions import SafeActionPipeline
from wildwalk.task.config import TaskConfig

UPRIGHT = np.array([1.0, 0.0, 0.0, 0.0])


def _tilted(deg: float) -> np.ndarray:
    a = math.radians(deg)
    return np.array([math.cos(a / 2), 0.0, math.sin(a / 2), 0.0])  # pitched about y


def test_commands_of_the_task_pipeline_pass_unchanged():
    """Whatever the task's scale-filter-clip pipeline produces, the layer sends as is: sim and real agree."""
    rng = np.random.default_rng(0)
    pipeline = SafeActionPipeline(JOINT_LOWER, JOINT_UPPER, WALK_READY, TaskConfig().action_filter)
    pipeline.reset(WALK_READY)
    layer = SafetyLayer(initial_pose=WALK_READY)
    for _ in range(300):
        command = pipeline(rng.choice([-1.0, 1.0], 20) * rng.uniform(0.5, 1.0, 20))  # violent, bang-bang actions
        sent = layer.filter(command, UPRIGHT)
        assert sent.held is None and not sent.clipped
        np.testing.assert_array_equal(sent.targets, command)


def test_out_of_range_and_jumps_are_clamped():
    layer = SafetyLayer(initial_pose=WALK_READY)
    wild = WALK_READY.copy()
    wild[11] = 3.0  # left knee far past its 2.0 limit, and a jump of ~2 rad in one tick
    sent = layer.filter(wild, UPRIGHT)
    assert sent.clipped and sent.held is None
    step = SafetyConfig().max_step[11]
    assert sent.targets[11] == pytest.approx(WALK_READY[11] + step)
    for _ in range(10):
        sent = layer.filter(wild, UPRIGHT)
    assert sent.targets[11] == pytest.approx(JOINT_UPPER[11])  # never beyond the limit


@pytest.mark.parametrize("hold", ["estop", "stale_sensors"])
def test_outside_holds_resend_the_last_safe_pose(hold):
    layer = SafetyLayer(initial_pose=WALK_READY)
    target = WALK_READY.copy()
    target[0] = 0.3
    first = layer.filter(target, UPRIGHT).targets
    sent = layer.filter(WALK_READY, UPRIGHT, hold=hold)
    assert sent.held == hold
    np.testing.assert_array_equal(sent.targets, first)
    assert layer.counts[hold] == 1


def test_no_command_nan_and_inclination_hold():
    layer = SafetyLayer(initial_pose=WALK_READY)
    assert layer.filter(None, UPRIGHT).held == "no_command"
    bad = WALK_READY.copy()
    bad[3] = np.nan
    assert layer.filter(bad, UPRIGHT).held == "non_finite"
    assert layer.filter(WALK_READY, _tilted(80)).held == "inclination"
    assert layer.filter(WALK_READY, _tilted(40)).held is None  # a stumble the policy may still catch


def test_hold_pose_reanchors_after_a_scripted_motion():
    layer = SafetyLayer(initial_pose=WALK_READY)
    standing = WALK_READY.copy()
    standing[1] = -0.35
    layer.hold_pose(standing)
    np.testing.assert_array_equal(layer.filter(None, UPRIGHT).targets, standing)


def test_the_rate_bound_follows_the_runs_action_filter():
    """A run with a weaker filter (α 0.3) moves joints faster; its commands must still pass unclamped."""
    task = TaskConfig(action_filter=0.3)
    pipeline = SafeActionPipeline(JOINT_LOWER, JOINT_UPPER, WALK_READY, task.action_filter)
    pipeline.reset(WALK_READY)
    layer = SafetyLayer(SafetyConfig.for_task(task), initial_pose=WALK_READY)
    command = pipeline(np.ones(20))
    sent = layer.filter(command, UPRIGHT)
    assert not sent.clipped
    assert SafetyLayer(initial_pose=WALK_READY).filter(command, UPRIGHT).clipped  # the default α 0.64 would clamp


def test_a_stepping_rhythms_commands_pass_unclamped():
    """The rhythm is added before the task's filter, so its commands may step past the plain rate bound; the
    layer built for the run's task allows exactly that, and without the allowance it would clamp some."""
    from wildwalk.presets import preset
    from wildwalk.task.gait_prior import stepping_offsets

    task = TaskConfig(**preset("blind")["task"])
    assert task.has_rhythm

    def clamped(config: SafetyConfig) -> int:
        rng = np.random.default_rng(0)
        pipeline = SafeActionPipeline(JOINT_LOWER, JOINT_UPPER, WALK_READY, task.action_filter)
        pipeline.reset(WALK_READY)
        layer = SafetyLayer(config, initial_pose=WALK_READY)
        count = 0
        for i in range(3000):
            phase = 2 * math.pi * i * 0.05 / task.clock_period_s
            offset = stepping_offsets(phase, task.gait_lift, task.gait_sway, task.gait_ankle_sway, task.gait_swing)
            command = pipeline(rng.choice([-1.0, 1.0], 20) * rng.uniform(0.5, 1.0, 20), offset)
            sent = layer.filter(command, UPRIGHT)
            assert sent.held is None
            count += sent.clipped
        return count

    assert clamped(SafetyConfig.for_task(task)) == 0
    assert clamped(SafetyConfig(action_filter=task.action_filter)) > 0


def test_config_is_validated():
    with pytest.raises(ConfigError, match="action_filter"):
        SafetyConfig(action_filter=1.0)
    with pytest.raises(ConfigError, match="target_overreach"):
        SafetyConfig(target_overreach=(0.1, 0.2))
    with pytest.raises(ConfigError, match="max_inclination"):
        SafetyConfig(max_inclination=0.0)
