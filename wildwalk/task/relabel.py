"""The reward recomputed from a stored episode, by the same code that paid it: relabelling old data with a new reward.

Why this is possible at all: the reward is computed from sensors only (:mod:`wildwalk.task.reward`), so an episode
file that keeps what the reward read can be paid again under other weights, gates or penalties — an episode of an
earlier run, simulated or real, becomes data for a run with a changed reward.

Two sources of the reward's inputs, best first:

1. **Exact** — the env reports, every step, the very numbers it hands :meth:`RewardFunction.step`
   (:data:`REWARD_INPUTS`, float64, in ``info[STEP_ARRAYS]["reward_inputs"]``); the actor stores them in the episode
   file (``Episode.extras["reward_inputs"]``, member ``extra.reward_inputs``). Replaying them through a fresh
   :class:`RewardFunction` reproduces the env's own rewards bit for bit under the same settings.
2. **From the proprio observation** — for episode files written before the reward's inputs were stored. The
   observation (:mod:`wildwalk.task.history`) holds the newest velocity estimate, gravity direction, joint positions
   and the heading change's (cos, sin), all float32: the forward velocity, cos(tilt) and heading change are read
   off it, and the support height is recomputed by the same forward kinematics and contact rule from the joint
   positions and gravity of this and the previous step. Equal to the env's inputs up to float32 rounding (rewards
   agree to about 1e-5; a tie between two sole points can pick the other contact, a rarer, still small, change).

What relabelling cannot change: what the episode *measured* and *how it ended*. The heading change is over the
prior run's ``heading_window_s``, the velocity estimate is the no-slip estimate of its time, and the episode ended
where its own ``max_inclination`` and step limit ended it (termination stays as stored; a changed
``max_inclination`` changes only the upright term). Sensor-fault (invalid) episodes are never relabelled — they are
never trained on.
"""

from __future__ import annotations

import math

import numpy as np

from wildwalk.robot.base import CONTROL_DT
from wildwalk.task.config import TaskConfig
from wildwalk.task.reward import RewardFunction, roll_pitch_rate

# The per-step numbers RewardFunction.step takes, in its argument order (the flags as 0.0 / 1.0). Files written
# before later columns were stored hold a prefix of them: they relabel as long as the terms those columns feed are
# off (``_LATER_COLUMNS``: the columns added, oldest first, each with the TaskConfig weight that needs it).
REWARD_INPUTS = ("forward_velocity", "support_height", "up_z", "heading_change", "terminated", "sensor_fault",
                 "tilt_rate", "foot_height_difference", "clock_sin")
_LATER_COLUMNS = ((6, "w_tilt_rate"), (7, "w_step"))  # (columns stored before it, the weight that needs it)
EXTRA_KEY = "reward_inputs"  # the episode's extras member holding them: (T, len(REWARD_INPUTS)) float64

# The TaskConfig fields the reward function reads: what relabelling recomputes (provenance lists the changed ones).
REWARD_FIELDS = ("w_velocity", "max_reward_speed", "velocity_window_s", "w_upright", "w_turning", "fall_penalty",
                 "stance_full_height", "stance_zero_height", "gate_full_tilt", "gate_zero_tilt",
                 "stance_gates_upright", "max_inclination", "w_tilt_rate", "w_step", "step_clearance")
# Fields that shape what was measured: a prior episode measured under other values cannot be paid as this run pays.
MEASUREMENT_FIELDS = ("heading_window_s", "history_length")


def reward_inputs(forward_velocity: float, support_height: float, up_z: float, heading_change: float,
                  terminated: bool, sensor_fault: bool, tilt_rate: float = 0.0, foot_height_difference: float = 0.0,
                  clock_sin: float = 0.0) -> np.ndarray:
    """One step's :data:`REWARD_INPUTS` as the float64 row the env reports and the episode file stores."""
    return np.array([forward_velocity, support_height, up_z, heading_change, float(terminated),
                     float(sensor_fault), tilt_rate, foot_height_difference, clock_sin], dtype=np.float64)


def missing_for(inputs: np.ndarray, config: TaskConfig) -> str | None:
    """The weight that stored reward inputs with fewer columns than :data:`REWARD_INPUTS` cannot pay (None: they can
    be paid under ``config`` exactly, the missing columns feeding only terms that are off)."""
    columns = np.shape(inputs)[1] if np.ndim(inputs) == 2 else len(REWARD_INPUTS)
    for stored_before, weight in _LATER_COLUMNS:
        if columns <= stored_before and getattr(config, weight) != 0.0:
            return weight
    return None


