"""The learner's check on an episode from outside: does it fit this run's spaces, and is it finite?

Why here and not only in the robot: a robot runs other code (an old version, a broken driver) and its episode goes
straight into replay and then into a gradient; one wrong-shaped or NaN episode can poison the learner for
everyone. ``validate_episode`` (replay) checks that the arrays agree with each other; this checks that they agree
with the run — keys, per-step shapes, dtypes, action size — and that every float is finite.

An episode the robot itself flagged ``info.invalid`` (a sensor fault ended it: see :class:`wildwalk.actor.Actor`)
may hold the non-finite frame that ended it; it is accepted so that nothing collected is lost, and the runner
stores it without ever inserting it into replay.
"""

from __future__ import annotations

import dataclasses

import gymnasium
import numpy as np

from wildwalk.replay.store import validate_episode
from wildwalk.types import Episode


class EpisodeRejected(ValueError):
    """The episode does not fit this run; the message says how."""


@dataclasses.dataclass(frozen=True)
class EpisodeSpec:
    observations: dict[str, tuple[tuple[int, ...], str]]  # key -> (per-step shape, dtype name)
    action_dim: int

    @classmethod
    def from_spaces(cls, observation_space: gymnasium.spaces.Dict, action_space: gymnasium.spaces.Box) -> "EpisodeSpec":
        obs = {k: (tuple(int(n) for n in s.shape), np.dtype(s.dtype).name) for k, s in observation_space.spaces.items()}
        return cls(obs, int(np.prod(action_space.shape)))

    def check(self, episode: Episode) -> None:
        """Raise :class:`EpisodeRejected` naming the first field that does not fit."""
        try:
            validate_episode(episode)
        except ValueError as exc:
            raise EpisodeRejected(f"inconsistent episode: {exc}") from None
        if set(episode.observations) != set(self.observations):
            raise EpisodeRejected(f"observation keys {sorted(episode.observations)} differ from this run's "
                                  f"{sorted(self.observations)}")
        for key, (shape, dtype) in self.observations.items():
            value = episode.observations[key]
            if tuple(value.shape[1:]) != shape:
                raise EpisodeRejected(f"observation {key!r} has per-step shape {tuple(value.shape[1:])}, "
                                      f"this run expects {shape}")
            if value.dtype.name != dtype:
                raise EpisodeRejected(f"observation {key!r} has dtype {value.dtype.name}, this run expects {dtype}")
        if episode.actions.shape[1] != self.action_dim:
            raise EpisodeRejected(f"actions have {episode.actions.shape[1]} dimensions, this run expects "
                                  f"{self.action_dim}")
        if len(episode) == 0:
            raise EpisodeRejected("episode has no steps")
        if episode.info.get("invalid", False):
            return  # flagged by the robot: stored, never trained on
        arrays = {"actions": episode.actions, "rewards": episode.rewards, "discounts": episode.discounts,
                  **{f"observation {k!r}": v for k, v in episode.observations.items()}}
        for name, value in arrays.items():
            if value.dtype.kind == "f" and not np.all(np.isfinite(value)):
                raise EpisodeRejected(f"{name} holds non-finite values (NaN or inf); an episode ended by a sensor "
                                      "fault must carry info.invalid=true")
        if np.any((episode.discounts != 0) & (episode.discounts != 1)):
            raise EpisodeRejected("discounts must be 0 (termination) or 1")
