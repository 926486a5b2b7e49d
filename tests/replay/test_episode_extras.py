"""Per-step extras (the reward's inputs) in episode files: stored and read back exactly, absent from older files,
refused when they do not have one row per step — and the shared prior sampler mixing two replays at its ratio."""

import io

import numpy as np
import pytest

from wildwalk.replay import EpisodeStore, ReplayBuffer
from wildwalk.replay.mixed import MixedSampler, prior_share
from wildwalk.replay.store import episode_files, read_header
from wildwalk.types import Episode


def episode(length=5, value=0.0, extras=None):
    return Episode(
        observations={"proprio": np.full((length + 1, 3), value, np.float32)},
        actions=np.zeros((length, 2), np.float32),
        rewards=np.full(length, value, np.float32),
        discounts=np.ones(length, np.float32),
        info={"episode_id": f"e{value}"},
        extras={} if extras is None else extras,
    )


def test_extras_round_trip_bit_for_bit_and_old_files_read_without_them(tmp_path):
    store = EpisodeStore(tmp_path / "episodes")
    inputs = np.random.default_rng(0).normal(size=(5, 6))  # float64: the reward's inputs are kept at full precision
    path = store.write(episode(extras={"reward_inputs": inputs}))
    loaded = store.load(path)
    assert loaded.extras["reward_inputs"].dtype == np.float64
    np.testing.assert_array_equal(loaded.extras["reward_inputs"], inputs)
    assert read_header(path)[0] == 5 and episode_files(tmp_path / "episodes") == [path]

    # A file written before extras existed: exactly the old members, no extra.* — reads as an episode without extras.
    old = episode(value=1.0)
    buf = io.BytesIO()
    np.savez(buf, **{"obs.proprio": old.observations["proprio"], "actions": old.actions, "rewards": old.rewards,
                     "discounts": old.discounts, "info": np.frombuffer(b'{"episode_id": "old"}', np.uint8)})
    (tmp_path / "episodes" / "ep-0000000001-0000abcd.npz").write_bytes(buf.getvalue())
    episodes = list(store.load_all())
    assert [e.info["episode_id"] for e in episodes] == ["e0.0", "old"]
    assert episodes[1].extras == {}


def test_extras_without_one_row_per_step_are_refused_and_nothing_is_written(tmp_path):
    store = EpisodeStore(tmp_path)
    with pytest.raises(ValueError, match="extra 'reward_inputs' has .* one per step, T=5"):
        store.write(episode(extras={"reward_inputs": np.zeros((6, 6))}))
    with pytest.raises(ValueError, match="extra 'x' has dtype"):
        store.write(episode(extras={"x": np.array(["a"] * 5)}))
    assert len(store) == 0


def filled(value: float, episodes: int = 3, length: int = 20) -> ReplayBuffer:
    replay = ReplayBuffer(1000, n_step=1, discount=0.9, seed=int(value))
    for _ in range(episodes):
        replay.insert(episode(length, value))
    return replay


def test_every_mixed_batch_draws_its_share_from_each_replay_and_changes_neither():
    own, prior = filled(0.0), filled(1.0)
    sampler = MixedSampler(own, prior, fraction=0.25)
    for batch_size in (4, 64, 256):
        batch = sampler.sample(batch_size)
        from_prior = int(np.sum(batch.reward == 1.0))  # one-step rewards say which replay a transition came from
        assert from_prior == round(0.25 * batch_size) and np.all(batch.reward[:batch_size - from_prior] == 0.0)
        assert np.all(batch.observation["proprio"][batch_size - from_prior:] == 1.0)
        assert batch.action.shape == (batch_size, 2) and batch.next_observation["proprio"].shape == (batch_size, 3)
    assert sampler.num_steps == own.num_steps == 60
    assert prior.total_episodes_inserted == 3 and own.total_episodes_inserted == 3
    # at least one transition of each kind whenever the batch has room for both
    assert prior_share(2, 0.01) == 1 and prior_share(2, 0.99) == 1 and prior_share(256, 0.5) == 128
    with pytest.raises(ValueError, match="fraction"):
        MixedSampler(own, prior, 1.0)
    with pytest.raises(ValueError, match="empty"):
        MixedSampler(own, ReplayBuffer(10), 0.5)
