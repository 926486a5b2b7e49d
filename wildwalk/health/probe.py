"""Small excitation episodes from a robot: noise about walk-ready through the real task and actor.

Why: health thresholds, tests and calibration need episodes of robots whose faults are known. These are made the
way any training episode is (``OP3CourtEnv`` + :class:`~wildwalk.actor.Actor`, the same info record), with a
policy that needs no learner: independent Gaussian actions about walk-ready (action 0), smoothed by the task's
action filter. At ``std`` 0.08 the simulated robot keeps its feet (300-step episodes end by truncation) while
every joint moves by a few centiradians — enough excitation to fit each servo.

The robot is a simulated one of a context (teleport resets), or any :class:`~wildwalk.robot.base.Robot` handed in
— the ROS driver in front of a real OP3 or ``wildwalk emulate-op3 --context robot3`` (reset-free, the real
robot's way) — so the same probe checks a calibration through the real-robot path::

    python -m wildwalk.health.probe --run-dir RUN --context robot3 --name robot3-sim   # SimOP3 of robot3
    python -m wildwalk.health.probe --run-dir RUN --ros --name robot3-ros              # RosOP3, ROS_MASTER_URI's
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Iterator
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


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m wildwalk.health.probe",
                                description="probe episodes into RUN/episodes, for wildwalk health / calibrate")
    p.add_argument("--run-dir", type=Path, required=True)
    p.add_argument("--name", default=None, help="the robot's name in the episodes (default: the context's; op3)")
    p.add_argument("--context", default="robot3", help="the simulated robot's context (without --ros)")
    p.add_argument("--ros", action="store_true", help="probe the OP3 at ROS_MASTER_URI through RosOP3")
    p.add_argument("--stale-after", type=float, default=0.5,
                   help="with --ros: seconds before sensors count as stale (0.5: tolerant of a loaded machine)")
    p.add_argument("--episodes", type=int, default=4)
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    from wildwalk.replay import EpisodeStore

    store = EpisodeStore(args.run_dir / "episodes")
    driver = None
    if args.ros:
        from wildwalk.robot.joint_limits import WALK_READY
        from wildwalk.robot.ros_op3 import RosOP3, RosOP3Config

        driver = RosOP3(RosOP3Config(camera=False, connect_timeout_s=60, stale_after_s=args.stale_after))
        for _ in range(40):  # 2 s standing: the orientation filter settles
            driver.act(WALK_READY)
    try:
        start = time.monotonic()
        for i, episode in enumerate(probe_episodes(args.context, args.episodes, args.steps, args.seed,
                                                   args.name or ("op3" if args.ros else None),
                                                   driver=driver)):
            store.write(episode)
            print(f"episode {i}: {len(episode.actions)} steps, terminated={episode.info.get('terminated')}, "
                  f"invalid={episode.info.get('invalid')} ({time.monotonic() - start:.0f} s)", flush=True)
        if driver is not None:
            print("loop", driver.stats.summary(), flush=True)
    finally:
        if driver is not None:
            driver.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
