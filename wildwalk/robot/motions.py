"""ROBOTIS action pages as keyframe data, and the player that turns them into joint targets over time.

Data and player are separate on purpose: the keyframes (``PAGES``) may be re-tuned to raise the stand-up success
rate, while :class:`KeyframePlayer` is pure (time in, joint targets out) so the simulator and the real-robot driver
share it unchanged. Keyframes come from ROBOTIS ``op3_action_module/data/motion_4095.bin`` (the action-page file,
decoded): each says how long the move to it takes and how long to hold it afterwards.

The real action module moves between keyframes with trapezoidal velocity profiles; the default here is a cosine
(smooth-step) profile, which starts and stops each segment at zero velocity like the trapezoid and was the one
checked in MuJoCo. ``profile="trapezoid"`` is available for matching the hardware more closely.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from wildwalk.errors import ConfigError
from wildwalk.robot.base import NUM_JOINTS
from wildwalk.robot.joint_limits import WALK_READY


@dataclasses.dataclass(frozen=True)
class Keyframe:
    """Reach ``pose`` (20 radians, actuator order) ``duration`` seconds after the previous one, then hold."""

    duration: float
    pose: tuple[float, ...]
    hold: float = 0.0

    def __post_init__(self) -> None:
        if len(self.pose) != NUM_JOINTS:
            raise ValueError(f"keyframe pose needs {NUM_JOINTS} values, got {len(self.pose)}")
        if self.duration <= 0 or self.hold < 0:
            raise ValueError(f"keyframe duration must be > 0 and hold >= 0, got {self.duration}, {self.hold}")


@dataclasses.dataclass(frozen=True)
class Motion:
    """An action page: a name and its keyframes, played from whatever pose the robot is in."""

    page: int  # the ROBOTIS action page; 0 for wildwalk's own motions, played through ``Robot.act``
    name: str
    keyframes: tuple[Keyframe, ...]


def _pose(text: str) -> tuple[float, ...]:
    """A pose as 20 joint angles (rad, :data:`~wildwalk.robot.base.JOINT_NAMES` order), '|' separating head, arms and
    legs for readability."""
    return tuple(float(v) for v in text.replace("|", " ").split())


_STANDING = _pose(
    "0.02 -0.35 | -0.09 0.79 -0.79 | 0.09 -0.79 0.78 | 0 -0.02 -0.43 0.84 0.52 -0.02 | 0 0.03 0.43 -0.83 -0.52 0.02"
)

PAGES: dict[int, Motion] = {
    9: Motion(9, "walk ready", (Keyframe(1.0, tuple(float(v) for v in WALK_READY), hold=0.2),)),
    122: Motion(
        122,
        "get up from lying on the front",
        (
            Keyframe(0.32, _pose("0.02 -0.35 | 0.13 -0.88 -2.53 | -0.13 0.88 2.53 | 0 -0.03 0.25 0.83 0.52 -0.03 | 0 0.03 -0.25 -0.83 -0.52 0.02")),  # noqa: E501
            Keyframe(0.40, _pose("0 0.16 | -1.62 -0.60 -2.50 | 1.62 0.60 2.50 | 0 -0.03 -1.93 1.94 1.76 -0.12 | 0 0.03 1.93 -1.95 -1.76 0.12")),  # noqa: E501
            Keyframe(0.64, _pose("0 0.16 | -0.90 1.50 -0.09 | 0.90 -1.50 0.08 | 0 -0.03 -1.93 2.46 1.07 -0.12 | 0 0.03 1.93 -2.46 -1.07 0.12"), hold=0.64),  # noqa: E501
            Keyframe(1.04, _STANDING),
        ),
    ),
    123: Motion(
        123,
        "get up from lying on the back",
        (
            Keyframe(0.56, _pose("0 0.16 | 1.83 -1.26 -2.57 | -1.83 1.26 2.57 | 0.01 -0.04 0.45 1.50 0.02 -0.06 | -0.01 0.04 -0.45 -1.50 -0.02 0.06")),  # noqa: E501
            Keyframe(0.56, _pose("0 0.16 | 2.14 -0.19 -2.57 | -2.14 0.19 2.57 | 0.01 -0.04 0.45 1.50 0.02 -0.06 | -0.01 0.04 -0.45 -1.50 -0.02 0.06")),  # noqa: E501
            Keyframe(0.80, _pose("0 0.16 | 1.44 1.41 -0.12 | -1.44 -1.41 0.12 | 0.01 -0.04 0.49 2.19 1.81 -0.01 | -0.01 0.04 -0.49 -2.19 -1.81 0.00"), hold=0.64),  # noqa: E501
            Keyframe(1.04, _STANDING),
        ),
    ),
}  # fmt: skip

# Joint indices (actuator order) the turning step moves.
_L_HIP_YAW, _L_HIP_ROLL, _L_HIP_PITCH, _L_KNEE, _L_ANK_PITCH, _L_ANK_ROLL = range(8, 14)
_R_HIP_YAW, _R_HIP_ROLL, _R_HIP_PITCH, _R_KNEE, _R_ANK_PITCH, _R_ANK_ROLL = range(14, 20)


@dataclasses.dataclass(frozen=True)
class TurnStepParams:
    """The shape of one turning step cycle, in radians and seconds (defaults found by a parameter search in the
    simulated OP3: about 23° per 0.9 s cycle on the nominal robot and 21° on the worn ``robot3``, torso tilt
    under 12°, the feet drifting under 8 cm over a half turn, no fall in 16 half turns of each)."""

    hip_yaw: float = 0.3  # stance hip yaw swing per step: the body turns by about this much per cycle
    lift: float = 0.3  # swing-leg flexion: hip pitch by this, knee by twice this, ankle pitch by this
    shift: float = 0.1  # hip roll towards the stance side (the safe ranges cut the stance hip's share to 0.04)
    ankle_shift: float = 1.0  # ankle roll as a multiple of ``shift``: tilts the body over the stance foot
    phase_s: float = 0.1  # each of the nine moves of a cycle


def lifted(q: np.ndarray, side: str, h: float) -> np.ndarray:
    """``q`` with the ``side`` leg folded to lift its foot: hip pitch by h, knee by 2h, ankle pitch by h."""
    q = q.copy()
    if side == "left":  # left leg: hip pitch negative, knee and ankle pitch positive flex it
        q[_L_HIP_PITCH] -= h
        q[_L_KNEE] += 2 * h
        q[_L_ANK_PITCH] += h
    else:  # the right leg mirrors every sign
        q[_R_HIP_PITCH] += h
        q[_R_KNEE] -= 2 * h
        q[_R_ANK_PITCH] -= h
    return q


def shifted(q: np.ndarray, d: float, ankle: float) -> np.ndarray:
    """Both hip rolls and ankle rolls by ``d`` (> 0 leans the body over the left foot)."""
    q = q.copy()
    q[[_L_HIP_ROLL, _R_HIP_ROLL]] += d
    q[[_L_ANK_ROLL, _R_ANK_ROLL]] += ankle * d
    return q


def turn_step(direction: int, params: TurnStepParams = TurnStepParams()) -> Motion:
    """One cycle of turning in place (``direction`` +1 left, -1 right), about the walk-ready pose.

    Why a scripted turn: reset-free training needs a way off a wall the robot stopped against (a blind robot
    that restarts facing a wall learns to stand there), and a robot can only change its heading by stepping.
    The cycle leans over the stance foot (the inner one of the turn), lifts the other, twists the stance hip
    (the body turns about the planted foot, the lifted leg turning with it), puts the foot down, leans over it,
    lifts the first foot and untwists its hip in the air, and returns to walk-ready. Every target lies inside the
    policy's safe ranges (they are clipped to them like the policy's), so it is played through ``robot.act`` on
    the simulated and the real robot alike, with the safety layer in the loop.
    """
    if direction not in (1, -1):
        raise ConfigError("direction", direction, "+1 (left) | -1 (right)")
    p = params
    stance, swing = ("left", "right") if direction > 0 else ("right", "left")
    yaw = _L_HIP_YAW if direction > 0 else _R_HIP_YAW
    # The body turns left when the left hip yaw grows with the left foot planted; on the right leg the model's
    # hip yaw axis makes a negative angle turn the body right.
    twist = p.hip_yaw if direction > 0 else -p.hip_yaw
    d = p.shift * direction
    base = np.asarray(WALK_READY, dtype=np.float64)
    poses = []
    q = shifted(base, d, p.ankle_shift)
    poses.append(q)  # lean over the stance foot
    q = lifted(q, swing, p.lift)
    poses.append(q)  # lift the swing foot
    q = q.copy()
    q[yaw] += twist
    poses.append(q)  # twist the stance hip: the body turns
    q = shifted(lifted(shifted(q, -d, p.ankle_shift), swing, -p.lift), d, p.ankle_shift)
    poses.append(q)  # put the swing foot down
    q = shifted(q, -2 * d, p.ankle_shift)
    poses.append(q)  # lean over the other foot
    q = lifted(q, stance, p.lift)
    poses.append(q)  # lift the first foot
    q = q.copy()
    q[yaw] -= twist
    poses.append(q)  # untwist its hip in the air
    q = lifted(q, stance, -p.lift)
    poses.append(q)  # put it down
    poses.append(shifted(q, d, p.ankle_shift))  # back to walk-ready
    name = f"turn {'left' if direction > 0 else 'right'}, one step cycle"
    return Motion(0, name, tuple(Keyframe(p.phase_s, tuple(float(v) for v in pose)) for pose in poses))


def sample_at_control_rate(player: "KeyframePlayer", control_dt: float) -> list[np.ndarray]:
    """The joint targets of a motion at each control tick after its start, the last one at its end."""
    ticks = max(1, int(math.ceil(player.duration / control_dt - 1e-9)))
    return [player(min((i + 1) * control_dt, player.duration)) for i in range(ticks)]


PROFILES = ("cosine", "trapezoid")


def _cosine(s: float) -> float:
    return 0.5 - 0.5 * np.cos(np.pi * s)


def _trapezoid(s: float, ramp: float = 0.25) -> float:
    """Position fraction along a move with constant acceleration for ``ramp`` of the time at each end."""
    v = 1.0 / (1.0 - ramp)  # peak velocity so that the area is 1
    if s < ramp:
        return 0.5 * v * s * s / ramp
    if s > 1.0 - ramp:
        r = 1.0 - s
        return 1.0 - 0.5 * v * r * r / ramp
    return 0.5 * v * ramp + v * (s - ramp)


class KeyframePlayer:
    """Joint targets of a motion as a pure function of the time since it started.

    ``start_pose`` is where the joints are when the motion begins (the first segment moves from there).
    ``speed`` < 1 plays slower (0.5 = twice as long), which the stand-up checks showed still works.
    """

    def __init__(self, motion: Motion, start_pose: Sequence[float], speed: float = 1.0, profile: str = "cosine"):
        if profile not in PROFILES:
            raise ConfigError("profile", profile, " | ".join(PROFILES))
        if not speed > 0:
            raise ConfigError("speed", speed, "a number > 0")
        start = np.asarray(start_pose, dtype=np.float64)
        if start.shape != (NUM_JOINTS,):
            raise ValueError(f"start pose must have shape ({NUM_JOINTS},), got {start.shape}")
        self.motion = motion
        self._shape = _cosine if profile == "cosine" else _trapezoid
        # Segments: (t_start, t_end_of_move, t_end_of_hold, from_pose, to_pose).
        self._segments = []
        t, prev = 0.0, start
        for kf in motion.keyframes:
            to = np.asarray(kf.pose, dtype=np.float64)
            move, hold = kf.duration / speed, kf.hold / speed
            self._segments.append((t, t + move, t + move + hold, prev, to))
            t, prev = t + move + hold, to
        self.duration: float = t

    def __call__(self, t: float) -> np.ndarray:
        """Joint targets (20,) at time ``t`` seconds after the start; the last pose after the end."""
        for t0, t1, t2, a, b in self._segments:
            if t < t1:
                s = max(0.0, (t - t0) / (t1 - t0))
                return a + (b - a) * self._shape(s)
            if t < t2:
                return b.copy()
        return self._segments[-1][4].copy()

    def done(self, t: float) -> bool:
        return t >= self.duration
