"""Keyframe data and the pure keyframe player."""

import numpy as np
import pytest

from wildwalk.errors import ConfigError
from wildwalk.robot.joint_limits import WALK_READY
from wildwalk.robot.motions import PAGES, KeyframePlayer


def test_pages_present_and_end_standing():
    assert set(PAGES) >= {9, 122, 123}
    np.testing.assert_array_equal(PAGES[122].keyframes[-1].pose, PAGES[123].keyframes[-1].pose)
    np.testing.assert_allclose(PAGES[9].keyframes[-1].pose, WALK_READY)


@pytest.mark.parametrize("profile", ["cosine", "trapezoid"])
def test_player_passes_through_keyframes_smoothly(profile):
    start = np.zeros(20)
    player = KeyframePlayer(PAGES[122], start, profile=profile)
    np.testing.assert_allclose(player(0.0), start)
    t = 0.0
    for kf in PAGES[122].keyframes:
        t += kf.duration
        np.testing.assert_allclose(player(t - 1e-9), kf.pose, atol=1e-6)
        if kf.hold:
            np.testing.assert_allclose(player(t + kf.hold / 2), kf.pose)
        t += kf.hold
    assert player.duration == pytest.approx(t)
    assert player.done(t) and not player.done(t - 0.01)
    np.testing.assert_allclose(player(t + 5), PAGES[122].keyframes[-1].pose)
    # No jumps: the targets move by a bounded amount per millisecond (the fastest segment is 2.5 rad in 0.32 s).
    samples = np.array([player(s) for s in np.arange(0, player.duration, 1e-3)])
    assert np.abs(np.diff(samples, axis=0)).max() < 0.03
    # Zero velocity at keyframes: the first millisecond of a move changes far less than the average.
    first = PAGES[122].keyframes[0]
    linear_step = np.abs(np.array(first.pose) - start).max() * 1e-3 / first.duration
    assert np.abs(player(1e-3) - start).max() < 0.1 * linear_step


def test_speed_scales_duration_and_bad_args():
    normal = KeyframePlayer(PAGES[123], np.zeros(20))
    slow = KeyframePlayer(PAGES[123], np.zeros(20), speed=0.5)
    assert slow.duration == pytest.approx(2 * normal.duration)
    np.testing.assert_allclose(slow(2 * 0.3), normal(0.3))
    with pytest.raises(ConfigError, match="profile"):
        KeyframePlayer(PAGES[9], np.zeros(20), profile="linear")
    with pytest.raises(ConfigError, match="speed"):
        KeyframePlayer(PAGES[9], np.zeros(20), speed=0)
