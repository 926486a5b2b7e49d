"""A stepping rhythm under the policy's actions: joint offsets about walk-ready that follow the gait clock.

Why: a policy that commands joint targets directly must find stepping by itself, and on a reset-free court the
first thing it finds is that standing still is safe and every step is a risk (docs/learning.md: every learner
and reward lever tried moved one dial between stepping-and-falling and standing). Sample-efficient legged RL
therefore often puts a periodic trajectory generator under the policy and lets the policy modulate it
(Iscen et al. 2018, "Policies Modulating Trajectory Generators"; Lee et al. 2020, ANYmal's foot-height
generator under a learned policy). The generator here only *steps in place* — it sways the body over one foot
and lifts the other, alternately, with no stride and no turn — so walking forward, steering and balancing are
still the policy's to learn; what it is spared is discovering the rhythm of lifting feet at all.

The shape is the scripted turning step's (:func:`wildwalk.robot.motions.turn_step`: lean over the stance foot by
hip and ankle roll, lift the swing leg by hip pitch h, knee 2h, ankle pitch h) made smooth and periodic:

    s = sin φ,  φ the gait clock's phase (the observation carries sin φ, cos φ)
    sway  d = sway · s                        (hip rolls += d, ankle rolls += ankle_sway · d; d > 0: over the left foot)
    lift  right leg by lift · max(0, s), left leg by lift · max(0, −s)

so the right foot is in the air while the body leans over the left, and half a period later the mirror image —
which is what the mirrored transitions (:mod:`wildwalk.task.mirror`, a half-period clock shift) assume. It is
internal time, not a sensor: the same offsets run on the real robot, through the same filter and safe ranges.
"""

from __future__ import annotations

import numpy as np

from wildwalk.robot.joint_limits import JOINT_NAMES, NUM_JOINTS
from wildwalk.robot.motions import lifted, shifted

_HIP_PITCHES = [JOINT_NAMES.index(n) for n in ("l_hip_pitch", "r_hip_pitch")]
_ANKLE_PITCHES = [JOINT_NAMES.index(n) for n in ("l_ank_pitch", "r_ank_pitch")]
_L_HIP_YAW, _R_HIP_YAW = JOINT_NAMES.index("l_hip_yaw"), JOINT_NAMES.index("r_hip_yaw")


def stepping_offsets(phase: float, lift: float, sway: float, ankle_sway: float = 1.0, swing: float = 0.0,
                     turn: float = 0.0) -> np.ndarray:
    """The generator's joint offsets (radians, actuator order) at clock phase ``phase`` (radians). ``swing`` > 0
    adds a stride: both hip pitches by −swing · cos φ and both ankle pitches by the opposite, which (the legs'
    pitch axes being mirror images) swings one leg forward and the other back, a quarter period after the lift,
    so the lifted foot lands ahead; the ankles keep the soles level.

    ``turn`` ≠ 0 makes the rhythm walk a curve (> 0 to the left): the left hip yaw by −turn · cos φ, the right by
    +turn · cos φ. Each stance hip then twists while its foot is planted (the left one over φ ∈ (0, π), when the
    right foot is up) and untwists in the air, the scripted turning step's motion (motions.turn_step) spread over
    the cycle. Why: a blind robot walking straight meets a wall of a 4 × 4 m court within seconds, and the
    teleport-trained walker keeps off them by circling (about 0.65 m radius); a curve in the rhythm gives a
    reset-free learner that circle from its first steps. Half a period later the offsets are the mirror image of
    those of the opposite turn, so mirrored transitions stay true when the turn's side is drawn at random."""
    s = float(np.sin(phase))
    out = shifted(np.zeros(NUM_JOINTS), sway * s, ankle_sway)
    out = lifted(out, "right", lift * max(0.0, s))
    out = lifted(out, "left", lift * max(0.0, -s))
    if swing:
        c = swing * float(np.cos(phase))
        out[_HIP_PITCHES] -= c
        out[_ANKLE_PITCHES] += c
    if turn:
        t = turn * float(np.cos(phase))
        out[_L_HIP_YAW] -= t
        out[_R_HIP_YAW] += t
    return out


def offset_bound(lift: float, sway: float, ankle_sway: float = 1.0, swing: float = 0.0, turn: float = 0.0
                 ) -> np.ndarray:
    """The largest |offset| per joint the rhythm can add at any phase (radians; an upper bound).

    Why: the offsets are added before the action filter, so a command may move a joint by (1 − α)·(range + this)
    in one tick, and the real robot's safety layer must allow that much or it would clamp commands the simulation
    sent unchanged (:meth:`wildwalk.robot.safety.SafetyConfig.for_task`). The lift and sway part is linear in
    sin φ on each half of the cycle, so its largest size is at sin φ = ±1; the stride and curve part (∝ cos φ) is
    largest at φ = 0; their sum bounds the whole (triangle inequality)."""
    lift_and_sway = np.maximum(np.abs(stepping_offsets(np.pi / 2, lift, sway, ankle_sway)),
                               np.abs(stepping_offsets(-np.pi / 2, lift, sway, ankle_sway)))
    return lift_and_sway + np.abs(stepping_offsets(0.0, 0.0, 0.0, ankle_sway, swing, turn))
