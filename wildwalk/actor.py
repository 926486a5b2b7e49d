"""The actor loop: one robot (or simulated env), the latest policy, whole episodes out.

The actor knows three narrow things and nothing of the learner's internals:
  * a *weights source* — anything with ``get_weights() -> (version, params)``, asked once at the start of every
    episode (the paper's protocol: the policy never changes mid-episode);
  * a *policy* — ``update(version, params)`` and ``act(obs, rng, deterministic) -> action in [-1, 1]``;
  * an *episode sink* — a callable that receives each finished :class:`~wildwalk.types.Episode` (in the inline
    runner: write to disk, then insert into replay; in the distributed mode: send to the replay service).

Exploration randomness: the policy draws its noise from the actor's own ``np.random.Generator`` (seeded by the
actor's seed), passed as ``rng`` on every step — reproducible per actor, and no JAX key handling on the robot's
20 Hz loop. With coloured or scaled noise (:class:`~wildwalk.exploration.Exploration`) the actor passes a
:class:`~wildwalk.exploration.ColoredNoise` drawn from that generator instead: correlated across the episode's
steps, and ``scale`` times the policy's σ.
"""

from __future__ import annotations

import itertools
import threading
import time
import uuid
from collections.abc import Callable, Mapping
from typing import Any, Protocol

import numpy as np

from wildwalk.exploration import Exploration
from wildwalk.types import STEP_ARRAYS, Episode


class WeightsSource(Protocol):
    def get_weights(self) -> tuple[int, Any]: ...


class Policy(Protocol):
    def update(self, version: int, params: Any) -> None: ...

    def act(self, obs: Mapping[str, np.ndarray], rng: Any, deterministic: bool = False) -> np.ndarray: ...


def _scalar(value: Any) -> float | None:
    """A per-step info value as a float, if it is a numeric or boolean scalar (metrics); else None."""
    if isinstance(value, (bool, int, float, np.bool_, np.integer, np.floating)):
        return float(value)
    if isinstance(value, np.ndarray) and value.shape == () and value.dtype.kind in "biuf":
        return float(value)
    return None


def _scalars(info: Mapping[str, Any]) -> dict[str, float]:
    """The numeric scalars of a step's ``info``, nested dicts flattened one level as ``outer.inner``
    (e.g. the OP3 court's privileged ``eval.forward_speed``, ``reward_terms.upright``)."""
    out = {}
    for key, value in info.items():
        if isinstance(value, Mapping):
            for inner, v in value.items():
                x = _scalar(v)
                if x is not None:
                    out[f"{key}.{inner}"] = x
        else:
            x = _scalar(value)
            if x is not None:
                out[key] = x
    return out


