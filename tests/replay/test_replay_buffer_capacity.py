"""The ring's accounting at its edges: exact fills, episodes longer than the ring, counters and the sampler state.

Each test names the mutations of ``wildwalk/replay/buffer.py`` it was written to fail on (``make mutation``). An
off-by-one here does not crash: it silently overwrites the first observation of the oldest episode, so the learner
would train on transitions whose observation belongs to another episode. Every stored value below encodes its own
episode and step, so a sample can be checked against what it must be.
"""

from __future__ import annotations

import numpy as np
import pytest

from wildwalk.agents.dmpo.config import DMPOConfig
from wildwalk.replay import ReplayBuffer
from wildwalk.types import Episode


def tagged(episode: int, length: int) -> Episode:
    """o_t = a_t = r_t = 100·episode + t: whatever a sample holds says where it came from."""
    t = np.arange(length + 1, dtype=np.float32) + 100.0 * episode
    return Episode(observations={"proprio": t[:, None].copy()}, actions=t[:-1, None].copy(),
                   rewards=t[:-1].copy(), discounts=np.ones(length, np.float32))


def consistent(buffer: ReplayBuffer, draws: int = 4000) -> set[float]:
    """Sample with n = 1 and check o_t, a_t, r_t and o_{t+1} agree; return the observations seen."""
    b = buffer.sample(draws)
    obs, nxt = b.observation["proprio"][:, 0], b.next_observation["proprio"][:, 0]
    np.testing.assert_array_equal(obs, b.action[:, 0])
    np.testing.assert_array_equal(obs, b.reward)
    np.testing.assert_array_equal(nxt, obs + 1.0)
    return set(obs.tolist())


def test_two_episodes_that_fill_the_ring_exactly_are_both_kept_intact():
    """Kills: `_used` starting at 1, `+ 2` or `>=` in the eviction test, the next start slot one further on."""
    buffer = ReplayBuffer(capacity_steps=10, n_step=1, discount=1.0)
    buffer.insert(tagged(0, 4))  # 5 slots
    buffer.insert(tagged(1, 4))  # 5 more: exactly full
    assert (buffer.num_episodes, buffer.num_steps) == (2, 8)
    assert consistent(buffer) == {0.0, 1.0, 2.0, 3.0, 100.0, 101.0, 102.0, 103.0}


def test_an_episode_that_does_not_fit_evicts_the_oldest_whole_episode():
    """Kills: `- 1` in the eviction test (the ring would overflow into the oldest episode), `-=` → `=`/`+=`."""
    buffer = ReplayBuffer(capacity_steps=10, n_step=1, discount=1.0)
    buffer.insert(tagged(0, 4))
    buffer.insert(tagged(1, 5))  # 5 + 6 slots > 10
    assert (buffer.num_episodes, buffer.num_steps) == (1, 5)
    assert consistent(buffer) == {100.0, 101.0, 102.0, 103.0, 104.0}
    buffer.insert(tagged(2, 3))  # 6 + 4 = 10: fits beside it, wrapping round the ring's end
    assert (buffer.num_episodes, buffer.num_steps) == (2, 8)
    assert consistent(buffer) == {100.0, 101.0, 102.0, 103.0, 104.0, 200.0, 201.0, 202.0}


def test_an_episode_longer_than_the_ring_keeps_its_last_steps():
    """Kills every mutation of the cut (`t_len - 1 > capacity`, `cut = t_len - 1 - …`, `+ capacity`, `None`,
    `t_len = cut`, `t_len += cut`, the observations or actions dropped)."""
    buffer = ReplayBuffer(capacity_steps=10, n_step=1, discount=1.0)
    buffer.insert(tagged(3, 15))  # 16 observations; the ring holds 10 slots: the last 9 steps
    assert (buffer.num_episodes, buffer.num_steps) == (1, 9)
    assert consistent(buffer) == {306.0 + i for i in range(9)}
    buffer.insert(tagged(4, 10))  # 11 observations: one step too long, the first is dropped
    assert (buffer.num_episodes, buffer.num_steps) == (1, 9)
    assert consistent(buffer) == {401.0 + i for i in range(9)}
    assert buffer.total_steps_inserted == 25  # what the robot collected, not what the ring could keep


def test_counters_count_every_insert():
    """Kills: the episode counter starting at 1, `= 1`, `-= 1`, `+= 2`; the step counter `=` instead of `+=`;
    `num_steps` losing its `@property`."""
    buffer = ReplayBuffer(capacity_steps=100, n_step=1)
    for i, length in enumerate((3, 7, 5)):
        buffer.insert(tagged(i, length))
    assert buffer.total_episodes_inserted == 3
    assert buffer.total_steps_inserted == 15
    assert buffer.num_steps == 15 and buffer.num_episodes == 3


def test_the_smallest_ring_and_a_single_transition_can_be_sampled():
    """Kills: `capacity_steps <= 2` / `< 3` (two slots hold one transition), `num_steps == 1` refusing to sample."""
    buffer = ReplayBuffer(capacity_steps=2, n_step=1, discount=1.0)
    buffer.insert(tagged(5, 1))
    assert buffer.num_steps == 1
    assert consistent(buffer, 10) == {500.0}
    with pytest.raises(ValueError, match="capacity_steps"):
        ReplayBuffer(capacity_steps=1)


def test_a_restored_sampler_state_draws_the_same_batches():
    """Kills: `set_rng_state` dropping the state (a resumed run would sample differently from the checkpoint)."""
    a, b = ReplayBuffer(100, n_step=3, seed=1), ReplayBuffer(100, n_step=3, seed=2)
    for buf in (a, b):
        for i in range(4):
            buf.insert(tagged(i, 9))
    a.sample(7)  # advance a's generator
    b.set_rng_state(a.rng_state())
    for _ in range(3):
        x, y = a.sample(16), b.sample(16)
        np.testing.assert_array_equal(x.observation["proprio"], y.observation["proprio"])
        np.testing.assert_array_equal(x.discount, y.discount)


def test_the_default_return_horizon_and_discount_are_the_agents():
    """Kills: the defaults n_step 5 → 6 and discount 0.99 → 1.99 (a buffer built without them must agree with DMPO)."""
    buffer, agent = ReplayBuffer(10), DMPOConfig()
    assert (buffer.n_step, buffer.discount) == (agent.n_step, agent.discount)
