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


@dataclasses.dataclass(frozen=True)
class MirrorSpec:
    """How to reflect one transition of an environment left-to-right, as plain arrays (no JAX, no simulator).

    A task whose robot and reward are mirror-symmetric gets, for every transition (o, a, r, o'), a second valid one
    (M o, M a, r, M o') for free; a learner trained on both needs half the data to learn what both sides of the body
    should do (wildwalk.task.mirror builds this for the OP3; wildwalk.agents.dmpo.augment applies it).

    ``vectors``: per flat observation key, (index, sign) with x' = sign · x[..., index].
    ``images``: the image keys, flipped along their width axis (``(..., H, W, C)``).
    ``action_*``: actions are affine-per-half maps of joint targets (0 ↦ ``action_center``, ±1 ↦ the range ends);
    the mirrored action is the one that commands the mirrored targets t' = action_sign · t[action_index]."""

    vectors: tuple[tuple[str, np.ndarray, np.ndarray], ...]
    images: tuple[str, ...]
    action_index: np.ndarray
    action_sign: np.ndarray
    action_lower: np.ndarray
    action_upper: np.ndarray
    action_center: np.ndarray

    def key(self) -> tuple:
        """Hashable and equal for equal specs (to share compiled learner steps)."""
        arrays = lambda *xs: tuple(tuple(np.asarray(x).tolist()) for x in xs)  # noqa: E731
        return (tuple((k, *arrays(i, s)) for k, i, s in self.vectors), self.images,
                arrays(self.action_index, self.action_sign, self.action_lower, self.action_upper, self.action_center))
