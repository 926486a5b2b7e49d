"""The OP3 court task's left-right mirror image of a transition, for learners that augment with it.

The task is mirror-symmetric: the robot is (wildwalk.robot.symmetry), and every reward term is — forward speed,
uprightness, |heading change|, roll and pitch rates squared, falls. So the reflection of a stored transition is a
transition the robot could have made in the mirror-image court, with the same reward. Training on both (DUP:
Abdolhosseini et al. 2019, "On learning symmetric locomotion"; Yu et al. 2018) halves the data needed to learn
both sides of a gait and pulls the policy towards symmetric gaits — the limp-and-fall asymmetries a reset-free
learner otherwise has to unlearn on each side separately.

What reflects how, block by block of the proprio vector (wildwalk.task.history):
joint positions and past commands as joints; accelerometer, gravity and the velocity estimate as polar vectors;
the gyro as an axial vector; the heading change (cos Δψ, sin Δψ) to (cos Δψ, −sin Δψ); the optional gait clock
shifted by half a period, (sin φ, cos φ) ↦ (−sin φ, −cos φ), so the mirrored gait is the original one half a
cycle later (the clock is an input with no physical effect, so any fixed shift is a valid transition; half a
period is the one under which a symmetric gait maps onto itself). Camera frames flip left-right (the camera sits
on the head's centre line). The pose agent's ground-truth court pose (position, quaternion) reflects about the
court's centre line y = 0 — (x, −y, z), (w, −x, y, −z) — which is a valid reflection only in a court that is
symmetric about that line (the open court; not one with the extra wall): elsewhere it is refused.
"""

from __future__ import annotations

import numpy as np

from wildwalk.errors import ConfigError
from wildwalk.robot.symmetry import AXIAL_MIRROR_SIGN, JOINT_MIRROR_INDEX, JOINT_MIRROR_SIGN, POLAR_MIRROR_SIGN
from wildwalk.task.history import CLOCK_FEATURES, HEADING_FEATURES, HISTORY_FIELDS
from wildwalk.types import MirrorSpec

_BLOCK_MIRRORS = {
    "joint_pos": (JOINT_MIRROR_INDEX, JOINT_MIRROR_SIGN),
    "accel": (np.arange(3), POLAR_MIRROR_SIGN),
    "gyro": (np.arange(3), AXIAL_MIRROR_SIGN),
    "gravity": (np.arange(3), POLAR_MIRROR_SIGN),
    "command": (JOINT_MIRROR_INDEX, JOINT_MIRROR_SIGN),
    "velocity": (np.arange(3), POLAR_MIRROR_SIGN),
}


def proprio_mirror(history_length: int, clock: bool) -> tuple[np.ndarray, np.ndarray]:
    """(index, sign) over the flat proprio vector: x' = sign · x[index]."""
    index, sign = [], []
    start = 0
    for name, width in HISTORY_FIELDS:
        block_index, block_sign = _BLOCK_MIRRORS[name]
        for t in range(history_length):  # time-major: each step's block reflected in place
            index.append(start + t * width + block_index)
            sign.append(block_sign)
        start += history_length * width
    index.append(start + np.arange(HEADING_FEATURES))  # (cos Δψ, sin Δψ)
    sign.append(np.array([1.0, -1.0]))
    start += HEADING_FEATURES
    if clock:
        index.append(start + np.arange(CLOCK_FEATURES))  # (sin φ, cos φ) -> half a period on
        sign.append(np.array([-1.0, -1.0]))
    return np.concatenate(index).astype(np.int32), np.concatenate(sign).astype(np.float32)


POSE_MIRROR_SIGN = np.array([1.0, -1.0, 1.0, 1.0, -1.0, 1.0, -1.0], np.float32)  # (x, y, z), (w, x, y, z)


def court_mirror(agent: str, history_length: int, clock: bool, action_lower: np.ndarray,
                 action_upper: np.ndarray, action_center: np.ndarray, court_symmetric: bool = False) -> MirrorSpec:
    """The mirror of the OP3 court's transitions for ``agent``; the action maps as the env's scaler does it.
    ``court_symmetric``: the court is its own mirror image about y = 0 (needed for the pose agent only)."""
    index, sign = proprio_mirror(history_length, clock)
    vectors = [("proprio", index, sign)]
    if agent == "pose":
        if not court_symmetric:
            raise ConfigError("mirror_probability", "> 0 with agent pose in an asymmetric court",
                              "0 for the pose agent unless the court is symmetric about its centre line (the open "
                              "court): its ground-truth pose would reflect into a court that does not exist")
        vectors.append(("pose", np.arange(POSE_MIRROR_SIGN.size, dtype=np.int32), POSE_MIRROR_SIGN))
    return MirrorSpec(
        vectors=tuple(vectors),
        images=("pixels",) if agent == "vision" else (),
        action_index=JOINT_MIRROR_INDEX.astype(np.int32),
        action_sign=JOINT_MIRROR_SIGN.astype(np.float32),
        action_lower=np.asarray(action_lower, np.float32),
        action_upper=np.asarray(action_upper, np.float32),
        action_center=np.asarray(action_center, np.float32),
    )
