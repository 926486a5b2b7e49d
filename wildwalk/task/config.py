"""The task's configuration: every number the reward, termination, actions, stand-up and clock use, in one place.

Why one frozen dataclass: the reward weights and thresholds are the experiment's definition. Keeping them in one
immutable object, validated once, means a run's ``config.json`` states exactly what the robot was paid for, and no
module can quietly change a threshold another module relies on (e.g. the fall threshold is shared by termination,
the upright reward and the stand-up controller's fall detection, so "terminated" and "fallen" always agree).
"""

from __future__ import annotations

import dataclasses
import math

from wildwalk.errors import ConfigError
from wildwalk.robot.base import BATTERY_LIFE_S

AGENTS = ("vision", "pose", "blind")
RESET_MODES = ("standup", "teleport")
RESET_TURNS = ("random", "none")


# The settings that each put a stepping rhythm under the actions (any > 0: there is one; gait_ankle_sway only scales
# the sway). One list, so the check that refuses a rhythm without a clock and the env's "is there one" cannot differ.
RHYTHM_FIELDS = ("gait_lift", "gait_sway", "gait_swing", "gait_turn")


@dataclasses.dataclass(frozen=True)
class TaskConfig:
    """Defaults for the OP3 court task. Units: seconds, radians, metres, m/s.

    Reward (per 50 ms control step):  r = w_velocity · clip(mean over velocity_window_s of gate · v_fwd, 0, v_max)
                                        + w_upright · upright
                                        − w_turning · (1 − cos Δψ_500ms)
                                        − w_tilt_rate · (ω_x² + ω_y²)
                                        + w_step · clip(sin φ_clock · Δz_feet / step_clearance, −1, 1)
                                        − fall_penalty on the step that terminates the episode
    See :mod:`wildwalk.task.reward` for why these weights.
    """

    # --- observation (the paper's Table 1) ---
    history_length: int = 5  # 5-step histories
    heading_window_s: float = 0.5  # heading change over the last 500 ms
    # A gait clock: > 0 appends (sin, cos) of 2π·t/period (t: time since the episode began, counted in control
    # steps) to the proprio observation. Not in the paper's Table 1 (0 = off, the paper's 262 numbers). A phase
    # input lets a feed-forward policy express a periodic stepping pattern directly instead of having to find a
    # limit cycle through its own feedback; it is internal time, not a sensor, so it runs unchanged on hardware.
    clock_period_s: float = 0.0

    # --- reward ---
    w_velocity: float = 1.5  # per m/s of estimated forward speed: 0.2 m/s walk → 0.30 per step
    max_reward_speed: float = 0.5  # m/s; speeds above are not paid (no-slip estimate is unreliable there)
    velocity_window_s: float = 0.5  # the speed paid is the estimate's mean over this long: net motion, not sway
    w_upright: float = 0.1  # standing perfectly upright → 0.10 per step
    w_turning: float = 2.0  # × (1 − cos Δψ over 500 ms); spinning at 2 rad/s costs ≈ 0.92 per step
    # × the torso's squared roll-and-pitch rate (gyro x² + y², (rad/s)²): 0 is the paper's reward. See reward.py.
    w_tilt_rate: float = 0.0
    # × how far the feet follow the gait clock: sin φ (φ the clock's phase) times the right sole's height above the
    # left's, in units of step_clearance, clipped to ±1 (see reward.py). Needs the clock; 0 is the paper's reward.
    w_step: float = 0.0
    step_clearance: float = 0.03  # m: a foot this far above the other counts as a whole step
    # Velocity is paid only for motion made on its feet (see reward.velocity_gate): full weight while the lowest
    # sole point is ≥ stance_full_height below the torso (walk-ready: 0.245 m) and the torso within
    # gate_full_tilt of vertical, nothing at ≤ stance_zero_height (sitting: ≈ 0.12 m) or ≥ gate_zero_tilt (a dive).
    fall_penalty: float = 0.0  # subtracted on the step that ends the episode by a fall (IMU tilt past the limit)
    stance_full_height: float = 0.20  # m
    stance_zero_height: float = 0.16  # m
    gate_full_tilt: float = math.radians(20.0)
    gate_zero_tilt: float = math.radians(35.0)
    stance_gates_upright: bool = False  # True: the upright term is also scaled by the stance ramp (sitting pays 0)

    # --- termination and fall detection ---
    max_inclination: float = math.radians(60.0)  # torso tilt from vertical that ends an episode (= ROBOTIS's 60°)
    max_episode_steps: int = 1000  # 50 s at 20 Hz

    # --- actions ---
    action_filter: float = 0.64  # u_t = α u_{t−1} + (1 − α) a_t at 20 Hz: the 112 ms time constant of 0.8@40 Hz
    # The farthest a policy's target may be from walk-ready on any joint (radians; π: each joint's whole safe
    # range, the paper's setting). A narrower reach is safer and learns faster (wildwalk.task.actions).
    action_max_offset: float = math.pi
    # A stepping rhythm under the actions (wildwalk.task.gait_prior): > 0 adds, at the gait clock's phase, a lift
    # of the swing leg (hip pitch by this, knee twice, ankle pitch once; radians) and a sway of the body over the
    # stance foot (hip rolls by gait_sway, ankle rolls by gait_ankle_sway × that) to the policy's targets. Needs the
    # clock; 0 and 0 (off) are the paper's actions. gait_swing > 0 adds a stride (hip pitches ∓ this, a quarter
    # period after the lift; ankle pitches level the soles): the rhythm then walks forward, and the policy modulates
    # a gait instead of a step in place (PMTG, Iscen et al. 2018).
    gait_lift: float = 0.0
    gait_sway: float = 0.0
    gait_ankle_sway: float = 1.0
    gait_swing: float = 0.0
    # > 0 bends the rhythm's walk into a curve: the hip yaws twist by this (radians, the stance hip while its foot
    # is planted) each cycle, to a side drawn at random each episode, so that a blind robot circles clear of walls
    # it cannot see (wildwalk.task.gait_prior). Needs the clock; 0 (off) is the paper's actions.
    gait_turn: float = 0.0  # radians of stance hip-yaw twist per cycle (0.1: about 0.43 rad/s with zero actions)

    # --- resets ---
    reset_mode: str = "standup"  # "standup": reset-free, get up where it fell; "teleport": simulator reset
    standup_attempts: int = 3  # get-up attempts before giving up (then the simulator teleports; a human on hardware)
    standup_settle_s: float = 1.5  # at most this long waiting for the robot to come to rest before classifying
    standup_settle_gyro: float = 0.5  # rad/s: "at rest" when the gyro norm stays below this ...
    standup_settle_frames: int = 4  # ... for this many consecutive frames
    standup_upright_inclination: float = math.radians(25.0)  # stood up when the torso is within this of vertical
    standup_check_s: float = 0.5  # hold the final pose this long before judging whether it stood up
    # Reset-free only: after the stand-up (or a time-limit cut-off) turn in place by a random angle, so that an
    # episode does not start facing the wall the last one ended at (wildwalk.task.turn). "none": stay as it is.
    reset_turn: str = "random"
    turn_min_deg: float = 30.0
    turn_max_deg: float = 180.0
    turn_max_cycles: int = 12  # step cycles (about 0.9 s and 20-25 degrees each) at most per turn
    turn_abort_inclination: float = math.radians(30.0)  # stop turning when the torso tilts this far

    # --- experiment time (paper: includes get-ups, pauses between episodes, battery changes) ---
    inter_episode_pause_s: float = 1.0  # modelled pause per episode in simulation (weights sync, episode upload)
    battery_change_every_s: float = BATTERY_LIFE_S  # a battery lasts roughly 30 min on the real OP3
    battery_change_s: float = 0.0  # time one battery change takes; 0 disables the model (simulation default)

    # --- robustness ---
    frozen_sensor_frames: int = 20  # identical frames in a row (1 s) means the sensor stream is frozen

    @property
    def has_rhythm(self) -> bool:
        return any(getattr(self, n) > 0 for n in RHYTHM_FIELDS)

    def __post_init__(self) -> None:
        def positive(name: str) -> None:
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ConfigError(name, v, "a finite number > 0")

        def non_negative(name: str) -> None:
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ConfigError(name, v, "a finite number >= 0")

        def positive_int(name: str) -> None:
            v = getattr(self, name)
            if not (isinstance(v, int) and not isinstance(v, bool) and v > 0):
                raise ConfigError(name, v, "an integer > 0")

        for name in ("history_length", "max_episode_steps", "standup_attempts", "standup_settle_frames",
                     "frozen_sensor_frames", "turn_max_cycles"):
            positive_int(name)
        for name in ("heading_window_s", "max_reward_speed", "velocity_window_s", "stance_full_height",
                     "stance_zero_height", "gate_full_tilt", "gate_zero_tilt", "standup_settle_s",
                     "standup_settle_gyro", "standup_check_s", "battery_change_every_s", "turn_max_deg",
                     "turn_abort_inclination", "action_max_offset", "step_clearance"):
            positive(name)
        for name in ("w_velocity", "w_upright", "w_turning", "fall_penalty", "inter_episode_pause_s",
                     "battery_change_s", "clock_period_s", "w_tilt_rate", "w_step", "gait_lift", "gait_sway",
                     "gait_ankle_sway", "gait_swing", "gait_turn"):
            non_negative(name)
        rhythm = next((n for n in RHYTHM_FIELDS if getattr(self, n) > 0), None)
        if rhythm is not None and self.clock_period_s == 0:
            raise ConfigError(rhythm, getattr(self, rhythm),
                              "0 without the gait clock (set clock_period_s > 0 for a stepping rhythm)")
        if self.w_step > 0 and self.clock_period_s == 0:
            raise ConfigError("w_step", self.w_step, "0 without the gait clock (set clock_period_s > 0 to pay steps)")
        if not (isinstance(self.max_inclination, int | float) and 0 < self.max_inclination < math.pi / 2):
            raise ConfigError("max_inclination", self.max_inclination, "radians in (0, π/2)")
        if not (isinstance(self.standup_upright_inclination, int | float)
                and 0 < self.standup_upright_inclination < self.max_inclination):
            raise ConfigError("standup_upright_inclination", self.standup_upright_inclination,
                              f"radians in (0, max_inclination={self.max_inclination:.3f})")
        if not (isinstance(self.action_filter, int | float) and 0 <= self.action_filter < 1):
            raise ConfigError("action_filter", self.action_filter, "a number in [0, 1)")
        if not self.stance_zero_height < self.stance_full_height:
            raise ConfigError("stance_zero_height", self.stance_zero_height,
                              f"metres below stance_full_height={self.stance_full_height}")
        if not self.gate_full_tilt < self.gate_zero_tilt < math.pi / 2:
            raise ConfigError("gate_zero_tilt", self.gate_zero_tilt,
                              f"radians in (gate_full_tilt={self.gate_full_tilt:.3f}, π/2)")
        if not isinstance(self.stance_gates_upright, bool):
            raise ConfigError("stance_gates_upright", self.stance_gates_upright, "true | false")
        if self.reset_mode not in RESET_MODES:
            raise ConfigError("reset_mode", self.reset_mode, " | ".join(RESET_MODES))
        if self.reset_turn not in RESET_TURNS:
            raise ConfigError("reset_turn", self.reset_turn, " | ".join(RESET_TURNS))
        if not (isinstance(self.turn_min_deg, int | float) and 0 <= self.turn_min_deg <= self.turn_max_deg <= 360):
            raise ConfigError("turn_min_deg", self.turn_min_deg, f"degrees in [0, turn_max_deg={self.turn_max_deg}]")

    def replace(self, **changes: object) -> TaskConfig:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)
