"""The stand-up controller: the reset of reset-free training, from the IMU alone.

After a fall the controller (1) holds the joints and waits for the robot to come to rest, (2) reads from the
gravity direction whether it lies on its front or its back, (3) plays the matching ROBOTIS get-up page through
``robot.stand_up`` (122 front, 123 back — the keyframe player shared by the simulated and the real robot),
(4) holds the final pose briefly and checks from the IMU that the torso is upright, and retries up to
``TaskConfig.standup_attempts`` times in all. Nothing but sensor frames is read, so the same code resets the real
robot; the robot stays wherever it is, and the next episode starts there.

Front or back: with the robot face down, its forward (x) axis points at the floor, so gravity in the body frame
has a positive x component; face up, negative. This is ROBOTIS's own rule (filtered pitch beyond ±60°) without
the threshold: a robot on its side is sent the page for the side it leans towards, and a failed attempt usually
leaves it flat on front or back for the next one.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from wildwalk.robot.base import Robot, SensorFrame
from wildwalk.robot.joint_limits import clip as clip_to_safe
from wildwalk.task.attitude import gravity_in_body, inclination
from wildwalk.task.config import TaskConfig

PAGE_FRONT = 122  # get up from lying face down
PAGE_BACK = 123  # get up from lying face up


@dataclasses.dataclass(frozen=True)
class StandUpReport:
    """What one recovery did. ``attempts`` = get-up motions played (0 when the robot was already upright)."""

    success: bool
    attempts: int
    pages: tuple[int, ...]
    duration_s: float  # robot-clock time spent, settling included
    initial_inclination: float  # radians, before the first attempt
    final_inclination: float
    frame: SensorFrame  # the last sensor frame: where the next episode starts

    def as_info(self) -> dict[str, object]:
        return {
            "success": self.success,
            "attempts": self.attempts,
            "pages": list(self.pages),
            "duration_s": self.duration_s,
            "initial_inclination": self.initial_inclination,
            "final_inclination": self.final_inclination,
        }


def choose_page(frame: SensorFrame) -> int:
    """122 when lying on the front (gravity along +x of the body), 123 when on the back."""
    return PAGE_FRONT if gravity_in_body(frame.orientation)[0] > 0 else PAGE_BACK


def is_upright(frame: SensorFrame, config: TaskConfig) -> bool:
    return frame.is_finite() and inclination(frame.orientation) < config.standup_upright_inclination


class StandUpController:
    def __init__(self, config: TaskConfig):
        self.config = config

    def settle(self, robot: Robot, frame: SensorFrame, max_s: float, min_s: float = 0.0) -> SensorFrame:
        """Hold the current joint positions (clipped into the safe ranges) for at least ``min_s``, then until the
        gyro has been quiet for a few frames or ``max_s`` is up."""
        cfg = self.config
        hold = clip_to_safe(np.nan_to_num(frame.joint_pos))
        min_steps = int(math.ceil(min_s / robot.control_dt - 1e-9))
        quiet = 0
        for step in range(max(1, int(math.ceil(max_s / robot.control_dt - 1e-9)))):
            frame = robot.act(hold)
            quiet = quiet + 1 if np.linalg.norm(frame.gyro) < cfg.standup_settle_gyro else 0
            if quiet >= cfg.standup_settle_frames and step + 1 >= min_steps:
                break
        return frame

    def recover(self, robot: Robot, frame: SensorFrame | None = None) -> StandUpReport:
        """Bring a fallen robot back to standing, or report failure after the configured number of attempts."""
        cfg = self.config
        frame = robot.observe() if frame is None else frame
        start_time = float(frame.time)
        frame = self.settle(robot, frame, cfg.standup_settle_s)
        initial = inclination(frame.orientation)
        pages: list[int] = []
        while not is_upright(frame, cfg) and len(pages) < cfg.standup_attempts:
            page = choose_page(frame)
            pages.append(page)
            frame = robot.stand_up(page)
            # Judge only after the final pose has been held: a get-up that ends off balance topples within 0.5 s.
            frame = self.settle(robot, frame, cfg.standup_settle_s, min_s=cfg.standup_check_s)
        return StandUpReport(
            success=is_upright(frame, cfg),
            attempts=len(pages),
            pages=tuple(pages),
            duration_s=float(frame.time) - start_time,
            initial_inclination=initial,
            final_inclination=inclination(frame.orientation),
            frame=frame,
        )
