"""``summarize``: a terminated episode is a fall even when the true tilt had not quite passed 60° at its last step."""

import numpy as np
import pytest

from wildwalk.training.evaluation import summarize
from wildwalk.types import Episode


def _episode(length, terminated, fell, speed):
    return Episode(
        observations={"proprio": np.zeros((length + 1, 3), np.float32)},
        actions=np.zeros((length, 2), np.float32),
        rewards=np.full(length, 0.1, np.float32),
        discounts=np.array([1.0] * (length - 1) + [0.0 if terminated else 1.0], np.float32),
        info={"terminated": terminated, "final_info": {"eval.fell": float(fell)},
              "step_info_mean": {"eval.forward_speed": speed}},
    )


def test_a_terminated_episode_counts_as_a_fall_even_if_the_true_tilt_had_not_passed_the_threshold():
    # The episode ends when the robot's IMU estimate passes 60°; at that step the true tilt may still be just
    # under 60° (eval.fell false) — 47 of 760 terminations in a training run. It is a fall all the same.
    episodes = [_episode(40, terminated=True, fell=False, speed=0.2),
                _episode(30, terminated=True, fell=True, speed=0.1),
                _episode(100, terminated=False, fell=False, speed=0.05)]
    report = summarize(episodes)
    assert report["falls"] == 2
    assert report["forward_speed_mean"] == pytest.approx((40 * 0.2 + 30 * 0.1 + 100 * 0.05) / 170)
