"""Turning in place between episodes: the second half of the reset-free reset, from the gyro alone.

Why: without a simulator's teleport a robot starts each episode where the last one left it. A blind robot that
walked into a wall then starts facing that wall, every episode, and learns that standing there is the best it
can do. After the stand-up (or after a time-limit cut-off) the task therefore turns the robot in place by a random
angle, so each episode starts in a new direction, as a random start would, but with nothing the real robot lacks.

How: :func:`wildwalk.robot.motions.turn_step` cycles are played through ``robot.act`` (the safety layer stays
in the loop on hardware) while the rotation about the vertical is integrated from the gyro
(:func:`wildwalk.task.heading.vertical_rate`); the turn ends at the first cycle boundary where the integrated
angle has reached the target less half a cycle, after ``turn_max_cycles``, or as soon as the torso tilts past
``turn_abort_inclination`` (the episode then starts from there; a fall is handled like any other).
The steps of a turn are not part of any episode: nothing is learned from them, but the experiment clock counts
them, as it counts get-ups.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from wildwalk.robot.base import Robot, SensorFrame
from wildwalk.robot.motions import KeyframePlayer, TurnStepParams, sample_at_control_rate, turn_step
from wildwalk.task.attitude import inclination
from wildwalk.task.config import TaskConfig
from wildwalk.task.heading import vertical_rate


@dataclasses.dataclass(frozen=True)
class TurnReport:
    target: float  # radians asked for (+ left)
    turned: float  # radians turned, integrated from the gyro
    cycles: int
    duration_s: float  # robot-clock time
    aborted: bool  # stopped because the torso tilted too far
    frame: SensorFrame

    def as_info(self) -> dict[str, object]:
        return {"target": self.target, "turned": self.turned, "cycles": self.cycles,
                "duration_s": self.duration_s, "aborted": self.aborted}


class TurnController:
    def __init__(self, config: TaskConfig, params: TurnStepParams = TurnStepParams()):
        self.config = config
        self.params = params
        self._cycle_angle = params.hip_yaw * 0.75  # what one cycle turns, about (for the stopping rule)

    def random_angle(self, rng: np.random.Generator) -> float:
        """A turn of uniformly random size in [turn_min_deg, turn_max_deg], to the left or the right."""
        lo, hi = math.radians(self.config.turn_min_deg), math.radians(self.config.turn_max_deg)
        return float(rng.uniform(lo, hi) * rng.choice((-1.0, 1.0)))

    def turn(self, robot: Robot, frame: SensorFrame, angle: float) -> TurnReport:
        cfg = self.config
        direction = 1 if angle >= 0 else -1
        motion = turn_step(direction, self.params)
        start_time = float(frame.time)
        turned, cycles, aborted = 0.0, 0, False
        last_t, last_rate = float(frame.time), vertical_rate(frame) if frame.is_finite() else 0.0
        while cycles < cfg.turn_max_cycles and abs(turned) < abs(angle) - 0.5 * self._cycle_angle:
            player = KeyframePlayer(motion, np.nan_to_num(frame.joint_pos))
            for target in sample_at_control_rate(player, robot.control_dt):
                frame = robot.act(target)
                if not frame.is_finite() or inclination(frame.orientation) > cfg.turn_abort_inclination:
                    aborted = True
                    break
                rate = vertical_rate(frame)
                turned += 0.5 * (rate + last_rate) * max(0.0, float(frame.time) - last_t)
                last_t, last_rate = float(frame.time), rate
            cycles += 1
            if aborted:
                break
        return TurnReport(target=float(angle), turned=float(turned), cycles=cycles,
                          duration_s=float(frame.time) - start_time, aborted=aborted, frame=frame)