def relabel(inputs: np.ndarray, config: TaskConfig, control_dt: float = CONTROL_DT) -> np.ndarray:
    """The (T,) float32 rewards one episode earns under ``config``, from its (T, 9) reward inputs (or an older
    file's first 6 or 7), step by step through a fresh :class:`RewardFunction` — the env's own reward code, velocity
    window and all."""
    inputs = np.asarray(inputs, dtype=np.float64)
    if inputs.ndim == 2 and inputs.shape[1] in {stored_before for stored_before, _ in _LATER_COLUMNS}:
        weight = missing_for(inputs, config)
        if weight is not None:
            raise ValueError(f"reward inputs stored with {inputs.shape[1]} columns cannot be paid with {weight} "
                             f"{getattr(config, weight)}; relabel from the proprio observation instead")
        inputs = np.concatenate([inputs, np.zeros((len(inputs), len(REWARD_INPUTS) - inputs.shape[1]))], axis=1)
    if inputs.ndim != 2 or inputs.shape[1] != len(REWARD_INPUTS):
        raise ValueError(f"reward inputs must be (T, {len(REWARD_INPUTS)}), got shape {inputs.shape}")
    if not np.all(np.isfinite(inputs)):
        raise ValueError("reward inputs hold non-finite values")
    reward = RewardFunction(config, control_dt)
    reward.reset()
    out = [reward.step(float(v), float(h), float(u), float(d), bool(t), sensor_fault=bool(f),
                       tilt_rate=float(w), foot_height_difference=float(dz), clock_sin=float(c)).reward
           for v, h, u, d, t, f, w, dz, c in inputs]
    return np.asarray(out, dtype=np.float32)


def rewards_paid_now(extras: dict, length: int, config: TaskConfig) -> np.ndarray | None:
    """The (T,) float32 rewards an episode of ``length`` steps earns under ``config``, recomputed from the reward
    inputs its ``extras`` keep; None where they cannot be (a file without them, or with too few columns for
    ``config``): such an episode keeps the rewards it was stored with."""
    stored = extras.get(EXTRA_KEY)
    if stored is None or missing_for(stored, config) is not None or len(stored) != length:
        return None
    return relabel(stored, config).astype(np.float32)


def inputs_from_proprio(proprio: np.ndarray, discounts: np.ndarray, history_length: int,
                        clock: bool = False) -> np.ndarray:
    """Approximate (T, 9) reward inputs of an episode from its (T + 1, P) proprio observations (module docstring,
    source 2). ``discounts`` give the termination flags; the episode must be valid (no sensor fault). ``clock``:
    the observations end with the gait clock's (sin, cos) (``task.clock_period_s`` > 0): the stepping term reads the
    sin."""
    from wildwalk.task.attitude import tilt_matrix_of_gravity
    from wildwalk.task.history import newest_entries, proprio_layout, proprio_size
    from wildwalk.task.velocity import LegKinematics, contact_point, foot_height_difference

    proprio = np.asarray(proprio, dtype=np.float64)
    if proprio.ndim != 2 or proprio.shape[1] != proprio_size(history_length, clock):
        raise ValueError(f"proprio must be (T+1, {proprio_size(history_length, clock)}) for history length "
                         f"{history_length}{' with the gait clock' if clock else ''}, got shape {proprio.shape}")
    joints, gravity, velocity, gyro = (newest_entries(proprio, history_length, name)
                                       for name in ("joint_pos", "gravity", "velocity", "gyro"))
    cos_sin = proprio[:, proprio_layout(history_length)["heading_change"]]
    kinematics = LegKinematics()
    points = [kinematics.points_in_torso(q) @ tilt_matrix_of_gravity(g).T for q, g in zip(joints, gravity, strict=True)]
    rows = []
    for t in range(1, len(proprio)):
        height = float(-points[t][contact_point(points[t], points[t - 1]), 2])
        heading = math.atan2(float(cos_sin[t, 1]), float(cos_sin[t, 0]))
        rows.append(reward_inputs(float(velocity[t, 0]), height, float(-gravity[t, 2]), heading,
                                  terminated=float(discounts[t - 1]) == 0.0, sensor_fault=False,
                                  tilt_rate=roll_pitch_rate(gyro[t]),
                                  foot_height_difference=foot_height_difference(points[t], kinematics.foot_of_point),
                                  clock_sin=float(proprio[t, -2]) if clock else 0.0))
    return np.array(rows, dtype=np.float64).reshape(len(proprio) - 1, len(REWARD_INPUTS))
