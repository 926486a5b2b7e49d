"""Orientation estimate from gyro and accelerometer (Mahony complementary filter), shared by sim and real robot.

Why our own filter: the OP3's OpenCR IMU reports roll and pitch from the accelerometer alone (yaw fixed at 0), and
a simulator has no IMU chip at all; running one filter on the raw gyro and accelerometer of both makes the
orientation in a :class:`~wildwalk.robot.base.SensorFrame` mean the same thing on both. The accelerometer pulls
roll and pitch towards gravity, so they stay reliable; nothing observes yaw, so it is the integrated gyro and
drifts — consumers may use its short-term changes (heading change over 0.5 s), never its absolute value.

Quaternions are (w, x, y, z) and rotate IMU-frame vectors into the world frame.
"""

from __future__ import annotations

import dataclasses

import numpy as np

GRAVITY = 9.81


@dataclasses.dataclass(frozen=True)
class ImuFilterConfig:
    """Mahony gains. kp sets how fast roll/pitch follow the accelerometer (rad/s per unit error, time constant
    about 1/kp s); ki slowly learns the gyro bias. The accelerometer is trusted only near 1 g, because while the
    robot falls or hits something it measures motion, not gravity."""

    kp: float = 2.0
    ki: float = 0.05
    accel_trust_band: float = 0.3  # use the accelerometer only when | |a|/g - 1 | < band


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ])  # fmt: skip


def gravity_up_in_body(q: np.ndarray) -> np.ndarray:
    """World 'up' (0, 0, 1) expressed in the IMU frame for orientation q (w, x, y, z)."""
    w, x, y, z = q
    return np.array([2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z])


def quat_from_accel(accel: np.ndarray) -> np.ndarray:
    """Roll and pitch (yaw 0) that make ``accel`` point up: the orientation of a robot at rest."""
    ax, ay, az = np.asarray(accel, dtype=np.float64) / max(np.linalg.norm(accel), 1e-9)
    roll = np.arctan2(ay, az)
    pitch = np.arctan2(-ax, np.hypot(ay, az))
    cr, sr, cp, sp = np.cos(roll / 2), np.sin(roll / 2), np.cos(pitch / 2), np.sin(pitch / 2)
    return np.array([cr * cp, sr * cp, cr * sp, -sr * sp])


def roll_pitch(q: np.ndarray) -> tuple[float, float]:
    """Roll and pitch (radians, ZYX Euler) of orientation q — the two angles the real OP3's IMU reports."""
    w, x, y, z = q
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    return float(roll), float(pitch)


class MahonyFilter:
    """Stateful orientation estimator; call :meth:`update` at every IMU sample."""

    def __init__(self, config: ImuFilterConfig = ImuFilterConfig()):
        self.config = config
        self.reset()

    def reset(self, accel: np.ndarray | None = None) -> None:
        """Forget everything; start level, or at the roll/pitch that ``accel`` (at rest) implies."""
        self.q = np.array([1.0, 0.0, 0.0, 0.0]) if accel is None else quat_from_accel(accel)
        self.bias = np.zeros(3)

    def update(self, gyro: np.ndarray, accel: np.ndarray, dt: float) -> np.ndarray:
        """Advance by dt seconds with body-frame gyro (rad/s) and specific force (m/s²); returns q (w, x, y, z)."""
        cfg = self.config
        omega = np.asarray(gyro, dtype=np.float64) - self.bias
        a = np.asarray(accel, dtype=np.float64)
        norm = np.linalg.norm(a)
        if norm > 0 and abs(norm / GRAVITY - 1.0) < cfg.accel_trust_band:
            error = np.cross(a / norm, gravity_up_in_body(self.q))  # rotates the estimate's 'up' onto the measured
            self.bias -= cfg.ki * error * dt
            omega = omega + cfg.kp * error
        self.q = self.q + 0.5 * dt * _quat_mul(self.q, np.array([0.0, *omega]))
        self.q /= np.linalg.norm(self.q)
        return self.q.copy()
