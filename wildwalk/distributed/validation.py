"""The learner's check on an episode from outside: does it fit this run's spaces, and is it finite?

Why here and not only in the robot: a robot runs other code (an old version, a broken driver) and its episode goes
straight into replay and then into a gradient; one wrong-shaped or NaN episode can poison the learner for
everyone. ``validate_episode`` (replay) checks that the arrays agree with each other; this checks that they agree
with the run — keys, per-step shapes, dtypes, action size, length — and that every value is in range and the info
fields the learner reads have the types it reads them as (a string where a number belongs would otherwise fail
only after the episode was stored).

An episode the robot itself flagged ``info.invalid`` (a sensor fault ended it: see :class:`wildwalk.actor.Actor`)
may hold the non-finite frame that ended it; it is accepted so that nothing collected is lost, and the runner
stores it without ever inserting it into replay.
"""

from __future__ import annotations

import dataclasses
import json
import math
from typing import Any

import gymnasium
import numpy as np

from wildwalk.replay.store import check_finite, validate_episode
from wildwalk.types import Episode

# Bounds on what an episode from outside may hold, defined once. Actions are the policy's, in the action space
# (every wildwalk action space is [-1, 1]: the task's scaler or RescaleAction maps it to the robot); rewards and
# float observations are sensor-derived and far inside these bounds, which only stop values that would overflow or
# swamp a gradient (a reward of 1e30 is no reward a task computes).
MAX_ABS_REWARD = 1e3
MAX_ABS_OBSERVATION = 1e6
MAX_TEXT = 256  # characters of any text an episode's info carries (ids, location, fault)
MAX_INFO_BYTES = 64 << 10  # the info JSON as a whole
# Info keys the learner reads (metrics rows), with the types they must have.
_INFO_TYPES: dict[str, tuple[type, ...]] = {
    "episode_id": (str,), "actor": (str, int), "robot": (str,), "location": (str, type(None)), "fault": (str, type(None)),
    "policy_version": (int,), "terminated": (bool,), "truncated": (bool,), "invalid": (bool,), "eval": (bool,),
    "deterministic": (bool,), "final_info": (dict,), "step_info_mean": (dict,), "reset_info": (dict,),
}
_SCALAR_MAPS = ("final_info", "step_info_mean", "reset_info")  # name -> finite number or bool, nothing else


class EpisodeRejected(ValueError):
    """The episode does not fit this run; the message names the field and says how."""


def max_episode_steps(config) -> int:
    """The longest episode the run's env can produce: the OP3 task's limit, a Gymnasium env's registered
    ``max_episode_steps``, or (an env without one) the whole run's step target."""
    t = config.train
    if t.env == "op3-court":
        return int(config.task.max_episode_steps)
    env_id = t.env.removeprefix("gym:")
    try:
        limit = gymnasium.spec(env_id).max_episode_steps
    except gymnasium.error.Error:
        limit = None
    return int(limit) if limit else int(t.steps)


def check_info(info: Any) -> None:
    """Raise :class:`EpisodeRejected` unless ``info`` is a small JSON object whose fields the learner reads have
    the right types, whose texts are bounded and whose numbers are finite."""
    if not isinstance(info, dict):
        raise EpisodeRejected(f"info must be a JSON object, got {type(info).__name__}")
    try:
        size = len(json.dumps(info, allow_nan=False))
    except (TypeError, ValueError) as exc:
        raise EpisodeRejected(f"info is not finite JSON ({exc})") from None
    if size > MAX_INFO_BYTES:
        raise EpisodeRejected(f"info is {size:,} bytes of JSON, over the limit of {MAX_INFO_BYTES:,}")
    for key, types in _INFO_TYPES.items():
        if key not in info:
            continue
        value = info[key]
        if not isinstance(value, types) or (bool not in types and isinstance(value, bool)):
            raise EpisodeRejected(f"info.{key} must be {' or '.join(t.__name__ for t in types)}, "
                                  f"got {type(value).__name__}")
        if isinstance(value, str) and len(value) > MAX_TEXT:
            raise EpisodeRejected(f"info.{key} is {len(value):,} characters, over the limit of {MAX_TEXT}")
    for key in _SCALAR_MAPS:
        for name, value in info.get(key, {}).items():
            if len(name) > MAX_TEXT or not isinstance(value, int | float):
                raise EpisodeRejected(f"info.{key}[{name[:40]!r}] must be a number or a boolean, "
                                      f"got {type(value).__name__}")


@dataclasses.dataclass(frozen=True)
class EpisodeSpec:
    observations: dict[str, tuple[tuple[int, ...], str]]  # key -> (per-step shape, dtype name)
    action_dim: int
    action_low: float = -1.0
    action_high: float = 1.0
    max_steps: int | None = None  # None: no run-level limit (a bare episode store)

    @classmethod
    def from_spaces(cls, observation_space: gymnasium.spaces.Dict, action_space: gymnasium.spaces.Box,
                    max_steps: int | None = None) -> "EpisodeSpec":
        obs = {k: (tuple(int(n) for n in s.shape), np.dtype(s.dtype).name) for k, s in observation_space.spaces.items()}
        low, high = float(np.min(action_space.low)), float(np.max(action_space.high))
        if not (math.isfinite(low) and math.isfinite(high)):
            low, high = -1.0, 1.0
        return cls(obs, int(np.prod(action_space.shape)), low, high, max_steps)

    @classmethod
    def for_run(cls, config, observation_space: gymnasium.spaces.Dict,
                action_space: gymnasium.spaces.Box) -> "EpisodeSpec":
        """This run's spec: its spaces, and no episode longer than its env can produce."""
        return cls.from_spaces(observation_space, action_space, max_steps=max_episode_steps(config))

    def check(self, episode: Episode) -> None:
        """Raise :class:`EpisodeRejected` naming the first field that does not fit."""
        check_info(episode.info)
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
        if self.max_steps is not None and len(episode) > self.max_steps:
            raise EpisodeRejected(f"episode length {len(episode):,} steps is over this run's limit of "
                                  f"{self.max_steps:,} (its env's longest episode)")
        if episode.info.get("invalid", False):
            return  # flagged by the robot: stored, never trained on
        try:
            check_finite(episode)
        except ValueError as exc:
            raise EpisodeRejected(str(exc)) from None
        actions = episode.actions
        if np.any(actions < self.action_low) or np.any(actions > self.action_high):
            raise EpisodeRejected(f"actions must lie in [{self.action_low:g}, {self.action_high:g}], got values in "
                                  f"[{float(np.min(actions)):g}, {float(np.max(actions)):g}]")
        if np.any(np.abs(episode.rewards) > MAX_ABS_REWARD):
            raise EpisodeRejected(f"rewards must lie in [-{MAX_ABS_REWARD:g}, {MAX_ABS_REWARD:g}], got "
                                  f"{float(np.max(np.abs(episode.rewards))):g}")
        for key, value in episode.observations.items():
            if value.dtype.kind == "f" and np.any(np.abs(value) > MAX_ABS_OBSERVATION):
                raise EpisodeRejected(f"observation {key!r} holds values beyond ±{MAX_ABS_OBSERVATION:g}")
        if np.any((episode.discounts != 0) & (episode.discounts != 1)):
            raise EpisodeRejected("discounts must be 0 (termination) or 1")
