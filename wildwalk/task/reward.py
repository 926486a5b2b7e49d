"""The reward the agent is paid, whole: :class:`RewardFunction` turns what the task measures (estimated velocity,
support height, gravity direction, heading change, the fall flag) into each step's reward; the env only measures.

    r = w_velocity · clip(mean_500ms(gate · v_forward), 0, v_max)    velocity: paid for forward motion only
      + w_upright  · clip((up_z − cos θ_max) / (1 − cos θ_max), 0, 1)   upright: 1 vertical, 0 at the threshold
      − w_turning  · (1 − cos Δψ_500ms)                               no turning: ≈ Δψ²/2, small turns ~free
      − w_tilt_rate · (ω_x² + ω_y²)                                   a steady torso: gyro roll and pitch rates
      + w_step · clip(sin φ · Δz_feet / step_clearance, −1, 1)        stepping: the feet follow the gait clock
      − fall_penalty                                                  on the step that ends the episode by a fall

Why the gate: the no-slip estimate measures how the legs move under the torso, which is the body's motion only
while a foot stands on the ground below it. Two cheap ways to make it read "forward" were found by every DMPO run
without it (docs/learning.md): *diving* — the torso really moves forward while the robot topples (0.3-0.6 m/s for
the 12-18 steps of a fall, worth about as much to a γ = 0.99 agent as standing for the rest of the episode) — and
*sitting and pedalling* — torso 0.126 m above the floor against a wall, feet waving in the air, estimate
0.1-0.2 m/s while the robot does not move. So each step's estimate is multiplied, before the 0.5 s mean, by

    gate = ramp(support height: 0 at 0.16 m, 1 at 0.20 m) · ramp(tilt: 1 at 20°, 0 at 35°)

where the support height is how far the lowest sole point lies below the torso (forward kinematics of the measured
joints in the heading frame; walk-ready 0.245 m, the scripted gait's stance ≥ 0.22 m, a squat-and-lean 0.23 m) and
the tilt is the orientation estimate's. Walking upright is paid in full; a sitting robot cannot have a foot 0.16 m
below its torso, and a dive is past 30° before it is fast. Both inputs are sensor-derived: the same code runs on
the real OP3.

The fall penalty (``TaskConfig.fall_penalty``, charged on the step whose IMU tilt ends the episode) is
not one of the paper's three terms: termination alone costs only the reward the episode would still have earned.
It is there for agents that learn to lunge — stumble forward fast for a second and fall, which pays more per step
than standing while it lasts. It is as sensor-derived as the termination itself.

Sitting is not a fall (the torso can stay within 60° of vertical with the robot on its bottom), so the upright
term alone pays a seated robot almost as much as a standing one, and a run that found the floor stayed there:
pink-e's final policy sat on the open floor for whole episodes (support height 0.04 m, tilt 38°, no fall, the
upright term its only income; docs/learning.md). ``TaskConfig.stance_gates_upright`` scales the upright term by
the same stance ramp as the velocity gate, so only standing on its feet pays for being upright. Off by default:
the paper's upright term is the orientation alone.

The tilt-rate penalty (``TaskConfig.w_tilt_rate``, off by default: not one of the paper's terms) charges the
square of the torso's roll and pitch rates, as the gyro measures them — the base angular-velocity penalty of most
legged-locomotion rewards. Without it nothing in the reward tells a steady gait from one that rocks the torso by
a radian a second and falls a few seconds later: both are paid the same until the fall. Reset-free gaits learnt
without it rock at 0.8-1.4 rad/s RMS about each axis (10-episode evaluations) and fall in every direction;
the square leaves the small rates of a steady walk almost free (0.3 rad/s costs 0.09·w) and makes rocking dear.

The stepping term (``TaskConfig.w_step``, off by default: not one of the paper's terms) pays the feet for taking
turns with the gait clock (``clock_period_s``, an input of the policy): in the first half of each period the right
foot should be the lifted one, in the second half the left. Δz_feet is the right sole's lowest point above the
left's (forward kinematics of the measured joints in the heading frame, as for the support height), φ the clock's
phase; sin φ · Δz_feet is positive while the lifted foot is the one the clock asks for, and a lift of
``step_clearance`` (3 cm) counts in full. Standing on both feet earns 0, stepping in time up to ``w_step``, against
the clock as much less. Why: without it reset-free agents stand for tens of thousands of env steps before stepping
emerges, and the velocity term pays nothing for the step cycle that walking is built from until it
carries the torso forward; this is the periodic, contact-phase reward that bipedal learning uses (Siekmann et al.
2021, "Sim-to-Real Learning of All Common Bipedal Gaits via Periodic Reward Composition"), from the OP3's encoders
and IMU only. It is mirror-invariant: the mirror swaps the feet (Δz → −Δz) and shifts the clock by half a period
(sin φ → −sin φ), so a mirrored transition keeps its reward. Small against walking (0.1 at most, like the upright
term; walking 0.25 m/s pays 0.75): stepping in place must not pay like walking.

Why these weights (defaults in :class:`wildwalk.task.config.TaskConfig`):

- ``w_velocity = 1.5`` per m/s, clipped at 0.5 m/s. An OP3 walking briskly, 0.2-0.3 m/s (roughly half its
  height per second), then earns 0.30-0.45 per step; with the upright term a good straight walk lands near
  0.4-0.55 per step — the order of the 0.408 per step the paper's real robot earned with its final policy.
  (Measured in simulation: a scripted open-loop gait at 0.10-0.13 m/s earns 0.25-0.29 per step, standing still
  0.10 — ``python -m wildwalk.task.velocity_eval --walk``.) Negative (backward) velocity earns nothing rather
  than a penalty, as in the paper ("paid for positive forward velocity"): the no-slip estimate is noisy and a
  penalty would mostly punish sway. The clip bounds what a spurious estimate (a foot that slips, or kicks in the
  air) can pay.
- The velocity is averaged over the last ``velocity_window_s`` (0.5 s, ten control steps) *before* it is clipped:
  net forward motion is paid, sway is not. Clipping each 50 ms estimate instead pays for any oscillation — the
  backward half earns nothing, the forward half earns — and the per-step no-slip estimate of a robot rocking on
  the spot has a standard deviation of about 0.2 m/s. Measured on a DMPO blind agent that had learned to stand in
  place (true speed −0.004 m/s): per-step clipping paid it 0.10 m/s of "forward speed" (0.15 per step, more than
  its upright term, about what walking at 0.1 m/s pays), the 0.5 s mean 0.045 m/s (mostly the estimate's
  +0.03 m/s bias). With per-step clipping, walking hardly earned more than vibrating in place.
- ``w_upright = 0.1``: standing still must pay clearly less than walking (0.1 against ≈ 0.4) or the agent settles
  for standing, but more than lying (0). It is the first thing a random policy can learn (the paper's robot first
  learned to stay up), and it keeps each step of a surviving episode positive so that not falling is worth it.
  It is scaled to reach 0 exactly at the termination threshold, so the term is continuous with termination.
- ``w_turning = 2.0`` on (1 − cos Δψ) over 500 ms. The paper penalises only *large* heading changes: it wants no
  tight circles, and accepts the wide circles that a closed court encourages. 1 − cos is quadratic for small
  angles: a 1.5 m-radius circle at 0.2 m/s (Δψ = 0.067 rad per 500 ms) costs 0.004 per step, a 0.3 m-radius circle
  at the same speed (Δψ = 0.33) costs 0.11 — a quarter of a good walk's reward — and spinning on the spot at
  2 rad/s (Δψ = 1 rad) costs 0.92, more than anything walking can earn.
"""

