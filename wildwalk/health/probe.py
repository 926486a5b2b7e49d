"""Small excitation episodes from a robot: noise about walk-ready through the real task and actor.

Why: health thresholds, tests and calibration need episodes of robots whose faults are known. These are made the
way any training episode is (``OP3CourtEnv`` + :class:`~wildwalk.actor.Actor`, the same info record), with a
policy that needs no learner: independent Gaussian actions about walk-ready (action 0), smoothed by the task's
action filter. At ``std`` 0.08 the simulated robot keeps its feet (300-step episodes end by truncation) while
every joint moves by a few centiradians — enough excitation to fit each servo.

The robot is a simulated one of a context (teleport resets), or any :class:`~wildwalk.robot.base.Robot` handed in
— the ROS driver in front of a real OP3 or ``wildwalk emulate-op3 --context robot3`` (reset-free, the real
robot's way) — so the same probe checks a calibration through the real-robot path::

    wildwalk probe --run-dir RUN --context robot3 --name robot3-sim   # SimOP3 of robot3
    wildwalk probe --run-dir RUN --ros --name robot3-ros              # RosOP3, ROS_MASTER_URI's
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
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
                   sim_options: dict[str, Any] | None = None, driver=None) -> Iterator[Episode]:
    """``episodes`` probe episodes of at most ``steps`` steps, each with ``info["robot"] = robot`` (default: the
    context's name) as the gateway records it: from a simulated robot of ``context`` (teleport resets), or from
    ``driver`` (a Robot, e.g. a RosOP3; reset-free; it stays open: it is the caller's)."""
    from wildwalk.actor import Actor
    from wildwalk.task.env import OP3CourtEnv

    name = robot or context
    if driver is None:
        env = OP3CourtEnv(agent="blind", context=context, location=location, seed=seed, reset_mode="teleport",
                          sim_options=dict(sim_options or {}))
    else:
        env = OP3CourtEnv(agent="blind", robot=driver, location=location, seed=seed)
    try:
        actor = Actor(env, NoisePolicy(std), None, actor_id=name, seed=seed, location=location,
                      max_episode_steps=steps)
        for _ in range(episodes):
            episode = actor.run_episode()
            episode.info["robot"] = name
            yield episode
    finally:
        env.close()


def probe_into_run(run_dir: Path, context: str = "robot3", episodes: int = 4, steps: int = 300, seed: int = 0,
                   name: str | None = None, ros: bool = False, stale_after_s: float = 0.5,
                   on_episode: Callable[[int, Episode], None] | None = None) -> dict[str, Any]:
    """Write probe episodes into ``run_dir/episodes`` (as ``wildwalk health`` / ``calibrate`` read them), calling
    ``on_episode(i, episode)`` once each is on disk: from a simulated robot of ``context``, or with ``ros`` from the
    OP3 at ``ROS_MASTER_URI`` through :class:`~wildwalk.robot.ros_op3.RosOP3` (real or ``wildwalk emulate-op3``),
    which first stands 2 s at walk-ready so that its orientation filter settles. Returns the ROS control loop's
    timing summary (empty for a simulated robot); the driver is closed at the end."""
    from wildwalk.replay import EpisodeStore

    store = EpisodeStore(Path(run_dir) / "episodes")
    driver = None
    if ros:
        from wildwalk.robot.joint_limits import WALK_READY
        from wildwalk.robot.ros_op3 import RosOP3, RosOP3Config

        driver = RosOP3(RosOP3Config(camera=False, connect_timeout_s=60, stale_after_s=stale_after_s))
    try:
        if driver is not None:
            for _ in range(40):  # 2 s at 20 Hz
                driver.act(WALK_READY)
        for i, episode in enumerate(probe_episodes(context, episodes, steps, seed,
                                                   name or ("op3" if ros else None), driver=driver)):
            store.write(episode)
            if on_episode is not None:
                on_episode(i, episode)
        return dict(driver.stats.summary()) if driver is not None else {}
    finally:
        if driver is not None:
            driver.close()
