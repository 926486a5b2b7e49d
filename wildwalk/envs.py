"""One factory for every environment a run can train on, so the runner, eval and tests share one code path.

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


def make_env(
    name: str = OP3_COURT,
    agent: str = "vision",
    seed: int | None = None,
    location: str | None = None,
    context: str | None = None,
    **kwargs: Any,
) -> gymnasium.Env:
    """The environment ``name``; ``agent``, ``location`` and ``context`` apply to the OP3 court only."""
    validate_env_name(name)
    if name == OP3_COURT:
        import wildwalk  # noqa: F401  (registers wildwalk/OP3Court-v0)

        options = {"agent": agent, **kwargs}
        if location is not None:
            options["location"] = location
        if context is not None:
            options["context"] = context
        env = gymnasium.make("wildwalk/OP3Court-v0", **options)
    else:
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


def is_op3(name: str) -> bool:
    return name == OP3_COURT