from __future__ import annotations

import collections
import dataclasses
import math

from wildwalk.task.config import TaskConfig


@dataclasses.dataclass(frozen=True)
class RewardTerms:
    """The unweighted terms: velocity in m/s (clipped), upright in [0, 1], turning in [0, 2], tilt rate in
    (rad/s)² (the squared roll-and-pitch rate), step in [−1, 1] (the feet with the gait clock)."""

    velocity: float
    upright: float
    turning: float
    tilt_rate: float = 0.0
    step: float = 0.0


def velocity_term(forward_velocity: float, max_speed: float) -> float:
    """Estimated forward speed (m/s, heading frame) clipped to [0, max_speed]: only forward motion is paid."""
    if not math.isfinite(forward_velocity):
        return 0.0
    return float(min(max(forward_velocity, 0.0), max_speed))


class ForwardSpeedWindow:
    """Mean of the estimated forward speed over the last ``steps`` control steps (fewer at an episode start):
    what the velocity term clips, so that net forward motion is paid and sway is not (module docstring)."""

    def __init__(self, steps: int):
        if steps < 1:
            raise ValueError(f"steps must be >= 1, got {steps}")
        self._values: collections.deque[float] = collections.deque(maxlen=int(steps))

    def reset(self) -> None:
        self._values.clear()

    def update(self, forward_velocity: float) -> float:
        """Add this step's estimate (a non-finite one counts as 0: unknown pays nothing); return the mean."""
        v = float(forward_velocity)
        self._values.append(v if math.isfinite(v) else 0.0)
        return float(sum(self._values) / len(self._values))


