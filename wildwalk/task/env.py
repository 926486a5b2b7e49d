"""``OP3CourtEnv``: the Gymnasium environment that composes a Robot (simulated or real) with the task.

The composition (dm_control style): the **robot** delivers sensor frames and takes joint targets; the **arena**
(court, textures, walls) lives inside the simulated robot; the **task** — this module and its siblings — turns
frames into observations, reward and termination, and actions into safe joint targets. Everything the agent is
given is computed from :class:`~wildwalk.robot.base.SensorFrame` s, with two labelled exceptions, both PRIVILEGED
and both available only on a simulator (:class:`SimulatorHooks`):

- the ``pose`` agent's observation (the paper's *pose* agent, given ground-truth position and orientation);
- ``info["eval"]``: evaluation metrics from the true state, never used for reward or termination.

Created by ``gymnasium.make("wildwalk/OP3Court-v0", agent="vision"|"pose"|"blind", context=..., location=...,
seed=..., reset_mode="standup"|"teleport")``, or directly with ``robot=`` any object implementing the Robot
protocol (a real OP3 through ROS) — the same task code then runs unchanged. ``config=TaskConfig(...)`` changes
reward weights, thresholds and the filter; ``sim_options={...}`` passes fields of ``SimConfig`` (court_size, ...).

Observation (``gymnasium.spaces.Dict``):

=========  ================  =======  =====================================================================
key        shape             dtype    contents
=========  ================  =======  =====================================================================
proprio    (262,)            float32  Table 1: 5-step histories + 500 ms heading change
                                      (layout: :data:`wildwalk.task.history.PROPRIO_LAYOUT`); (264,) with
                                      ``clock_period_s`` > 0: + (sin, cos) of the gait clock's phase
pixels     (2, 64, 64, 3)    uint8    the two most recent egocentric RGB frames, oldest first (vision only)
pose       (7,)              float32  PRIVILEGED true torso position (x, y, z in m, court centre at the
                                      origin) and orientation quaternion (w, x, y, z) (pose only)
=========  ================  =======  =====================================================================

Action: (20,) float32 in [-1, 1] — joint targets, scaled about the walk-ready pose into the safe ranges,
exponentially filtered and clipped (:mod:`wildwalk.task.actions`).

Episodes end by termination when the torso tilts past 60° (a fall) and by truncation at 1000 steps. With
``reset_mode="standup"`` (default, the paper's reset-free training) ``reset()`` after a fall runs the stand-up
controller and the next episode starts wherever the robot then is; ``"teleport"`` moves the simulated robot to a
new random standing pose instead. ``reset(seed=s)`` always starts a fresh experiment: robot re-seeded and placed
anew, experiment clock at zero — so seeded resets are reproducible.

``info`` keys: ``reward_terms`` (velocity, upright, turning, tilt_rate, step), ``step_arrays`` = {``reward_inputs``: the
float64 numbers the reward was computed from, which the actor stores so that the reward can be recomputed later},
``velocity_estimate`` (3,), ``heading_change``, ``inclination``, ``experiment_time``, ``sensor_fault`` (None or a
reason: NaN / frozen / clock stalled — the episode is truncated and must not be learned from), after reset
``standup`` (the stand-up report or None), and on a simulator ``eval`` = {forward_speed (true, m/s along the true
heading), position (3,), yaw (true heading), fell, wall_contact, experiment_time} (PRIVILEGED).
"""

from __future__ import annotations

import collections
import math
from typing import Any, Protocol, runtime_checkable

import gymnasium
import numpy as np
from gymnasium import spaces

from wildwalk.errors import ConfigError
from wildwalk.robot.base import NUM_JOINTS, Robot, SensorFrame
from wildwalk.robot.joint_limits import JOINT_LOWER, JOINT_UPPER, WALK_READY
from wildwalk.sim.locations import DEFAULT_CONTEXT, DEFAULT_LOCATION
from wildwalk.task import reward as reward_fns
from wildwalk.task import termination
from wildwalk.task.actions import SafeActionPipeline
from wildwalk.task.attitude import gravity_in_body, inclination, rotation_matrix, up_z, yaw_of
from wildwalk.task.clock import ExperimentClock
from wildwalk.task.config import AGENTS, TaskConfig
from wildwalk.task.gait_prior import stepping_offsets
from wildwalk.task.heading import HeadingEstimator, heading_change_features
from wildwalk.task.history import ProprioHistory, clock_features, clock_phase, proprio_size
from wildwalk.task.relabel import EXTRA_KEY as REWARD_INPUTS_KEY, reward_inputs
from wildwalk.task.standup import StandUpController, StandUpReport
from wildwalk.task.turn import TurnController, TurnReport
from wildwalk.task.velocity import VelocityEstimator
from wildwalk.types import STEP_ARRAYS

