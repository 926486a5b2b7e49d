"""Data that crosses module boundaries: episodes (actor → replay → disk) and batches (replay → learner).

Observations are always a dict of arrays, even for a plain Box environment (key ``"proprio"``), so that the
networks, replay and storage have one code path.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import numpy as np


# The step ``info`` key under which an env reports per-step arrays for the episode file ({name: 1-D array}): the actor
# stacks each into ``Episode.extras[name]``.
STEP_ARRAYS = "step_arrays"


@dataclasses.dataclass
class Episode:
    """One whole episode, the unit the actor hands to replay at its end (the paper's protocol).

    With T steps taken:
      observations[k]: (T + 1, ...) — o_0 ... o_T (the last one is the observation after the final step)
      actions:         (T, A) float32 — the policy's actions a_t in [-1, 1] (before scaling and filtering)
      rewards:         (T,) float32 — r_t received after a_t
      discounts:       (T,) float32 — 0 where the step ended the episode by termination (a fall),
                        1 otherwise (including truncation at the step limit: bootstrap through it)
      info:            JSON-serialisable metadata: episode_id, actor, location, agent, policy_version, …
      extras[k]:       (T, ...) — per-step numbers kept with the episode but never observed by the agent, e.g.
                        ``reward_inputs`` (what the reward was computed from, :mod:`wildwalk.task.relabel`); an
                        env reports them in ``info[STEP_ARRAYS]``. Files written before extras existed have none.
    """

    observations: dict[str, np.ndarray]
    actions: np.ndarray
    rewards: np.ndarray
    discounts: np.ndarray
    info: dict[str, Any] = dataclasses.field(default_factory=dict)
    extras: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.actions.shape[0])


class Batch(NamedTuple):
    """n-step transitions sampled from replay, ready for a learner step.

    reward is the n-step discounted sum  Σ_{i<k} γ^i r_{t+i}  (k ≤ n, shorter at an episode end), and
    discount is  γ^k · Π_{i<k} d_{t+i}  — the factor on the bootstrap value at next_observation = o_{t+k}.
    """

    observation: dict[str, np.ndarray]  # (B, ...)
    action: np.ndarray  # (B, A)
    reward: np.ndarray  # (B,)
    discount: np.ndarray  # (B,)
    next_observation: dict[str, np.ndarray]  # (B, ...)
