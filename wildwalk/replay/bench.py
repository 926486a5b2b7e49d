"""Replay throughput: episode inserts and n-step batch samples per second, on OP3-shaped episodes.

Episodes are shaped like the OP3 court's (262 proprioceptive numbers, and for ``vision`` two 64×64 RGB frames per
step) so the figure says what the learner will see, not what a toy array costs.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from wildwalk.replay.buffer import ReplayBuffer
from wildwalk.types import Episode

PROPRIO_DIM, ACTION_DIM = 262, 20


def synthetic_episode(length: int, rng: np.random.Generator, vision: bool) -> Episode:
    obs = {"proprio": rng.standard_normal((length + 1, PROPRIO_DIM)).astype(np.float32)}
    if vision:
        obs["pixels"] = rng.integers(0, 256, (length + 1, 2, 64, 64, 3), dtype=np.uint8)
    return Episode(
        observations=obs,
        actions=rng.uniform(-1, 1, (length, ACTION_DIM)).astype(np.float32),
        rewards=rng.standard_normal(length).astype(np.float32),
        discounts=np.ones(length, np.float32),
    )


def replay_rates(vision: bool = True, episodes: int = 50, length: int = 200, batch_size: int = 32,
                 sample_seconds: float = 2.0, runs: int = 3) -> dict:
    """Median episodes/s and steps/s inserted, and batches/s and transitions/s sampled (batch ``batch_size``)."""
    rng = np.random.default_rng(0)
    pool = [synthetic_episode(length, rng, vision) for _ in range(8)]
    insert_rates, sample_rates = [], []
    for _ in range(runs):
        buffer = ReplayBuffer(capacity_steps=episodes * (length + 1), n_step=5, discount=0.99, seed=0)
        start = time.perf_counter()
        for i in range(episodes):
            buffer.insert(pool[i % len(pool)])
        insert_rates.append(episodes / (time.perf_counter() - start))
        n, start = 0, time.perf_counter()
        while time.perf_counter() - start < sample_seconds:
            buffer.sample(batch_size)
            n += 1
        sample_rates.append(n / (time.perf_counter() - start))
    inserts = statistics.median(insert_rates)
    samples = statistics.median(sample_rates)
    return {
        "replay_inserts_per_s": inserts,  # episodes per second
        "replay_insert_steps_per_s": inserts * length,
        "replay_samples_per_s": samples,  # batches per second
        "replay_sampled_transitions_per_s": samples * batch_size,
        "replay_batch_size": batch_size,
        "replay_episode_length": length,
    }