IMAGE_SHAPE = (64, 64, 3)
NUM_FRAMES = 2  # the two most recent camera frames
POSE_SIZE = 7


@runtime_checkable
class SimulatorHooks(Protocol):
    """PRIVILEGED: what only a simulated robot offers. The task uses it solely for the ``pose`` observation,
    ``info["eval"]`` and the teleport reset; a real robot does not implement it, and nothing else needs it."""

    def new_episode(self, teleport: bool) -> SensorFrame: ...

    def true_pose(self) -> tuple[np.ndarray, np.ndarray]: ...

    def true_velocity(self) -> np.ndarray: ...

    def wall_contact(self) -> bool: ...


class OP3CourtEnv(gymnasium.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(
        self,
        agent: str = "vision",
        context: str = DEFAULT_CONTEXT,
        location: str = DEFAULT_LOCATION,
        seed: int | None = None,
        reset_mode: str | None = None,
        config: TaskConfig | None = None,
        robot: Robot | None = None,
        render_mode: str | None = None,
        sim_options: dict[str, Any] | None = None,
    ):
        if agent not in AGENTS:
            raise ConfigError("agent", agent, " | ".join(AGENTS))
        if render_mode not in (None, "rgb_array"):
            raise ConfigError("render_mode", render_mode, "None | rgb_array")
        config = TaskConfig() if config is None else config
        if reset_mode is not None:
            config = config.replace(reset_mode=reset_mode)
        self.config = config
        self.agent = agent
        self.context, self.location = context, location
        self.render_mode = render_mode
        self._initial_seed = seed
        self._owns_robot = robot is None
        if robot is None:
            camera = agent == "vision" or render_mode == "rgb_array"
            robot = self._make_sim_robot(camera, context, location, seed, sim_options or {})
        if agent == "pose" and not isinstance(robot, SimulatorHooks):
            raise ConfigError("agent", agent, "vision | blind (the pose agent needs a simulator's true pose)")
        self.robot = robot
        self._sim = robot if isinstance(robot, SimulatorHooks) else None  # PRIVILEGED path, None on hardware

        obs_spaces: dict[str, spaces.Space] = {
            "proprio": spaces.Box(-np.inf, np.inf, (proprio_size(config.history_length, config.clock_period_s > 0),),
                                  np.float32)
        }
        if agent == "vision":
            obs_spaces["pixels"] = spaces.Box(0, 255, (NUM_FRAMES, robot.image_size, robot.image_size, 3), np.uint8)
        if agent == "pose":
            obs_spaces["pose"] = spaces.Box(-np.inf, np.inf, (POSE_SIZE,), np.float32)
        self.observation_space = spaces.Dict(obs_spaces)
        self.action_space = spaces.Box(-1.0, 1.0, (NUM_JOINTS,), np.float32)

        dt = robot.control_dt
        self._window_steps = max(1, int(round(config.heading_window_s / dt)))
        self._actions = SafeActionPipeline(JOINT_LOWER, JOINT_UPPER, WALK_READY, config.action_filter,
                                           config.action_max_offset)
        self._heading = HeadingEstimator(self._window_steps, dt)
        self._velocity = VelocityEstimator(dt)
        self._reward = reward_fns.RewardFunction(config, dt)
        self._history = ProprioHistory(config.history_length)
        self._pixels: collections.deque[np.ndarray] = collections.deque(maxlen=NUM_FRAMES)
        self._standup = StandUpController(config)
        self._turner = TurnController(config)
        self._last_turn: TurnReport | None = None
        self.clock = ExperimentClock(config)

        self._frame: SensorFrame | None = None
        self._last_command = np.array(WALK_READY)
        self._steps = 0
        self._gait_turn = 0.0  # the rhythm's signed curve this episode (config.gait_turn, side drawn at reset)
        self._needs_fresh_start = True
        self._last_terminated = False
        self._frozen_count = 0
        self._closed = False

    # ------------------------------------------------------------------ construction
    @staticmethod
    def _make_sim_robot(camera: bool, context: str, location: str, seed: int | None, options: dict[str, Any]) -> Robot:
        from wildwalk.robot.sim_op3 import SimConfig, SimOP3

        cfg = SimConfig(location=location, context=context, camera=camera, **options)
        return SimOP3(cfg, seed=seed)

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if seed is not None or self._needs_fresh_start:
            # A new experiment: (re-seeded and) placed anew on a simulator, stood up if down on hardware; clock at 0.
            frame, report = self._start_fresh(seed)
            self.clock.reset()
            self._needs_fresh_start = False
        else:
            self.clock.pause()
            frame, report = self._start_next()
        self.clock.observe(frame.time)

        self._steps = 0
        if self.config.gait_turn > 0:  # drawn only when on, so the env's random stream is unchanged without it
            self._gait_turn = self.config.gait_turn * (1.0 if self.np_random.random() < 0.5 else -1.0)
        self._last_terminated = False
        self._frozen_count = 0
        clean = _sanitised(frame)
        self._frame = clean
        self._actions.reset(np.clip(clean.joint_pos, JOINT_LOWER, JOINT_UPPER))
        self._last_command = self._actions.filter.state.copy()
        self._heading.reset(clean)
        self._velocity.reset(clean)
        self._reward.reset()
        self._history.reset(**self._entry(clean, self._last_command, np.zeros(3)))
        self._pixels.clear()
        for _ in range(NUM_FRAMES):
            self._pixels.append(self._image(clean))
        info = self._info(clean, np.zeros(3), None, sensor_fault=None if frame.is_finite() else "nan")
        info["standup"] = None if report is None else report.as_info()
        info["turn"] = None if self._last_turn is None else self._last_turn.as_info()
        self._last_turn = None
        return self._observation(clean, self._clock()), info

    def step(self, action):
        if self._frame is None:
            raise RuntimeError("call reset() before step()")
        command = self._actions(np.asarray(action, dtype=np.float64), self._gait_offsets())
        self._last_command = command
        previous = self._frame
        frame = self.robot.act(command)
        self._steps += 1
        self.clock.observe(frame.time)

        fault = self._sensor_fault(previous, frame)
        clean = _sanitised(frame) if fault else frame
        self._frame = clean
        self._heading.update(clean)
        velocity = self._velocity.update(clean, self._heading.last_delta)
        delta = self._heading.window_change
        self._history.push(heading_change_features(delta), **self._entry(clean, command, velocity))
        self._pixels.append(self._image(clean))

        uz = up_z(clean.orientation)
        terminated = fault is None and termination.terminated(uz, self.config)
        # The env only measures; gate, window, clip, terms and fall penalty are all wildwalk.task.reward's.
        # One row of the reward's inputs, paid from and stored as it is: relabelling replays exactly these numbers.
        tilt_rate = reward_fns.roll_pitch_rate(clean.gyro)
        clock = self._clock()
        clock_sin = 0.0 if clock is None else float(clock[0])  # the observation's own (float32) phase
        feet = self._velocity.foot_height_difference
        inputs = reward_inputs(float(velocity[0]), self._velocity.support_height, uz, delta, terminated,
                               sensor_fault=fault is not None, tilt_rate=tilt_rate, foot_height_difference=feet,
                               clock_sin=clock_sin)
        paid = self._reward.step(*(float(x) for x in inputs[:4]), terminated, sensor_fault=fault is not None,
                                 tilt_rate=tilt_rate, foot_height_difference=feet, clock_sin=clock_sin)
        reward, terms = paid.reward, paid.terms
        truncated = fault is not None or termination.truncated(self._steps, self.config)
        self._last_terminated = terminated
        info = self._info(clean, velocity, terms, sensor_fault=fault)
        # kept in the episode file, so that the reward can be recomputed exactly later (wildwalk.task.relabel)
        info[STEP_ARRAYS] = {REWARD_INPUTS_KEY: inputs}
        return self._observation(clean, clock), float(reward), bool(terminated), bool(truncated), info

    def mirror_spec(self):
        """The left-right mirror of this env's transitions (wildwalk.task.mirror), for learners that use it."""
        from wildwalk.task.mirror import court_mirror

        scaler = self._actions.scaler
        layout = getattr(getattr(self._sim, "world", None), "layout", None)  # PRIVILEGED: only the pose agent asks
        symmetric = layout is not None and layout.extra_wall is None  # courts are centred on the origin
        return court_mirror(self.agent, self.config.history_length, self.config.clock_period_s > 0, scaler.lower,
                            scaler.upper, scaler.center, court_symmetric=symmetric)

    def render(self):
        """``rgb_array``: the newest egocentric camera frame (64×64×3 uint8); None without a render mode."""
        if self.render_mode != "rgb_array" or self._frame is None:
            return None
        if self._frame.image is None:
            raise RuntimeError("render needs camera frames, but the robot delivered none (camera off?)")
        return np.asarray(self._frame.image, dtype=np.uint8).copy()

    def close(self) -> None:
        if not self._closed and self._owns_robot:
            self.robot.close()
        self._closed = True

    # ------------------------------------------------------------------ resets
    def _start_fresh(self, seed: int | None) -> tuple[SensorFrame, StandUpReport | None]:
        if self._sim is None:  # a real robot: it is where it is; stand it up if it is down
            report = self._standup.recover(self.robot, self.robot.observe())
            return report.frame, (report if report.attempts else None)
        if seed is not None:
            self._reseed(seed)
        return self._sim.new_episode(teleport=True), None  # PRIVILEGED simulator reset

    def _reseed(self, seed: int) -> None:
        """Re-seed the simulated robot's randomness (textures, start poses, sensor noise) for a reproducible
        experiment: through its ``seed(int)`` method if it has one, else — for a robot this env built — by building
        it anew with that seed (milliseconds)."""
        fn = getattr(self.robot, "seed", None)
        if callable(fn):
            fn(seed)
        elif self._owns_robot:
            config = self.robot.config
            self.robot.close()
            self.robot = type(self.robot)(config, seed=seed)
            self._sim = self.robot

    def _start_next(self) -> tuple[SensorFrame, StandUpReport | None]:
        """The reset between episodes of one experiment: reset-free (stand up if fallen, stay put) or teleport."""
        if self.config.reset_mode == "teleport" and self._sim is not None:
            return self._sim.new_episode(teleport=True), None  # PRIVILEGED simulator reset
        frame = self.robot.observe()
        down = not frame.is_finite() or termination.fallen(up_z(frame.orientation),
                                                          self.config.standup_upright_inclination)
        report = None
        if self._last_terminated or down:
            report = self._standup.recover(self.robot, frame)
            frame = report.frame
        if (report is None or report.success) and self.config.reset_turn == "random":
            self._last_turn = self._turner.turn(self.robot, frame, self._turner.random_angle(self.np_random))
            frame = self._last_turn.frame
        if self._sim is not None:
            # New textures; the robot stays where it is — unless it did not get up in time, when it is teleported:
            # on hardware a person would help it up.
            frame = self._sim.new_episode(teleport=report is not None and not report.success)
        return frame, report

    # ------------------------------------------------------------------ observation pieces
    def _entry(self, frame: SensorFrame, command: np.ndarray, velocity: np.ndarray) -> dict[str, np.ndarray]:
        return {
            "joint_pos": frame.joint_pos,
            "accel": frame.accel,
            "gyro": frame.gyro,
            "gravity": gravity_in_body(frame.orientation),
            "command": command,
            "velocity": velocity,
        }

    def _image(self, frame: SensorFrame) -> np.ndarray:
        if self.agent != "vision":
            return np.zeros(IMAGE_SHAPE, np.uint8)
        if frame.image is None:
            raise RuntimeError("the vision agent needs camera frames, but the robot delivered none (camera off?)")
        return np.asarray(frame.image, dtype=np.uint8)

    def _clock(self) -> np.ndarray | None:
        """The gait clock's (sin, cos) at this step (None without a clock): one value for the observation and the
        reward's stepping term, so the policy is paid by the phase it saw."""
        if self.config.clock_period_s <= 0:
            return None
        return clock_features(self._steps, self.robot.control_dt, self.config.clock_period_s)

    def _gait_offsets(self) -> np.ndarray | None:
        """The stepping rhythm's offsets for the command of this step (None without one): at the phase the
        observation the policy just saw carries, so the policy knows where in the cycle its action lands."""
        cfg = self.config
        if not cfg.has_rhythm:
            return None
        phase = clock_phase(self._steps, self.robot.control_dt, cfg.clock_period_s)
        return stepping_offsets(phase, cfg.gait_lift, cfg.gait_sway, cfg.gait_ankle_sway, cfg.gait_swing,
                                self._gait_turn)

    def _observation(self, frame: SensorFrame, clock: np.ndarray | None) -> dict[str, np.ndarray]:
        obs = {"proprio": self._history.vector()}
        if clock is not None:
            obs["proprio"] = np.concatenate([obs["proprio"], clock])
        if self.agent == "vision":
            obs["pixels"] = np.stack(list(self._pixels))
        if self.agent == "pose":
            obs["pose"] = self._true_pose_vector()
        return obs

    def _true_pose_vector(self) -> np.ndarray:
        pos, quat = self._sim.true_pose()  # PRIVILEGED: the pose agent's ground truth
        return np.concatenate([pos, quat]).astype(np.float32)

    # ------------------------------------------------------------------ info
    def _info(self, frame: SensorFrame, velocity: np.ndarray, terms, sensor_fault: str | None) -> dict[str, Any]:
        info: dict[str, Any] = {
            "reward_terms": reward_fns.as_dict(terms) if terms is not None else None,
            "velocity_estimate": np.asarray(velocity, dtype=np.float64).copy(),
            "support_height": float(self._velocity.support_height),
            "heading_change": float(self._heading.window_change),
            "inclination": float(inclination(frame.orientation)),
            "experiment_time": float(self.clock.elapsed),
            "sensor_fault": sensor_fault,
            "steps": self._steps,
        }
        if self._sim is not None:
            info["eval"] = self._eval_metrics()
        return info

    def _eval_metrics(self) -> dict[str, Any]:
        """PRIVILEGED evaluation metrics from the simulator's true state (never reward, never termination)."""
        pos, quat = self._sim.true_pose()
        yaw = yaw_of(quat)
        vel = np.asarray(self._sim.true_velocity(), dtype=np.float64)
        true_up = float(rotation_matrix(quat)[2, 2])
        return {
            "forward_speed": float(vel[0] * math.cos(yaw) + vel[1] * math.sin(yaw)),
            "position": np.asarray(pos, dtype=np.float64).copy(),
            "yaw": float(yaw),
            "fell": bool(termination.fallen(true_up, self.config.max_inclination)),
            "wall_contact": bool(self._sim.wall_contact()),
            "experiment_time": float(self.clock.elapsed),
        }

    # ------------------------------------------------------------------ robustness
    def _sensor_fault(self, previous: SensorFrame, frame: SensorFrame) -> str | None:
        """A NaN or a frozen stream stops the episode (truncation) and is flagged so it never reaches a gradient."""
        if not frame.is_finite():
            return "nan"
        if frame.time <= previous.time:
            return "clock stalled"
        same = (
            np.array_equal(frame.joint_pos, previous.joint_pos)
            and np.array_equal(frame.gyro, previous.gyro)
            and np.array_equal(frame.accel, previous.accel)
        )
        self._frozen_count = self._frozen_count + 1 if same else 0
        if self._frozen_count >= self.config.frozen_sensor_frames:
            return "frozen"
        return None


def _sanitised(frame: SensorFrame) -> SensorFrame:
    """The frame with non-finite numbers replaced (0, level orientation), so no NaN enters an observation."""
    if frame.is_finite():
        return frame
    q = np.nan_to_num(np.asarray(frame.orientation, dtype=np.float64))
    if not np.linalg.norm(q) > 0:
        q = np.array([1.0, 0.0, 0.0, 0.0])
    return SensorFrame(
        time=float(np.nan_to_num(frame.time)),
        joint_pos=np.nan_to_num(np.asarray(frame.joint_pos, dtype=np.float64)),
        accel=np.nan_to_num(np.asarray(frame.accel, dtype=np.float64)),
        gyro=np.nan_to_num(np.asarray(frame.gyro, dtype=np.float64)),
        orientation=q,
        image=frame.image,
    )
