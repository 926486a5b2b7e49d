"""Speed figures of the simulated robot: camera frames per second and control steps per second, on one core.

Kept here, next to what they measure, so ``wildwalk bench`` and the tests report the same numbers. Each figure is
the median of several timed runs, because on a shared machine single runs vary by tens of percent.
"""

from __future__ import annotations

import statistics
import time

from wildwalk.robot.joint_limits import WALK_READY


def render_fps(location: str = "lab", frames: int = 300, runs: int = 5, seed: int = 0) -> float:
    """Median egocentric 64×64 frames/s; new random textures before every run (so upload is not timed)."""
    from wildwalk.robot.sim_op3 import SimConfig, SimOP3

    robot = SimOP3(SimConfig(location=location), seed=seed)
    try:
        rates = []
        for _ in range(runs):
            robot.new_episode(teleport=True)
            robot.render_egocentric()  # warm
            start = time.perf_counter()
            for _ in range(frames):
                robot.render_egocentric()
            rates.append(frames / (time.perf_counter() - start))
        return statistics.median(rates)
    finally:
        robot.close()


def control_steps_per_s(camera: bool = False, steps: int = 200, runs: int = 5, seed: int = 0) -> float:
    """Median SimOP3.act calls per second holding walk-ready (camera off: physics and sensors only)."""
    from wildwalk.robot.sim_op3 import SimConfig, SimOP3

    robot = SimOP3(SimConfig(camera=camera), seed=seed)
    try:
        rates = []
        for _ in range(runs):
            start = time.perf_counter()
            for _ in range(steps):
                robot.act(WALK_READY)
            rates.append(steps / (time.perf_counter() - start))
        return statistics.median(rates)
    finally:
        robot.close()


if __name__ == "__main__":
    print(f"render: {render_fps():.0f} frames/s (64x64, median of 5)")
    print(f"physics: {control_steps_per_s():.0f} control steps/s blind, "
          f"{control_steps_per_s(camera=True):.0f} with camera")
