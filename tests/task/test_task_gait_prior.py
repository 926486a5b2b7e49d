"""The stepping rhythm under the actions: its shape, its mirror symmetry, its refusal without a clock, and what it
does to the real MuJoCo robot (the feet alternate with the clock; the robot stays up without any policy)."""

from __future__ import annotations

import math

import gymnasium
import numpy as np
import pytest

import wildwalk  # noqa: F401  (registers the env)
from wildwalk.errors import ConfigError
from wildwalk.robot.joint_limits import JOINT_LOWER, JOINT_NAMES, JOINT_UPPER, WALK_READY
from wildwalk.robot.symmetry import mirror_joints
from wildwalk.task.actions import SafeActionPipeline
from wildwalk.task.config import TaskConfig
from wildwalk.task.gait_prior import offset_bound, stepping_offsets


def test_off_is_zero_and_each_half_cycle_lifts_one_leg():
    assert np.all(stepping_offsets(1.0, 0.0, 0.0) == 0)
    up = stepping_offsets(math.pi / 2, 0.3, 0.1)  # sin φ = 1: over the left foot, the right leg lifted
    assert up[16] == pytest.approx(0.3) and up[17] == pytest.approx(-0.6) and up[18] == pytest.approx(-0.3)
    assert up[10] == up[11] == up[12] == 0.0  # the left (stance) leg keeps its pitch joints
    assert up[9] == up[15] == pytest.approx(0.1) and up[13] == up[19] == pytest.approx(0.1)
    down = stepping_offsets(3 * math.pi / 2, 0.3, 0.1)
    assert down[10] == pytest.approx(-0.3) and down[11] == pytest.approx(0.6) and down[16] == 0.0


@pytest.mark.parametrize("phase", np.linspace(0, 2 * math.pi, 13))
def test_half_a_cycle_later_is_the_mirror_image(phase):
    """What the mirrored transitions assume: mirroring a transition shifts the clock by half a period, so the
    rhythm there must be the mirror of the rhythm here, or a mirrored transition would be a false one."""
    for swing in (0.0, 0.12):  # with the stride too
        here = stepping_offsets(phase, 0.25, 0.06, 1.3, swing)
        there = stepping_offsets(phase + math.pi, 0.25, 0.06, 1.3, swing)
        assert np.allclose(mirror_joints(here), there, atol=1e-12)
    # A curve's mirror image is the opposite curve: true only because the env draws the side at random.
    left = stepping_offsets(phase, 0.25, 0.06, 1.3, 0.12, turn=0.1)
    right_later = stepping_offsets(phase + math.pi, 0.25, 0.06, 1.3, 0.12, turn=-0.1)
    assert np.allclose(mirror_joints(left), right_later, atol=1e-12)


def test_the_curve_twists_each_stance_hip_while_its_foot_is_planted():
    yaw_l, yaw_r = JOINT_NAMES.index("l_hip_yaw"), JOINT_NAMES.index("r_hip_yaw")
    turning = [stepping_offsets(p, 0.25, 0.06, turn=0.1) - stepping_offsets(p, 0.25, 0.06) for p in (0.0, math.pi)]
    # over φ ∈ (0, π) the right foot is up and the left hip yaw grows from −turn to +turn (the body turns left about
    # the planted left foot); over (π, 2π) the right hip yaw does the same on the right foot
    assert turning[0][yaw_l] == pytest.approx(-0.1) and turning[1][yaw_l] == pytest.approx(0.1)
    assert turning[0][yaw_r] == pytest.approx(0.1) and turning[1][yaw_r] == pytest.approx(-0.1)
    assert np.count_nonzero(turning[0]) == 2  # nothing but the two hip yaws


