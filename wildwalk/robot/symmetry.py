"""The OP3's left-right mirror symmetry: which joint is each joint's mirror image, and how its angle maps.

Reflecting the robot in its sagittal plane (y ↦ −y in the torso frame) turns a pose into a pose of the same robot:
left and right limbs swap, and every joint angle changes sign except the head's tilt. The signs follow from the
model's axes: a rotation by θ about axis a reflects to a rotation by −θ about M·a. Each limb joint's partner turns
about +M·a (pitch joints: opposite y axes on the two sides; roll and yaw: the same x or z axis), so its angle is
−θ; the head's pan (z) is its own partner with M·a = a (−θ), its tilt (y) with M·a = −a (+θ).
tests/robot/test_symmetry.py checks this against the MuJoCo model's joint axes and limits, by physics, and
against ROBOTIS' own symmetric get-up pages (decoded from the real robot's motion file: its joint convention).

Vectors measured in the torso frame reflect as polar vectors (accelerometer, gravity, velocity: y flips) or as
axial ones (gyro: rotation rates about x and z flip, about y stays).
"""

from __future__ import annotations

import numpy as np

from wildwalk.robot.base import JOINT_NAMES


def mirror_joint_name(name: str) -> str:
    """l_* ↔ r_*; the head joints are their own mirror images."""
    if name.startswith("l_"):
        return "r_" + name[2:]
    if name.startswith("r_"):
        return "l_" + name[2:]
    return name


JOINT_MIRROR_INDEX: np.ndarray = np.array([JOINT_NAMES.index(mirror_joint_name(n)) for n in JOINT_NAMES])
JOINT_MIRROR_SIGN: np.ndarray = np.array([1.0 if n == "head_tilt" else -1.0 for n in JOINT_NAMES])
POLAR_MIRROR_SIGN: np.ndarray = np.array([1.0, -1.0, 1.0])  # accelerometer, gravity, linear velocity
AXIAL_MIRROR_SIGN: np.ndarray = np.array([-1.0, 1.0, -1.0])  # gyro
for _a in (JOINT_MIRROR_INDEX, JOINT_MIRROR_SIGN, POLAR_MIRROR_SIGN, AXIAL_MIRROR_SIGN):
    _a.setflags(write=False)


def mirror_joints(q: np.ndarray) -> np.ndarray:
    """Joint angles (..., 20) of the mirrored pose."""
    return JOINT_MIRROR_SIGN * np.asarray(q)[..., JOINT_MIRROR_INDEX]
