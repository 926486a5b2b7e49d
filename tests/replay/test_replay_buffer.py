"""Replay sampling against a brute-force reference: n-step returns, episode boundaries, termination vs truncation."""

import numpy as np
import pytest

from wildwalk.replay import ReplayBuffer
from wildwalk.types import Episode


def make_episode(rng, length, terminated, ep_index, action_dim=2):
    """An episode whose observation o_t = (ep_index, t) tells exactly where a sample came from."""
    obs = np.stack([np.full(length + 1, ep_index), np.arange(length + 1)], axis=1).astype(np.float32)
    discounts = np.ones(length, np.float32)
    if terminated:
        discounts[-1] = 0.0
    return Episode(
        observations={"proprio": obs, "img": np.arange(length + 1, dtype=np.uint8)[:, None, None] + np.zeros((1, 2, 2), np.uint8)},
        actions=rng.uniform(-1, 1, (length, action_dim)).astype(np.float32),
        rewards=rng.normal(size=length).astype(np.float32),
        discounts=discounts,
        info={"episode_id": str(ep_index)},
    )


def reference(episode, t, n, gamma):
    """The Batch docstring, literally: Σ_{i<k} γ^i r_{t+i}, γ^k Π d, o_{t+k}."""
    k = min(n, len(episode) - t)
    reward = sum(gamma**i * float(episode.rewards[t + i]) for i in range(k))
    discount = gamma**k * float(np.prod(episode.discounts[t : t + k]))
    return reward, discount, k


@pytest.mark.parametrize("n_step", [1, 3, 5])
def test_samples_match_brute_force_reference(n_step):
    rng = np.random.default_rng(0)
    gamma = 0.9
    episodes = [make_episode(rng, length, term, i) for i, (length, term) in
                enumerate([(1, True), (7, False), (3, True), (12, True), (2, False), (9, False)])]
    buf = ReplayBuffer(capacity_steps=1000, n_step=n_step, discount=gamma, seed=1)
    for e in episodes:
        buf.insert(e)
    assert buf.num_steps == sum(len(e) for e in episodes)
    batch = buf.sample(4000)
    seen = set()
    for b in range(4000):
        ep_index, t = batch.observation["proprio"][b].astype(int)
        e = episodes[ep_index]
        reward, discount, k = reference(e, t, n_step, gamma)
        np.testing.assert_allclose(batch.reward[b], reward, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(batch.discount[b], discount, rtol=1e-6, atol=1e-7)
        # next observation is in the same episode, exactly k steps on: never across a boundary
        assert tuple(batch.next_observation["proprio"][b].astype(int)) == (ep_index, t + k)
        assert int(batch.next_observation["img"][b, 0, 0]) == t + k
        np.testing.assert_array_equal(batch.action[b], e.actions[t])
        seen.add((ep_index, t))
    # uniform over all transitions: with 4000 draws over 34 transitions, every one appears
    assert seen == {(i, t) for i, e in enumerate(episodes) for t in range(len(e))}


def test_termination_zeroes_bootstrap_but_truncation_does_not():
    rng = np.random.default_rng(0)
    buf = ReplayBuffer(capacity_steps=100, n_step=5, discount=0.99, seed=0)
    buf.insert(make_episode(rng, 3, terminated=True, ep_index=0))
    buf.insert(make_episode(rng, 3, terminated=False, ep_index=1))
    batch = buf.sample(500)
    ep = batch.observation["proprio"][:, 0].astype(int)
    assert np.all(batch.discount[ep == 0] == 0.0)  # every window of the terminated episode reaches its end
    np.testing.assert_allclose(batch.discount[ep == 1], 0.99 ** (3 - batch.observation["proprio"][ep == 1, 1]), rtol=1e-6)


def test_fifo_eviction_by_whole_episodes_and_ring_wraparound():
    rng = np.random.default_rng(0)
    buf = ReplayBuffer(capacity_steps=20, n_step=2, discount=0.5, seed=0)
    episodes = [make_episode(rng, 5, i % 2 == 0, i) for i in range(10)]  # each uses 6 slots
    for e in episodes:
        buf.insert(e)
        batch = buf.sample(300)
        ep_ids = set(batch.observation["proprio"][:, 0].astype(int))
        newest = int(e.info["episode_id"])
        assert ep_ids <= {newest - 2, newest - 1, newest}  # at most 3 episodes (18 slots) fit in 20
        for b in range(0, 300, 7):
            i, t = batch.observation["proprio"][b].astype(int)
            r, d, k = reference(episodes[i], t, 2, 0.5)
            np.testing.assert_allclose(batch.reward[b], r, rtol=1e-5, atol=1e-6)
            assert tuple(batch.next_observation["proprio"][b].astype(int)) == (i, t + k)
    assert buf.num_steps == 15 and buf.total_steps_inserted == 50


def test_sampling_is_uniform_over_transitions_not_episodes():
    """Episodes of different lengths: each is drawn in proportion to its steps (sampling speed: `wildwalk bench`)."""
    rng = np.random.default_rng(0)
    buf = ReplayBuffer(capacity_steps=50_000, n_step=5, discount=0.99, seed=0)
    lengths = [20 if i % 2 else 380 for i in range(100)]
    for i, length in enumerate(lengths):
        buf.insert(make_episode(rng, length, i % 3 == 0, i))
    episode = buf.sample(40_000).observation["proprio"][:, 0].astype(int)
    share = np.bincount(episode, minlength=100) / episode.size
    expected = np.array(lengths) / sum(lengths)
    # binomial standard error of a share p from 40k draws is sqrt(p(1-p)/40k) <= 0.0010 here: 5 of them
    np.testing.assert_allclose(share, expected, atol=0.005)
    assert share[1::2].sum() == pytest.approx(0.05, abs=0.01)  # uniform over episodes would give 0.5


def test_empty_buffer_refuses_to_sample():
    with pytest.raises(ValueError):
        ReplayBuffer(capacity_steps=10).sample(1)


@pytest.mark.parametrize("n_step", [1, 3, 5])
def test_a_terminal_reward_at_sampling_equals_one_paid_when_collected(n_step):
    """train.fall_penalty_ramp's mechanism: adding x to every termination's reward as it is drawn gives exactly the
    batches of a replay whose terminations were paid x more when collected — and truncations are left alone."""
    rng = np.random.default_rng(4)
    episodes = [make_episode(rng, length, term, i) for i, (length, term) in
                enumerate([(1, True), (7, False), (3, True), (12, True), (2, False)])]
    paid = []
    for e in episodes:
        rewards = e.rewards.copy()
        rewards[e.discounts == 0] += -30.0
        paid.append(Episode(e.observations, e.actions, rewards, e.discounts, e.info))
    drawn, collected, plain = (ReplayBuffer(1000, n_step=n_step, discount=0.9, seed=2) for _ in range(3))
    for a, b in zip(episodes, paid):
        drawn.insert(a)
        collected.insert(b)
        plain.insert(a)
    x, y, z = drawn.sample(3000, terminal_reward=-30.0), collected.sample(3000), plain.sample(3000)
    np.testing.assert_allclose(x.reward, y.reward, rtol=0, atol=1e-5)  # the stored rewards are float32
    np.testing.assert_array_equal(x.discount, y.discount)
    ends = z.discount == 0  # draws whose n-step window reaches a termination
    assert ends.any() and (~ends).any()
    np.testing.assert_array_equal(x.reward[~ends], z.reward[~ends])  # the others keep the stored rewards
    assert np.all(x.reward[ends] < z.reward[ends] - 1e-3)