def _ramp(x: float, zero: float, full: float) -> float:
    """0 at ``zero``, 1 at ``full``, linear between and clipped outside (either direction)."""
    if not math.isfinite(x):
        return 0.0
    return float(min(max((x - zero) / (full - zero), 0.0), 1.0))


def stance(support_height: float, config: TaskConfig) -> float:
    """How plausibly a foot stands on the ground under the torso, in [0, 1]: 0 at ``stance_zero_height`` (sitting),
    1 from ``stance_full_height`` (walk-ready is 0.245 m). ``support_height`` is sensor-derived (FK, orientation)."""
    return _ramp(support_height, config.stance_zero_height, config.stance_full_height)


def velocity_gate(support_height: float, inclination: float, config: TaskConfig) -> float:
    """How much of this step's estimated velocity counts, in [0, 1]: 1 while the robot can be on its feet, 0 when
    the no-slip estimate cannot be trusted as walking (module docstring, "Why the gate").

    ``support_height``: the lowest sole point's depth below the torso by forward kinematics (m);
    ``inclination``: the torso's tilt from vertical by the orientation estimate (rad). Both are sensor-derived."""
    tilt = _ramp(inclination, config.gate_zero_tilt, config.gate_full_tilt)
    return stance(support_height, config) * tilt


def upright_term(up_z: float, max_inclination: float) -> float:
    """1 with the torso vertical, falling linearly in cos(inclination) to 0 at the fall threshold, 0 beyond."""
    c = math.cos(max_inclination)
    return float(min(max((up_z - c) / (1.0 - c), 0.0), 1.0))


def roll_pitch_rate(gyro) -> float:
    """√(ω_x² + ω_y²) of a body-frame gyro reading (rad/s): the ``tilt_rate`` the reward takes."""
    return math.hypot(float(gyro[0]), float(gyro[1]))


def tilt_rate_term(tilt_rate: float) -> float:
    """ω_x² + ω_y² from the roll-and-pitch rate's magnitude ``tilt_rate`` (rad/s); 0 for a non-finite reading (a
    fault pays nothing either way: the step is not learned from)."""
    return float(tilt_rate * tilt_rate) if math.isfinite(tilt_rate) else 0.0


def step_term(foot_height_difference: float, clock_sin: float, clearance: float) -> float:
    """clip(sin φ · Δz_feet / clearance, −1, 1): +1 while the clock's foot is lifted by ``clearance`` or more (the
    right foot in the first half-period, sin φ > 0), −1 for the other foot; 0 for a non-finite reading."""
    x = float(clock_sin) * float(foot_height_difference) / clearance
    return float(min(max(x, -1.0), 1.0)) if math.isfinite(x) else 0.0


