"""The evaluation summary's statistics are over episodes, as in the paper's Table 2."""

import numpy as np
import pytest

from wildwalk.training.evaluation import summarize
from wildwalk.types import Episode


def _episode(rewards: list[float]) -> Episode:
    t = len(rewards)
    return Episode(
        observations={"proprio": np.zeros((t + 1, 3), np.float32)},
        actions=np.zeros((t, 2), np.float32),
        rewards=np.asarray(rewards, np.float32),
        discounts=np.ones(t, np.float32),
    )


def test_per_step_reward_is_mean_and_std_over_episodes():
    # Episode means 0.5 and 0.2: over episodes mean 0.35, std 0.15 — whatever the episodes' lengths are.
    # (Pooling all steps would give mean (0.5*4 + 0.2)/5 = 0.44 and a larger spread.)
    summary = summarize([_episode([0.5, 0.5, 0.5, 0.5]), _episode([0.2])])
    assert summary["per_step_reward_mean"] == pytest.approx(0.35)
    assert summary["per_step_reward_std"] == pytest.approx(0.15)
    assert summary["episode_length_mean"] == pytest.approx(2.5)
    assert summary["episode_length_std"] == pytest.approx(1.5)
    assert summary["episode_return_mean"] == pytest.approx((2.0 + 0.2) / 2)


def test_summary_of_no_episodes_is_an_error():
    with pytest.raises(ValueError, match="no episodes"):
        summarize([])
