"""A court that shrinks as a reset-free run goes on: the walls of a simulated OP3's court are moved, never the robot.

Why: a blind robot cannot see the walls, and in the 4 × 4 m court a reset-free run meets one after every few
metres walked — its fast gaits end there. Starting in a larger court lets the gait settle in the open before the
walls come near. On hardware the same curriculum is a pen whose walls a person moves between episodes; in the
simulator :meth:`~wildwalk.robot.sim_op3.SimOP3.set_court_size` does that: the robot stays where it is, and where
it stands too close to a new wall's place the smaller pen is built around it.

The schedule is in the run's env steps (all actors together, as the learning curves are), asked of the runner at
every reset, so a resumed run continues in the court its env steps call for.
"""

from __future__ import annotations

from typing import Any, Callable

import gymnasium
import numpy as np

from wildwalk.config import scheduled
from wildwalk.errors import ConfigError
from wildwalk.sim.locations import get_location


class CourtCurriculum(gymnasium.Wrapper):
    """Moves the court's walls of the wrapped OP3 court env at episode starts, by ``stages`` of
    :func:`wildwalk.config.court_stages`; ``env_steps()`` is the run's env-step count now.

    ``info["court"]`` after each reset: the court's sides (m) that episode runs in, and how far (m) from its centred
    place a new pen had to be built to keep the robot clear of its walls (0 when none was built)."""

    def __init__(self, env: gymnasium.Env, stages: tuple[tuple[float, int], ...], env_steps: Callable[[], int]):
        super().__init__(env)
        robot = getattr(env.unwrapped, "robot", None)
        if not callable(getattr(robot, "set_court_size", None)):
            raise ConfigError("train.court_curriculum", [f"{s}@{n}" for s, n in stages],
                              "none here: it moves a simulated court's walls (on hardware, move the pen)")
        config = robot.config
        self._base = tuple(float(v) for v in (config.court_size or get_location(config.location).court_size))
        self._stages = stages
        self._env_steps = env_steps

    def target_size(self) -> tuple[float, float]:
        scale = scheduled(self._stages, int(self._env_steps()), 1.0)
        return (self._base[0] * scale, self._base[1] * scale)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        # set_court_size does nothing (a zero shift) while the court already has the target size
        shift = float(np.linalg.norm(self.env.unwrapped.robot.set_court_size(self.target_size())))
        obs, info = self.env.reset(seed=seed, options=options)
        layout = self.env.unwrapped.robot.world.layout
        info["court"] = {"side_x": 2 * layout.half_x, "side_y": 2 * layout.half_y, "pen_shift": shift}
        return obs, info