def turning_term(heading_change: float) -> float:
    """1 − cos(heading change over the window): ≈ Δψ²/2, so small heading changes cost almost nothing."""
    return float(1.0 - math.cos(heading_change))


@dataclasses.dataclass(frozen=True)
class PaidReward:
    """One step's reward as the agent is paid it, with every part it is made of (for tests, logs and info).

    ``gate``: the share of this step's velocity estimate that counts; ``window_speed``: the mean gated estimate
    over the velocity window (m/s), before the clip; ``terms``: the three unweighted terms (``terms.velocity`` is
    ``window_speed`` clipped); ``fall_penalty``: what was charged for a fall this step (0 on other steps)."""

    reward: float
    terms: RewardTerms
    gate: float
    window_speed: float
    fall_penalty: float


class RewardFunction:
    """The reward the env pays, computed from what the task measures, one control step at a time.

    Its only state is the velocity window, so one instance serves one episode stream: :meth:`reset` at every
    episode start, :meth:`step` after every control step. Everything the formula in the module docstring needs
    goes in as a number, so the whole reward — gate, window, clip, upright, turning, fall penalty — is tested here
    and the env only measures."""

    def __init__(self, config: TaskConfig, control_dt: float):
        self.config = config
        self.window_steps = max(1, int(round(config.velocity_window_s / control_dt)))
        self._window = ForwardSpeedWindow(self.window_steps)

    def reset(self) -> None:
        self._window.reset()

    def step(self, forward_velocity: float, support_height: float, up_z: float, heading_change: float,
             terminated: bool, sensor_fault: bool = False, tilt_rate: float = 0.0,
             foot_height_difference: float = 0.0, clock_sin: float = 0.0) -> PaidReward:
        """This step's reward.

        ``forward_velocity``: the no-slip estimate's forward component (m/s, heading frame); ``support_height``:
        the lowest sole point's depth below the torso (m); ``up_z``: cos(tilt) from the orientation estimate;
        ``heading_change``: the gyro-integrated heading change over the heading window (rad); ``terminated``:
        this step ended the episode in a fall (the fall penalty is charged); ``sensor_fault``: the frame cannot be
        trusted, and nothing is paid (the episode is cut and never learned from); ``tilt_rate``: the gyro's roll and
        pitch rate, √(ω_x² + ω_y²) in rad/s; ``foot_height_difference``: the right sole's lowest point above the
        left's (m, heading frame); ``clock_sin``: sin of the gait clock's phase in this step's observation."""
        config = self.config
        tilt = math.acos(max(-1.0, min(1.0, up_z))) if math.isfinite(up_z) else math.inf
        gate = velocity_gate(support_height, tilt, config)
        window_speed = self._window.update(gate * float(forward_velocity))
        upright = upright_term(up_z, config.max_inclination)
        if config.stance_gates_upright:
            upright *= stance(support_height, config)
        terms = RewardTerms(
            velocity=velocity_term(window_speed, config.max_reward_speed),
            upright=upright,
            turning=turning_term(heading_change),
            tilt_rate=tilt_rate_term(tilt_rate),
            step=step_term(foot_height_difference, clock_sin, config.step_clearance),
        )
        if sensor_fault:
            return PaidReward(0.0, terms, gate, window_speed, 0.0)
        reward = (config.w_velocity * terms.velocity + config.w_upright * terms.upright
                  - config.w_turning * terms.turning - config.w_tilt_rate * terms.tilt_rate
                  + config.w_step * terms.step)
        penalty = float(config.fall_penalty) if terminated else 0.0
        return PaidReward(float(reward - penalty), terms, gate, window_speed, penalty)


def as_dict(terms: RewardTerms) -> dict[str, float]:
    return {k: float(v) for k, v in dataclasses.asdict(terms).items()}
