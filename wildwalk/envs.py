"""The environment names a run can train on, and the Gymnasium adapter behind ``gym:ENV_ID``.

``"op3-court"`` is the simulated OP3 in its walled court (``wildwalk/OP3Court-v0``). ``"gym:ENV_ID"`` is any
Gymnasium environment with a Box observation and a Box action space (used for fast tests and sanity checks): its
actions are rescaled to [-1, 1] — the range every wildwalk policy acts in — and its observation is wrapped as
``{"proprio": obs}`` so that networks, replay and storage keep one dict-of-arrays code path.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np

from wildwalk.errors import ConfigError

OP3_COURT = "op3-court"
GYM_PREFIX = "gym:"


class DictObservation(gymnasium.ObservationWrapper):
    """Box observation → ``{"proprio": float32 obs}``."""

    def __init__(self, env: gymnasium.Env):
        super().__init__(env)
        box = env.observation_space
        self.observation_space = gymnasium.spaces.Dict(
            {"proprio": gymnasium.spaces.Box(box.low.astype(np.float32), box.high.astype(np.float32), dtype=np.float32)}
        )

    def observation(self, observation):
        return {"proprio": np.asarray(observation, np.float32)}


def validate_env_name(name: str) -> None:
    if name == OP3_COURT or (name.startswith(GYM_PREFIX) and len(name) > len(GYM_PREFIX)):
        return
    raise ConfigError("env", name, f"'{OP3_COURT}' or 'gym:ENV_ID' (e.g. gym:Pendulum-v1)")


def make_gym_env(name: str, seed: int | None = None, **kwargs: Any) -> gymnasium.Env:
    """The Gymnasium environment of ``name`` = ``gym:ENV_ID``, actions rescaled to [-1, 1] and the observation as
    ``{"proprio": obs}``. (Every env of a run, this one included, is built by :func:`wildwalk.builders.build_env`.)"""
    validate_env_name(name)
    if not name.startswith(GYM_PREFIX):
        raise ConfigError("env", name, "'gym:ENV_ID' (the OP3 court is built by wildwalk.builders.build_env)")
    env_id = name[len(GYM_PREFIX):]
    try:
        env = gymnasium.make(env_id, **kwargs)
    except gymnasium.error.Error as exc:
        raise ConfigError("env", name, f"an installed Gymnasium environment id ({exc})") from exc
    if not isinstance(env.action_space, gymnasium.spaces.Box):
        raise ConfigError("env", name, "an environment with a continuous (Box) action space")
    if not isinstance(env.observation_space, gymnasium.spaces.Box):
        raise ConfigError("env", name, "an environment with a Box observation space")
    box = env.action_space
    env = gymnasium.wrappers.RescaleAction(
        env, np.full(box.shape, -1, box.dtype), np.full(box.shape, 1, box.dtype)
    )
    env = DictObservation(env)
    if seed is not None:
        env.action_space.seed(seed)
    return env
