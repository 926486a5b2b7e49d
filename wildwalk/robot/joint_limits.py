"""Safe joint ranges for the learned policy and the walk-ready pose, in the MuJoCo model's sign convention.

Why these ranges: the paper limits every joint so that random exploration cannot drive the robot into
self-collisions that break servos. We start from the ranges DeepMind used on the OP3 (NeRF2Real, Table V, given
for the left side) and translate each into the Menagerie model's convention, which was checked joint by joint in
simulation (forward kinematics, ``tests/robot/test_joint_limits.py``):

=============  ======================================  ==========================  ==========================
joint          what +q does in the model               left (lower, upper)         right (lower, upper)
=============  ======================================  ==========================  ==========================
head_pan       look left                               (-0.79, 0.79)               —
head_tilt      nose up (camera looks up)               (-0.79, 0.00)  [1]          —
sho_pitch      L: arm back / R: arm forward            (-0.785, 0.785)             (-0.785, 0.785)
sho_roll       L: arm down to body / R: arm up         (0.00, 0.80)                (-0.80, 0.00)
elbow          L: forearm out / R: forearm in          (-0.80, 0.20)               (-0.20, 0.80)
hip_yaw        toe inwards                             (-0.30, 0.30)               (-0.30, 0.30)
hip_roll       foot moves -y (L inwards, R outwards)   (-0.40, 0.00)  [2]          (0.00, 0.40)
hip_pitch      L: leg back / R: leg forward            (-1.57, 0.45)  [3]          (-0.45, 1.57)
knee           L: flex / R: extend                     (-0.20, 2.00)               (-2.00, 0.20)
ank_pitch      L: toes up / R: toes down               (-0.25, 1.109)              (-1.109, 0.25)
ank_roll       foot sole tilts                         (-0.40, 0.40)               (-0.40, 0.40)
=============  ======================================  ==========================  ==========================

Notes where the published numbers were changed:

[1] head_tilt: DeepMind's (-0.79, -0.157) keeps the head always looking down (they pushed a ball); the sign
    matches the model (negative = down) but it excludes the walk-ready head angle 0.0, so the upper bound is 0.0.
[2] hip_roll: DeepMind's (-0.4, -0.1), read in the model's sign (left + = adduction; the other sign would keep the
    legs always crossed), keeps the legs spread by at least 0.1 rad, which excludes the walk-ready hip roll -0.04.
    We allow abduction up to 0.4 rad and no adduction past straight (0.0): in simulation the feet then keep a
    1.5 cm gap (walk-ready legs, both hips at 0.0), while 0.1 rad adduction would make them overlap by 1.2 cm.
    (With both hips yawed fully in or out the feet can still touch; foot-foot contact is simulated.)
[3] hip_pitch: the model's left hip pitch is positive backwards (extension) while DeepMind's interval is
    flexion-positive, so the left interval is theirs negated (the walk-ready flexion -0.56 is then inside).
    Knee and ankle pitch match DeepMind's sign on the left as published.

Right-side ranges mirror the left: every right joint axis in the model is the mirror image (y -> -y) of its left
counterpart, and a reflection reverses the sense of rotation, so the mirrored motion of left angle q is right angle
-q (the walk-ready pose shows it: hip pitch -0.56 / +0.56). Each right interval is therefore the left one negated.

The whole walk-ready pose (ROBOTIS page 9) lies inside these ranges. The stand-up motions (pages 122 and 123) do
NOT: their arms swing to ±1.6-2.1 rad at the shoulders and the knees fold to ±2.46 rad to push the body up. They
are the manufacturer's scripted motions, played by the action module on the real robot without the policy's
limits, so ``SimOP3.stand_up`` plays them raw (clipped only to the actuators' ±π ctrlrange). Only the policy's
targets go through :func:`clip`.
"""

from __future__ import annotations

import numpy as np

from wildwalk.robot.base import JOINT_NAMES, NUM_JOINTS

# (lower, upper) per joint, model convention, in JOINT_NAMES order.
_RANGES: dict[str, tuple[float, float]] = {
    "head_pan": (-0.79, 0.79),
    "head_tilt": (-0.79, 0.0),
    "l_sho_pitch": (-0.785, 0.785),
    "l_sho_roll": (0.0, 0.8),
    "l_el": (-0.8, 0.2),
    "r_sho_pitch": (-0.785, 0.785),
    "r_sho_roll": (-0.8, 0.0),
    "r_el": (-0.2, 0.8),
    "l_hip_yaw": (-0.3, 0.3),
    "l_hip_roll": (-0.4, 0.0),
    "l_hip_pitch": (-1.57, 0.45),
    "l_knee": (-0.2, 2.0),
    "l_ank_pitch": (-0.25, 1.109),
    "l_ank_roll": (-0.4, 0.4),
    "r_hip_yaw": (-0.3, 0.3),
    "r_hip_roll": (0.0, 0.4),
    "r_hip_pitch": (-0.45, 1.57),
    "r_knee": (-2.0, 0.2),
    "r_ank_pitch": (-1.109, 0.25),
    "r_ank_roll": (-0.4, 0.4),
}
assert tuple(_RANGES) == JOINT_NAMES

JOINT_LOWER: np.ndarray = np.array([_RANGES[n][0] for n in JOINT_NAMES], dtype=np.float64)
JOINT_UPPER: np.ndarray = np.array([_RANGES[n][1] for n in JOINT_NAMES], dtype=np.float64)
JOINT_LOWER.setflags(write=False)
JOINT_UPPER.setflags(write=False)

# ROBOTIS action page 9 "walk ready" (also NeRF2Real's reference pose), radians, JOINT_NAMES order.
WALK_READY: np.ndarray = np.array(
    [0.04, 0.00,
     -0.09, 0.79, -0.79,
     0.09, -0.80, 0.79,
     0.0, -0.04, -0.56, 1.06, 0.64, -0.04,
     0.0, 0.04, 0.56, -1.06, -0.64, 0.04],
    dtype=np.float64,
)  # fmt: skip
WALK_READY.setflags(write=False)

assert JOINT_LOWER.shape == JOINT_UPPER.shape == WALK_READY.shape == (NUM_JOINTS,)
assert np.all(JOINT_LOWER < JOINT_UPPER)
assert np.all((JOINT_LOWER <= WALK_READY) & (WALK_READY <= JOINT_UPPER)), "walk-ready must be reachable"


def clip(joint_targets: np.ndarray) -> np.ndarray:
    """Joint targets clipped into the safe ranges (a new float64 array; NaN stays NaN for the caller to catch)."""
    q = np.asarray(joint_targets, dtype=np.float64)
    if q.shape != (NUM_JOINTS,):
        raise ValueError(f"joint targets must have shape ({NUM_JOINTS},), got {q.shape}")
    return np.clip(q, JOINT_LOWER, JOINT_UPPER)
