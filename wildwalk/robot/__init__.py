"""Robots: the one interface the rest of wildwalk talks to, and its simulated and real implementations."""

from wildwalk.robot.base import JOINT_NAMES, NUM_JOINTS, Robot, SensorFrame

__all__ = ["JOINT_NAMES", "NUM_JOINTS", "Robot", "SensorFrame"]