def test_the_stride_swings_the_legs_opposite_ways_a_quarter_period_after_the_lift():
    lift = stepping_offsets(math.pi / 2, 0.25, 0.06)  # right foot highest: no stride at its peak
    assert np.allclose(stepping_offsets(math.pi / 2, 0.25, 0.06, swing=0.1), lift, atol=1e-12)
    stride = stepping_offsets(math.pi, 0.0, 0.0, swing=0.1) - stepping_offsets(math.pi, 0.0, 0.0)
    assert stride[10] == stride[16] == pytest.approx(0.1) and stride[12] == stride[18] == pytest.approx(-0.1)
    # the same actuator offset on mirror-image axes: in the left leg's own sense it is the opposite of the right's
    assert mirror_joints(stride)[10] == pytest.approx(-stride[10])
    assert np.count_nonzero(stride) == 4  # hips and ankles in pitch only


@pytest.mark.parametrize("rhythm", [(0.25, 0.06, 1.0, 0.12, 0.0), (0.2, -0.08, 0.5, 0.15, 0.1), (0.3, 0.0, 1.0, 0.0, -0.2)])
def test_the_offset_bound_holds_at_every_phase_and_is_zero_without_a_rhythm(rhythm):
    bound = offset_bound(*rhythm)
    sampled = np.max([np.abs(stepping_offsets(p, *rhythm)) for p in np.linspace(0, 2 * math.pi, 721)], axis=0)
    assert np.all(bound >= sampled - 1e-12)
    assert np.all(bound <= sampled + abs(rhythm[3]) + abs(rhythm[4]) + 1e-12)  # loose by at most the cos part
    np.testing.assert_array_equal(offset_bound(0.0, 0.0), np.zeros_like(bound))


def test_a_rhythm_without_a_clock_is_refused_by_name():
    with pytest.raises(ConfigError, match="gait_lift"):
        TaskConfig(gait_lift=0.25)
    with pytest.raises(ConfigError, match="gait_sway"):
        TaskConfig(clock_period_s=0.6, gait_sway=-0.1)
    with pytest.raises(ConfigError, match="gait_swing"):
        TaskConfig(gait_swing=0.1)
    with pytest.raises(ConfigError, match="gait_turn"):
        TaskConfig(gait_turn=0.1)
    with pytest.raises(ConfigError, match="gait_turn"):
        TaskConfig(clock_period_s=0.6, gait_turn=-0.1)
    TaskConfig(clock_period_s=0.6, gait_lift=0.25, gait_sway=0.06)  # with one: fine


def test_the_offset_goes_through_the_filter_and_the_safe_ranges():
    pipe = SafeActionPipeline(JOINT_LOWER, JOINT_UPPER, WALK_READY, alpha=0.5)
    pipe.reset(np.asarray(WALK_READY))
    offset = np.zeros(20)
    offset[11] = 0.4
    first = pipe(np.zeros(20), offset)
    assert first[11] == pytest.approx(WALK_READY[11] + 0.2)  # half of it after one step of a 0.5 filter
    offset[11] = 100.0
    far = pipe(np.zeros(20), offset)
    assert far[11] == JOINT_UPPER[11]  # never past the joint's safe range


def _feet_and_clock(config: TaskConfig, steps: int, seed: int = 5):
    env = gymnasium.make("wildwalk/OP3Court-v0", agent="blind", seed=seed, reset_mode="teleport", config=config)
    obs, _ = env.reset(seed=seed)
    feet, sines, fell = [], [], False
    for _ in range(steps):
        sines.append(float(obs["proprio"][-2]) if config.clock_period_s > 0 else 0.0)
        obs, _, terminated, truncated, info = env.step(np.zeros(20, np.float32))
        feet.append(env.unwrapped._velocity.foot_height_difference)  # right sole above left, by kinematics
        fell |= terminated
        if terminated or truncated:
            break
    env.close()
    return np.array(feet), np.array(sines), fell


