"""The task: everything the learner uses, computed from sensor frames, on the simulated and the real OP3 alike.

Modules (each one job; reward and termination are pure functions):

- ``config``      — :class:`TaskConfig`, every threshold and weight in one frozen, validated dataclass
- ``attitude``    — gravity direction, inclination, the yaw-free tilt: what the task may use of the IMU's estimate
- ``history``     — the 262-number proprioceptive observation of the paper's Table 1
- ``heading``     — heading by integrating the gyro (the real IMU reports no yaw), change over 500 ms
- ``velocity``    — no-slip body velocity from encoders + orientation by forward kinematics
- ``reward``      — velocity, upright and no-turning terms and their linear combination
- ``termination`` — inclination threshold (60°) and step limit
- ``actions``     — scaling into the safe joint ranges, exponential filter, clipping
- ``standup``     — fall detection from the IMU, ROBOTIS get-up pages 122/123, upright check, retries
- ``clock``       — experiment time as the paper defines it
- ``env``         — :class:`OP3CourtEnv`, the Gymnasium environment composing a Robot with all of the above
- ``standup_eval``, ``velocity_eval`` — the measurements (stand-up rate over random falls, velocity error)

Importing this package imports nothing heavy; ``wildwalk.task.env`` pulls in MuJoCo.
"""

from wildwalk.task.config import AGENTS, RESET_MODES, TaskConfig

__all__ = ["AGENTS", "RESET_MODES", "TaskConfig"]
