"""An action range that grows as a run goes on (``train.action_reach_ramp``): the policy's actions are clipped to
[-reach, reach] of the action space, reach rising by stages of the run's env steps to the whole space.

Why: early in training a Gaussian policy's samples command targets far from the walk-ready pose, which fling the
arms and fold the legs and throw the robot over; a fixed narrow band (``task.action_max_offset``) keeps it up
but also takes away the long strides a fast gait needs. Growing the band as the policy improves, as APRL does
("Grow Your Limits", Smith et al. 2023), keeps the early falls down and gives the strides back later.

Why the clip is on the policy's side and not in the env: the actor stores the action it sent, so what the replay
holds is what was executed, in the same units at every stage — a transition collected at reach 0.5 means the same
to the critic when the reach is 1. The learner is told the reach too (its target critic scores each sampled action
as clipped into the box, and its action penalty holds the samples to it), so the policy is not pushed toward actions
the critic has never seen executed. The schedule's clock is the learner's env-step count: the inline runner's
actors read it directly, Ray robots and gateway robots (the real OP3s) from the learner's replies to their uploads
and heartbeats (:func:`wildwalk.builders.build_acting_policy`), so a remote robot acts at most a few seconds of
episodes behind the stage the learner is at, and at the narrowest reach until the learner has answered. On the
OP3 court the action space is each joint's safe range about walk-ready (:mod:`wildwalk.task.actions`), so a reach
of 0.5 commands at most half-way from walk-ready to either end of every joint's range, on hardware as in
simulation.
"""

from __future__ import annotations

from typing import Any, Callable, Mapping

import numpy as np

from wildwalk.config import scheduled


class ReachLimitedPolicy:
    """``policy`` (anything with ``act``, ``update`` and ``version``) with its actions clipped to [-r, r], r the
    schedule's reach at ``env_steps()`` when it acts (1 after the last stage). Evaluations clip too: a checkpoint
    is evaluated as the policy its actors ran then."""

    def __init__(self, policy: Any, stages: tuple[tuple[float, int], ...], env_steps: Callable[[], int]):
        self.policy, self._stages, self._env_steps = policy, stages, env_steps

    @property
    def reach(self) -> float:
        return scheduled(self._stages, int(self._env_steps()), 1.0)

    @property
    def version(self) -> int:
        return self.policy.version

    def update(self, version: int, params: Any) -> None:
        self.policy.update(version, params)

    def act(self, observation: Mapping[str, np.ndarray], rng: Any, deterministic: bool = False) -> np.ndarray:
        action = self.policy.act(observation, rng, deterministic)
        reach = self.reach
        return action if reach >= 1.0 else np.clip(action, -reach, reach).astype(np.float32, copy=False)


def limit_reach(policy: Any, stages: tuple[tuple[float, int], ...], env_steps: Callable[[], int]) -> Any:
    """``policy`` itself without a schedule, else inside :class:`ReachLimitedPolicy`."""
    return ReachLimitedPolicy(policy, stages, env_steps) if stages else policy