def _copy(obs: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """An env may reuse its observation buffers between steps: keep our own copy of each."""
    return {k: np.array(v) for k, v in obs.items()}


def _finite(obs: Mapping[str, np.ndarray]) -> bool:
    return all(np.all(np.isfinite(v)) for v in obs.values() if np.asarray(v).dtype.kind == "f")


class Actor:
    """Runs episodes on ``env`` with ``policy``, refreshing weights from ``weights_source`` before each one."""

    def __init__(
        self,
        env,
        policy: Policy,
        weights_source: WeightsSource | None,
        actor_id: int | str = 0,
        seed: int = 0,
        location: str | None = None,
        max_episode_steps: int | None = None,
        exploration: Exploration = Exploration(),
    ):
        self.env = env
        self.policy = policy
        self.weights_source = weights_source
        self.actor_id = actor_id
        self.location = location
        self.max_episode_steps = max_episode_steps
        self._np_rng = np.random.default_rng(seed)
        self._exploration = exploration
        # exploration noise: the generator itself (white, the paper's), or coloured/scaled (wildwalk.exploration)
        source = exploration.source(int(np.prod(env.action_space.shape)), self._np_rng)
        self._noise = None if source is self._np_rng else source
        self._seed = seed
        self._count = itertools.count()
        self.policy_version = -1

    def _refresh_weights(self) -> None:
        if self.weights_source is None:
            return
        version, params = self.weights_source.get_weights()
        if version != self.policy_version:
            self.policy.update(version, params)
            self.policy_version = int(version)

    def run_episode(self, deterministic: bool = False, stop: threading.Event | None = None) -> Episode:
        """One whole episode. Discount 0 on termination, 1 on truncation; a non-finite observation ends the
        episode early and sets ``info["invalid"]`` so that it is stored but never trained on. If ``stop`` is set
        mid-episode the episode is truncated there and still returned: what was collected is kept."""
        self._refresh_weights()
        index = next(self._count)
        # seed the env once (its own RNG then continues); later resets draw from that stream
        obs, info = self.env.reset(seed=int(self._np_rng.integers(2**31)) if index == 0 else None)
        reset_info = _scalars(info)  # e.g. the stand-up report of a reset-free env
        observations = [_copy(obs)]
        actions, rewards, discounts = [], [], []
        step_arrays: dict[str, list[np.ndarray]] = {}  # what the env reports for the file (e.g. reward inputs)
        sums: dict[str, float] = {}
        counts: dict[str, int] = {}
        last_info: dict = dict(info)
        invalid = not _finite(obs)
        fault = None
        terminated = truncated = False
        start = time.time()
        noise = self._np_rng
        if self._noise is not None and not deterministic:
            self._noise.new_episode()
            noise = self._noise
        while not invalid and not (terminated or truncated):
            if noise is self._noise:  # how much noise this step, from what the robot reported last (Exploration.gain)
                self._noise.gain = self._exploration.gain(last_info)
            action = np.asarray(self.policy.act(obs, noise, deterministic), np.float32)
            obs, reward, terminated, truncated, info = self.env.step(action)
            actions.append(action)
            rewards.append(float(reward))
            discounts.append(0.0 if terminated else 1.0)
            observations.append(_copy(obs))
            for key, value in (info.get(STEP_ARRAYS) or {}).items():
                step_arrays.setdefault(key, []).append(np.array(value))
            last_info = info
            for key, v in _scalars(info).items():
                sums[key] = sums.get(key, 0.0) + v
                counts[key] = counts.get(key, 0) + 1
            if info.get("sensor_fault"):  # the env flagged a NaN / frozen sensor stream
                invalid, fault = True, str(info["sensor_fault"])
            elif not (_finite(obs) and np.isfinite(reward)):
                invalid, fault = True, "non-finite observation or reward"
            if self.max_episode_steps is not None and len(actions) >= self.max_episode_steps:
                truncated = True
            if stop is not None and stop.is_set():
                truncated = True
        episode_info: dict[str, Any] = {
            "episode_id": f"{self.actor_id}-{index:07d}-{uuid.uuid4().hex[:8]}",
            "actor": self.actor_id,
            "policy_version": self.policy_version,
            "location": self.location,
            "deterministic": bool(deterministic),
            "terminated": bool(terminated),
            "truncated": bool(truncated),
            "invalid": bool(invalid),
            "fault": fault,
            "episode_return": float(np.sum(rewards)),
            "wall_time_start": start,
            "wall_time_end": time.time(),
            # per-step scalar info the env reports (e.g. privileged eval metrics), averaged over the episode,
            # and the last step's scalar info (e.g. experiment time, a fall flag)
            "step_info_mean": {k: sums[k] / counts[k] for k in sums},
            "final_info": _scalars(last_info),
            "reset_info": reset_info,
        }
        return Episode(
            observations={k: np.stack([o[k] for o in observations]) for k in observations[0]},
            actions=np.stack(actions).astype(np.float32) if actions else np.zeros((0, self._action_dim()), np.float32),
            rewards=np.asarray(rewards, np.float32),
            discounts=np.asarray(discounts, np.float32),
            info=episode_info,
            # kept only when the env reported them on every step (an array with gaps would misalign with the steps)
            extras={k: np.stack(v) for k, v in step_arrays.items() if len(v) == len(actions)},
        )

    def _action_dim(self) -> int:
        return int(np.prod(self.env.action_space.shape))

    def run(
        self,
        sink: Callable[[Episode], None],
        stop: threading.Event,
        before_episode: Callable[[], bool] | None = None,
        max_episodes: int | None = None,
    ) -> int:
        """Run episodes into ``sink`` until ``stop`` is set (checked between episodes) or ``before_episode()``
        returns False (e.g. a rate limiter that was closed). Returns the number of episodes handed over."""
        done = 0
        while not stop.is_set() and (max_episodes is None or done < max_episodes):
            if before_episode is not None and not before_episode():
                break
            sink(self.run_episode(stop=stop))
            done += 1
        return done
