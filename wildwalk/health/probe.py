"""Small excitation episodes from a simulated robot: noise about walk-ready through the real task and actor.

Why: health thresholds, tests and calibration need episodes of robots whose faults are known. These are made the
way any training episode is (``OP3CourtEnv`` + :class:`~wildwalk.actor.Actor`, the same info record), with a
policy that needs no learner: independent Gaussian actions about walk-ready (action 0), smoothed by the task's
action filter. At ``std`` 0.08 the simulated robot keeps its feet (300-step episodes end by truncation) while
every joint moves by a few centiradians — enough excitation to fit each servo.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np

from wildwalk.types import Episode

PROBE_STD = 0.08


class NoisePolicy:
    """The actor's Policy protocol: N(0, std) actions, clipped to [-1, 1]; no weights."""

    def __init__(self, std: float = PROBE_STD):
        self.std = float(std)

    def update(self, version: int, params: Any) -> None:  # noqa: ARG002 — no weights
        return None

    def act(self, obs, rng, deterministic: bool = False) -> np.ndarray:  # noqa: ARG002
        return np.clip(rng.normal(0.0, self.std, 20), -1.0, 1.0).astype(np.float32)


def probe_episodes(context: str = "nominal", episodes: int = 4, steps: int = 300, seed: int = 0,
                   robot: str | None = None, std: float = PROBE_STD, location: str = "lab",
                   sim_options: dict[str, Any] | None = None) -> Iterator[Episode]:
    """``episodes`` probe episodes of at most ``steps`` steps from one simulated robot of ``context`` (teleport
    resets), each with ``info["robot"] = robot`` (default: the context's name) as the gateway records it."""
    from wildwalk.actor import Actor
    from wildwalk.task.env import OP3CourtEnv

    name = robot or context
    env = OP3CourtEnv(agent="blind", context=context, location=location, seed=seed, reset_mode="teleport",
                      sim_options=dict(sim_options or {}))
    try:
        actor = Actor(env, NoisePolicy(std), None, actor_id=name, seed=seed, location=location,
                      max_episode_steps=steps)
        for _ in range(episodes):
            episode = actor.run_episode()
            episode.info["robot"] = name
            yield episode
    finally:
        env.close()
