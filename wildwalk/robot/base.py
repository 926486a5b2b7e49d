"""The Robot interface and the sensor frame: the only things the task and the agent ever see of a robot.

The agent never sees the simulator. A simulated and a real OP3 both deliver a :class:`SensorFrame` each control
period and accept joint position targets; everything the learner uses (observations, reward, termination, fall
detection) is computed from these frames by the task code, which is therefore the same code on both.
"""

from __future__ import annotations

import dataclasses
from typing import Protocol, runtime_checkable

import numpy as np

# Actuator / joint order of the ROBOTIS OP3 (MuJoCo Menagerie `robotis_op3`, ROBOTIS IDs 1..20 reordered).
JOINT_NAMES: tuple[str, ...] = (
    "head_pan", "head_tilt",
    "l_sho_pitch", "l_sho_roll", "l_el",
    "r_sho_pitch", "r_sho_roll", "r_el",
    "l_hip_yaw", "l_hip_roll", "l_hip_pitch", "l_knee", "l_ank_pitch", "l_ank_roll",
    "r_hip_yaw", "r_hip_roll", "r_hip_pitch", "r_knee", "r_ank_pitch", "r_ank_roll",
)  # fmt: skip
NUM_JOINTS = len(JOINT_NAMES)

CONTROL_DT = 0.05  # s: the paper's 20 Hz control, on the simulated and the real robot alike
IMAGE_SIZE = 64  # the side of the square RGB frames the vision agent sees by default (the paper's 64x64)
IMAGE_SIZES = (32, 48, 64, 84, 96, 128)  # the sizes the camera and the image encoder are set up for
BATTERY_LIFE_S = 1800.0  # s of robot on-time: an OP3 battery lasts about 30 minutes of walking


@dataclasses.dataclass(frozen=True)
class SensorFrame:
    """What the robot's own sensors report at one control tick.

    Units: seconds, radians, m/s², rad/s. Vectors are in the IMU (torso, ``body_link``) frame.

    ``orientation`` is the robot's own estimate as a unit quaternion (w, x, y, z). On the real OP3 the OpenCR IMU
    reports roll and pitch only (yaw fixed at 0), so consumers may rely on roll and pitch but never on yaw; the
    heading is estimated by the task from ``gyro``.
    """

    time: float  # robot's monotonic clock at the moment the sensors were read
    joint_pos: np.ndarray  # (20,) float64, encoder readings (quantised to the XM430's 4096 steps / turn)
    accel: np.ndarray  # (3,) specific force measured by the accelerometer (≈ +9.81 along "up" at rest)
    gyro: np.ndarray  # (3,) angular velocity
    orientation: np.ndarray  # (4,) quaternion w, x, y, z; yaw component not meaningful (see above)
    image: np.ndarray | None = None  # (image_size, image_size, 3) uint8 egocentric RGB, None when the camera is off

    def is_finite(self) -> bool:
        """True when every numeric field is finite: a NaN sensor must stop the episode, never reach a gradient."""
        return bool(
            np.isfinite(self.time)
            and np.all(np.isfinite(self.joint_pos))
            and np.all(np.isfinite(self.accel))
            and np.all(np.isfinite(self.gyro))
            and np.all(np.isfinite(self.orientation))
        )


@runtime_checkable
class Robot(Protocol):
    """A simulated or real OP3 as the task sees it.

    A control period is ``control_dt`` seconds (0.05 s, 20 Hz). ``act`` sends joint position targets and returns
    the sensor frame at the next tick: the simulator advances its physics, the real robot waits on its clock. That
    frame is read *after* the targets went out, so it shows them acting (for the period less the command latency):
    an (observation, action) pair means the same on every robot, and a policy trained on one sees the timing it
    learned on another. (The ROS driver once sent them only at the following tick: one period later than here.)
    ``image_size`` is the side of the square camera frames it delivers (the vision agent's observation follows it).
    """

    control_dt: float
    image_size: int

    def observe(self) -> SensorFrame:
        """The most recent sensor frame, without moving."""
        ...

    def act(self, joint_targets: np.ndarray) -> SensorFrame:
        """Command (20,) joint position targets (already inside the safe ranges) and return the next frame."""
        ...

    def stand_up(self, page: int) -> SensorFrame:
        """Play a ROBOTIS action page (122 get up from the front, 123 from the back, 9 walk-ready) to its end."""
        ...

    def close(self) -> None:
        """Release the robot (simulator, ROS connections). Safe to call twice."""
        ...
