"""In-memory replay of the most recent episodes, sampled as n-step transitions.

Layout: one ring of ``capacity`` slots per array. An episode of T steps occupies T + 1 consecutive slots (modulo
the ring size): slot ``s + t`` holds o_t and, for t < T, a_t, r_t, d_t. Episodes are evicted whole, oldest first
(FIFO by episode), so every stored episode is complete and an n-step window never has to look outside its own
episode. Sampling is uniform over all stored transitions and fully vectorised (one ``searchsorted`` to find the
episode of each draw, one fancy-index gather per array), so a batch costs microseconds per transition.

The ring is allocated on the first insert with ``np.empty``: pages are only touched when written, so a large
capacity costs memory only once it is filled.
"""

from __future__ import annotations

import threading
from collections import deque

import numpy as np

from wildwalk.replay.store import validate_episode
from wildwalk.types import Batch, Episode


class ReplayBuffer:
    """FIFO-by-episode replay of at most ``capacity_steps`` stored observations (≈ transitions).

    Thread-safe: actors may insert while the learner samples.
    """

    def __init__(self, capacity_steps: int, n_step: int = 5, discount: float = 0.99, seed: int = 0):
        if capacity_steps < 2:
            raise ValueError(f"capacity_steps must be ≥ 2, got {capacity_steps}")
        if n_step < 1:
            raise ValueError(f"n_step must be ≥ 1, got {n_step}")
        self.capacity = int(capacity_steps)
        self.n_step = int(n_step)
        self.discount = float(discount)
        self._rng = np.random.default_rng(seed)
        self._lock = threading.Lock()
        self._obs: dict[str, np.ndarray] | None = None
        self._act: np.ndarray | None = None
        self._rew = np.zeros(self.capacity, np.float32)
        self._disc = np.zeros(self.capacity, np.float32)
        self._episodes: deque[tuple[int, int]] = deque()  # (start slot, T) oldest first
        self._used = 0  # slots occupied: Σ (T + 1)
        self._num_steps = 0  # transitions stored: Σ T
        self.total_steps_inserted = 0
        self.total_episodes_inserted = 0
        self._index_cache: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        # γ^i for i ≤ n, reused by every sample.
        self._gammas = self.discount ** np.arange(self.n_step + 1, dtype=np.float64)

    # ---------------------------------------------------------------- inserting
    @property
    def num_steps(self) -> int:
        """Transitions currently held in memory."""
        return self._num_steps

    @property
    def num_episodes(self) -> int:
        return len(self._episodes)

    def _allocate(self, episode: Episode) -> None:
        self._obs = {
            k: np.empty((self.capacity,) + v.shape[1:], v.dtype) for k, v in episode.observations.items()
        }
        self._act = np.zeros((self.capacity, episode.actions.shape[1]), np.float32)

    def insert(self, episode: Episode) -> None:
        """Add a whole episode, evicting the oldest whole episodes to make room.

        An episode longer than the ring keeps only its last ``capacity - 1`` steps.
        """
        validate_episode(episode)
        t_len = len(episode)
        if t_len == 0:
            return
        obs, act, rew, disc = episode.observations, episode.actions, episode.rewards, episode.discounts
        if t_len + 1 > self.capacity:
            cut = t_len + 1 - self.capacity
            obs = {k: v[cut:] for k, v in obs.items()}
            act, rew, disc = act[cut:], rew[cut:], disc[cut:]
            t_len -= cut
        with self._lock:
            if self._obs is None:
                self._allocate(episode)
            elif set(obs) != set(self._obs):
                raise ValueError(f"observation keys {sorted(obs)} differ from replay's {sorted(self._obs)}")
            while self._used + t_len + 1 > self.capacity:
                _, old_t = self._episodes.popleft()
                self._used -= old_t + 1
                self._num_steps -= old_t
            start = (self._episodes[-1][0] + self._episodes[-1][1] + 1) % self.capacity if self._episodes else 0
            slots = (start + np.arange(t_len + 1)) % self.capacity
            for k, v in obs.items():
                self._obs[k][slots] = v
            self._act[slots[:-1]] = act
            self._rew[slots[:-1]] = rew
            self._disc[slots[:-1]] = disc
            self._episodes.append((start, t_len))
            self._used += t_len + 1
            self._num_steps += t_len
            self.total_steps_inserted += int(episode.actions.shape[0])
            self.total_episodes_inserted += 1
            self._index_cache = None

    def rng_state(self) -> dict:
        """The sampler's random state (JSON-serialisable), for checkpoints."""
        return self._rng.bit_generator.state

    def set_rng_state(self, state: dict) -> None:
        self._rng.bit_generator.state = state

    # ---------------------------------------------------------------- sampling
    def _index(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(episode starts, episode lengths, cumulative lengths) — rebuilt only after an insert."""
        if self._index_cache is None:
            starts = np.fromiter((s for s, _ in self._episodes), np.int64, len(self._episodes))
            lengths = np.fromiter((t for _, t in self._episodes), np.int64, len(self._episodes))
            self._index_cache = (starts, lengths, np.cumsum(lengths))
        return self._index_cache

    def sample(self, batch_size: int, terminal_reward: float = 0.0) -> Batch:
        """``batch_size`` transitions drawn uniformly (with replacement) from all stored transitions.

        ``terminal_reward`` is added to the reward of every terminating step (discount 0) as it is drawn — the
        stored rewards are not changed — so that a schedule of what a termination costs (``train.fall_penalty_ramp``)
        applies to every transition in the replay alike, old and new, exactly as if it had been paid when collected.

        For a draw at step t of an episode of length T, k = min(n, T − t) and
          reward   = Σ_{i<k} γ^i (Π_{j<i} d_{t+j}) r_{t+i}
          discount = γ^k Π_{i<k} d_{t+i}
          next_observation = o_{t+k}
        Discounts are 0 only at a termination, which ends its episode, so the inner product is 1 wherever a
        reward is summed and this equals the ``Batch`` docstring; it is written out so a zero never leaks past.
        """
        with self._lock:
            if self._num_steps == 0:
                raise ValueError("cannot sample from an empty replay buffer")
            starts, lengths, cum = self._index()
            u = self._rng.integers(0, self._num_steps, size=batch_size)
            ep = np.searchsorted(cum, u, side="right")
            t = u - (cum[ep] - lengths[ep])
            k = np.minimum(self.n_step, lengths[ep] - t)  # (B,) 1..n
            base = starts[ep] + t  # unwrapped slot of o_t
            offsets = np.arange(self.n_step)
            window = (base[:, None] + offsets[None, :]) % self.capacity  # (B, n)
            inside = offsets[None, :] < k[:, None]
            r = np.where(inside, self._rew[window], 0.0).astype(np.float64)
            d = np.where(inside, self._disc[window], 1.0).astype(np.float64)
            if terminal_reward:
                r += terminal_reward * (d == 0.0)
            survive = np.cumprod(np.concatenate([np.ones((batch_size, 1)), d[:, :-1]], axis=1), axis=1)
            reward = np.sum(self._gammas[None, : self.n_step] * survive * r, axis=1)
            discount = self._gammas[k] * np.prod(d, axis=1)
            now = base % self.capacity
            nxt = (base + k) % self.capacity
            observation = {key: v[now] for key, v in self._obs.items()}
            next_observation = {key: v[nxt] for key, v in self._obs.items()}
            action = self._act[now]
        return Batch(
            observation=observation,
            action=action,
            reward=reward.astype(np.float32),
            discount=discount.astype(np.float32),
            next_observation=next_observation,
        )