def test_on_the_mujoco_robot_the_feet_follow_the_clock_and_it_stays_up():
    cfg = TaskConfig(clock_period_s=0.6, gait_lift=0.25, gait_sway=0.06, reset_mode="teleport")
    feet, sines, fell = _feet_and_clock(cfg, 200)
    assert not fell and len(feet) == 200  # 10 s of stepping in place with no policy at all
    settled = slice(20, None)
    assert np.corrcoef(sines[settled], feet[settled])[0, 1] > 0.5  # right foot up while sin φ > 0, then the left
    assert np.percentile(np.abs(feet[settled]), 90) > 0.015  # feet really leave the floor, by centimetres
    still, _, fell = _feet_and_clock(TaskConfig(clock_period_s=0.6, reset_mode="teleport"), 100)
    assert not fell and np.percentile(np.abs(still[20:]), 90) < 0.005  # without it, zero actions stand still


def _forward_metres(config: TaskConfig, steps: int, seed: int = 0) -> tuple[float, bool]:
    """How far the zero-action robot gets along its start heading (PRIVILEGED ground truth, for the test only)."""
    env = gymnasium.make("wildwalk/OP3Court-v0", agent="blind", seed=seed, reset_mode="teleport", config=config)
    _, info = env.reset(seed=seed)
    start, yaw, fell = info["eval"]["position"][:2].copy(), info["eval"]["yaw"], False
    for _ in range(steps):
        _, _, terminated, truncated, info = env.step(np.zeros(20, np.float32))
        fell |= terminated
        if terminated or truncated:
            break
    env.close()
    return float((info["eval"]["position"][:2] - start) @ np.array([np.cos(yaw), np.sin(yaw)])), fell


def test_with_a_stride_the_rhythm_walks_forward_on_the_mujoco_robot():
    rhythm = dict(clock_period_s=0.6, gait_lift=0.25, gait_sway=0.06, reset_mode="teleport")
    walked, fell = _forward_metres(TaskConfig(**rhythm, gait_swing=0.12), 200)
    in_place, fell_in_place = _forward_metres(TaskConfig(**rhythm), 200)
    assert not fell and not fell_in_place  # 10 s, no policy
    assert walked > in_place + 0.25, (walked, in_place)  # measured 0.87 m against 0.23 m in 10 s


def _yaw_rates_of_episodes(config: TaskConfig, episodes: int, steps: int, seed: int = 0):
    """(drawn side, yaw rate in rad/s, fell) per zero-action episode (PRIVILEGED ground-truth yaw, test only)."""
    env = gymnasium.make("wildwalk/OP3Court-v0", agent="blind", seed=seed, reset_mode="teleport", config=config)
    out = []
    for k in range(episodes):
        _, info = env.reset(seed=seed if k == 0 else None)
        side, yaws, fell = env.unwrapped._gait_turn, [info["eval"]["yaw"]], False
        for _ in range(steps):
            _, _, terminated, truncated, info = env.step(np.zeros(20, np.float32))
            yaws.append(info["eval"]["yaw"])
            fell |= terminated
            if terminated or truncated:
                break
        out.append((side, float(np.unwrap(yaws)[-1] - yaws[0]) / (0.05 * (len(yaws) - 1)), fell))
    env.close()
    return out


def test_with_a_curve_the_rhythm_circles_to_the_side_drawn_each_episode():
    rhythm = dict(clock_period_s=0.6, gait_lift=0.25, gait_sway=0.06, gait_swing=0.12, reset_mode="teleport")
    curved = _yaw_rates_of_episodes(TaskConfig(**rhythm, gait_turn=0.1), episodes=6, steps=120)
    assert {np.sign(side) for side, _, _ in curved} == {-1.0, 1.0}, curved  # both sides drawn in 6 episodes
    for side, rate, fell in curved:
        assert not fell
        assert np.sign(rate) == np.sign(side) and abs(rate) > 0.25, curved  # measured ≈ 0.43 rad/s at 0.1
    (_, straight, fell), = _yaw_rates_of_episodes(TaskConfig(**rhythm), episodes=1, steps=120)
    assert not fell and abs(straight) < 0.1  # without it the stride walks straight (≈ 0.01–0.04 rad/s)
