"""Batches drawn from two replays at a fixed ratio: this run's own episodes and the episodes of earlier runs.

Why a fixed share per batch and not one replay holding both: RLPD (Ball et al., ICML 2023, "Efficient Online
Reinforcement Learning with Offline Data") samples every batch half from the prior data and half from the online
data ("symmetric sampling"). Pooled, the new run's first thousand steps would be a vanishing share of a large
prior set, and what the current policy does would hardly enter a gradient; kept apart, the share is a setting
(``replay.prior_fraction``) whatever the sizes. Two replays also keep the prior data read-only in a plain sense:
this run's episodes are inserted into its own replay only, never into the prior one.
"""

from __future__ import annotations

import numpy as np

from wildwalk.replay.buffer import ReplayBuffer
from wildwalk.types import Batch


def prior_share(batch_size: int, fraction: float) -> int:
    """How many of ``batch_size`` transitions come from the prior replay: ``round(fraction · B)``, but at least one
    from each replay when the batch has room for both."""
    k = int(round(fraction * batch_size))
    return min(max(k, 1), batch_size - 1) if batch_size >= 2 else k


def concatenate(batches: list[Batch]) -> Batch:
    """One batch holding the transitions of ``batches`` in order (same observation keys in each)."""
    def join(parts):
        return np.concatenate(parts, axis=0)

    first = batches[0]
    return Batch(
        observation={k: join([b.observation[k] for b in batches]) for k in first.observation},
        action=join([b.action for b in batches]),
        reward=join([b.reward for b in batches]),
        discount=join([b.discount for b in batches]),
        next_observation={k: join([b.next_observation[k] for b in batches]) for k in first.next_observation},
    )


class MixedSampler:
    """``sample(B)``: ``B − k`` transitions from ``own`` then ``k`` = :func:`prior_share` from ``prior``.

    ``num_steps`` is the own replay's: the learner starts and waits on this run's data, as without prior data."""

    def __init__(self, own: ReplayBuffer, prior: ReplayBuffer, fraction: float):
        if not 0 < fraction < 1:
            raise ValueError(f"fraction must be in (0, 1), got {fraction}")
        if prior.num_steps == 0:
            raise ValueError("the prior replay is empty")
        self.own, self.prior, self.fraction = own, prior, float(fraction)

    @property
    def num_steps(self) -> int:
        return self.own.num_steps

    def sample(self, batch_size: int, terminal_reward: float = 0.0) -> Batch:
        k = prior_share(batch_size, self.fraction)
        return concatenate([self.own.sample(batch_size - k, terminal_reward),
                            self.prior.sample(k, terminal_reward)])
