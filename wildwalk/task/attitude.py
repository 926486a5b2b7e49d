"""What the task may use of the IMU's orientation estimate: roll and pitch, never yaw.

The real OP3's IMU reports roll and pitch only (yaw fixed at 0) and a filtered estimate's yaw drifts, so every
function here depends on the orientation only through the gravity direction. That makes the task's rewards,
termination and fall detection identical whether the quaternion carries a yaw or not — which a test checks.

Quaternions are (w, x, y, z), rotating body (IMU) vectors into the world frame (z up).
"""

from __future__ import annotations

import math

import numpy as np


def rotation_matrix(q: np.ndarray) -> np.ndarray:
    """3×3 rotation matrix of a unit quaternion (w, x, y, z); normalised here so small drift does not matter."""
    q = np.asarray(q, dtype=np.float64)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip


def gravity_in_body(q: np.ndarray) -> np.ndarray:
    """Unit gravity direction (pointing down) in the body frame: (0, 0, −1) when upright, +x when face down."""
    return -rotation_matrix(q)[2, :]


def up_z(q: np.ndarray) -> float:
    """cos(inclination): the body z axis' vertical component (1 upright, 0 lying, −1 upside down)."""
    return float(-gravity_in_body(q)[2])


def inclination(q: np.ndarray) -> float:
    """Angle (radians) between the torso's z axis and the vertical."""
    return math.acos(max(-1.0, min(1.0, up_z(q))))


def tilt_matrix(q: np.ndarray) -> np.ndarray:
    """The yaw-free part R_tilt of the orientation, with R = Rz(ψ) · R_tilt (ZYX Euler: R_tilt = Ry(θ) Rx(φ)).

    It maps body vectors into the *heading frame*: z vertical, x the torso's forward direction projected on the
    ground. Built from the gravity direction alone (the third row of R), hence independent of the yaw.
    """
    return tilt_matrix_of_gravity(gravity_in_body(q))


def tilt_matrix_of_gravity(gravity: np.ndarray) -> np.ndarray:
    """:func:`tilt_matrix` from the body-frame gravity direction itself (what the proprio observation stores), so
    that a stored episode's measurements can be recomputed from it (:mod:`wildwalk.task.relabel`)."""
    gx, gy, gz = -np.asarray(gravity, dtype=np.float64)  # third row of R: (−sin θ, sin φ cos θ, cos φ cos θ)
    roll = math.atan2(gy, gz)
    pitch = math.atan2(-gx, math.hypot(gy, gz))
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return ry @ rx


def rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def yaw_of(q: np.ndarray) -> float:
    """ZYX yaw of a quaternion. Only for PRIVILEGED true poses (evaluation); the task never reads an IMU yaw."""
    r = rotation_matrix(q)
    return math.atan2(r[1, 0], r[0, 0])
