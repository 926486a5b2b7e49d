"""SimOP3: the MuJoCo OP3 in its court, behind the same :class:`~wildwalk.robot.base.Robot` interface as the real one.

What it reports is what the real robot's sensors would: encoder readings quantised to the XM430's 4096 steps per
turn (with this robot's calibration offsets), the torso IMU's accelerometer and gyro (noise and a constant gyro
bias per robot), the :mod:`~wildwalk.robot.imu_filter` orientation estimate computed from them, and the
egocentric camera. Commands reach the servos ``latency_s`` after :meth:`SimOP3.act` is called, modelling the
ROS / USB / servo loop delay that the paper names as a main gap between its simulation and the hardware.

Physics timestep 5 ms, 10 sub-steps per 50 ms control period: the position servos (kp 21.1, armature 0.045) and the
foot contacts are stable at 5 ms with the implicit-fast integrator (checked by the standing and stand-up tests),
it divides the control period exactly (Playground's 4 ms does not: 12.5 steps), and it is half the cost of 2.5 ms.

Methods marked PRIVILEGED expose simulator state no real robot has. Task code (observations, reward,
termination) must never call them; they exist for episode resets, the ``pose`` agent variant, and evaluation.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

import wildwalk.sim  # noqa: F401  (headless GL before mujoco)
import mujoco  # noqa: E402

from wildwalk.errors import ConfigError  # noqa: E402
from wildwalk.robot import joint_limits  # noqa: E402
from wildwalk.robot.base import CONTROL_DT, IMAGE_SIZE, IMAGE_SIZES, NUM_JOINTS, SensorFrame  # noqa: E402
from wildwalk.robot.imu_filter import MahonyFilter  # noqa: E402
from wildwalk.robot.joint_limits import WALK_READY  # noqa: E402
from wildwalk.robot.motions import PAGES, KeyframePlayer  # noqa: E402
from wildwalk.sim.arena import World, build_world, randomize_appearance  # noqa: E402
from wildwalk.sim.locations import (  # noqa: E402
    CONTEXTS,
    DEFAULT_CONTEXT,
    DEFAULT_LOCATION,
    LOCATIONS,
    get_context,
    get_location,
)
from wildwalk.sim.render import Renderer  # noqa: E402

ENCODER_RESOLUTION = 2 * math.pi / 4096  # XM430-W350: 4096 steps per turn


@dataclasses.dataclass(frozen=True)
class SimConfig:
    """Everything that shapes a simulated robot; defaults in one place, checked on construction."""

    location: str = DEFAULT_LOCATION
    context: str = DEFAULT_CONTEXT
    camera: bool = True
    sensor_noise: bool = True
    latency_s: float = 0.02  # command delay: ROS message + op3_manager's 8 ms cycle + servo bus
    court_size: tuple[float, float] | None = None  # None: the location's
    timestep: float = 0.005  # physics; must divide the 50 ms control period
    image_size: int = IMAGE_SIZE  # camera frames are image_size x image_size RGB (the vision agent's input)
    settle_s: float = 1.0  # physics time the robot stands still after being placed, before the episode starts
    start_margin: float = 0.5  # m: start positions keep at least this far from every wall
    gyro_noise: float = 0.01  # rad/s, std per frame
    gyro_bias_std: float = 0.005  # rad/s, drawn once per robot: makes the estimated yaw drift as on the real IMU
    accel_noise: float = 0.05  # m/s², std per frame
    encoder_noise_ticks: float = 0.5  # std before quantisation
    stand_up_speed: float = 1.0  # < 1 plays stand-up motions slower
    # Evaluation only (wildwalk.eval.contexts, paper Fig. 6): a fixed start (x, y, heading) for every teleport reset
    # instead of a random one; None: random starts.
    start_pose: tuple[float, float, float] | None = None
    # This robot's calibration (``wildwalk calibrate`` writes them), on top of the context's RobotVariant: scales of
    # the model's servo gain kp, joint damping, friction loss and armature and of the feet's sliding friction, and
    # encoder zero offsets (20 values, rad) added to the context's.
    kp_scale: float = 1.0
    damping_scale: float = 1.0
    frictionloss_scale: float = 1.0
    armature_scale: float = 1.0
    foot_friction_scale: float = 1.0
    joint_offsets: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.location not in LOCATIONS:
            raise ConfigError("location", self.location, " | ".join(LOCATIONS))
        if self.context not in CONTEXTS:
            raise ConfigError("context", self.context, " | ".join(CONTEXTS))
        steps = CONTROL_DT / self.timestep if self.timestep > 0 else 0.5
        if not (0 < self.timestep <= 0.01 and abs(steps - round(steps)) < 1e-6):
            raise ConfigError("timestep", self.timestep, "seconds <= 0.01 dividing 0.05 (0.005, 0.0025, 0.002, ...)")
        if not (0 <= self.latency_s < CONTROL_DT):
            raise ConfigError("latency_s", self.latency_s, f"seconds in [0, {CONTROL_DT})")
        if self.court_size is not None and (
            len(self.court_size) != 2 or not all(1.5 <= float(s) <= 20 for s in self.court_size)
        ):
            raise ConfigError("court_size", self.court_size, "None or two side lengths in metres, each in [1.5, 20]")
        if self.image_size not in IMAGE_SIZES:
            raise ConfigError("image_size", self.image_size, " | ".join(map(str, IMAGE_SIZES)))
        for name in ("settle_s", "start_margin", "gyro_noise", "gyro_bias_std", "accel_noise", "encoder_noise_ticks"):
            if not getattr(self, name) >= 0:
                raise ConfigError(name, getattr(self, name), "a number >= 0")
        if not self.stand_up_speed > 0:
            raise ConfigError("stand_up_speed", self.stand_up_speed, "a number > 0")
        if self.start_pose is not None and (len(self.start_pose) != 3
                                            or not all(math.isfinite(float(v)) for v in self.start_pose)):
            raise ConfigError("start_pose", self.start_pose, "None or (x, y, heading) in metres and radians")

        for name in ("kp_scale", "damping_scale", "frictionloss_scale", "armature_scale", "foot_friction_scale"):
            if not (isinstance(getattr(self, name), int | float) and 0.1 <= getattr(self, name) <= 10):
                raise ConfigError(name, getattr(self, name), "a scale in [0.1, 10]")
        if self.joint_offsets is not None and (len(self.joint_offsets) != NUM_JOINTS
                                               or not all(abs(float(v)) <= 0.2 for v in self.joint_offsets)):
            raise ConfigError("joint_offsets", self.joint_offsets, f"None or {NUM_JOINTS} offsets in [-0.2, 0.2] rad")

    @property
    def substeps(self) -> int:
        return round(CONTROL_DT / self.timestep)

    def uncalibrated(self) -> SimConfig:
        """This config without a robot's calibration (:data:`CALIBRATION_FIELDS` at their defaults): the context's
        robot as the model and the context's RobotVariant describe it. Evaluation in a named context uses it — the
        context names the robot (robot3 brings its own wear), while a calibration describes the simulator a run
        trains in; both together would wear robot3 twice."""
        fields = self.__dataclass_fields__
        return dataclasses.replace(self, **{name: fields[name].default for name in CALIBRATION_FIELDS})


# What ``wildwalk calibrate`` fits into a SimConfig besides the latency: one robot's calibration, on top of the
# context. The latency is not among them: no context sets one, so it stays a setting of the simulated link.
CALIBRATION_FIELDS = ("kp_scale", "damping_scale", "frictionloss_scale", "armature_scale", "foot_friction_scale",
                      "joint_offsets")


def apply_calibration(model: mujoco.MjModel, foot_geoms: np.ndarray, config: SimConfig) -> None:
    """Scale a compiled court model's servos, joints and feet by ``config``'s calibration (in place)."""
    model.actuator_gainprm[:, 0] *= config.kp_scale
    model.actuator_biasprm[:, 1] *= config.kp_scale
    model.dof_damping[6:] *= config.damping_scale
    model.dof_frictionloss[6:] *= config.frictionloss_scale
    model.dof_armature[6:] *= config.armature_scale
    model.geom_friction[foot_geoms, 0] *= config.foot_friction_scale


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, a, b)
    return out


class SimOP3:
    """A simulated OP3 (see module docstring). ``seed`` fixes textures, start poses and sensor noise."""

    control_dt: float = CONTROL_DT

    def __init__(self, config: SimConfig = SimConfig(), seed: int | None = None):
        self.config = config
        self.image_size = config.image_size
        self._rng = np.random.default_rng(seed)
        self.world: World = build_world(get_location(config.location), get_context(config.context),
                                        config.court_size, config.timestep)
        self.model: mujoco.MjModel = self.world.model
        apply_calibration(self.model, self.world.foot_geoms, config)
        self.data: mujoco.MjData = mujoco.MjData(self.model)
        self._renderer: Renderer | None = Renderer(self.model) if config.camera else None
        self._filter = MahonyFilter()
        self._offsets = self.world.joint_offsets + np.asarray(config.joint_offsets or np.zeros(NUM_JOINTS))
        # Loose joints (the context's RobotVariant.backlash): their servo sees a dead band in its position error.
        self._loose = np.flatnonzero(self.world.backlash > 0)
        self._loose_qadr = self.model.jnt_qposadr[self.model.actuator_trnid[self._loose, 0]]
        self._loose_gap = self.world.backlash[self._loose]
        noise = config.sensor_noise
        self._gyro_bias = self._rng.normal(0, config.gyro_bias_std, 3) if noise else np.zeros(3)
        self._latency_steps = round(config.latency_s / config.timestep)
        m = self.model
        self._gyro_adr = m.sensor_adr[m.sensor("gyro").id]
        self._accel_adr = m.sensor_adr[m.sensor("accel").id]
        self._target = WALK_READY.copy()  # last commanded joint targets, servo (encoder) units
        self._standing_base = self._standing_base_pose()
        self._frame: SensorFrame | None = None
        self.appearance: dict[str, object] = {}  # what the last new_episode drew (for logs and tests)
        self.new_episode(teleport=True)

    # ----- the Robot interface -------------------------------------------------------------------------------
    @property
    def sim_time(self) -> float:
        return float(self.data.time)

    def observe(self) -> SensorFrame:
        """The sensor frame of the last control tick, without moving."""
        assert self._frame is not None
        return self._frame

    def act(self, joint_targets: np.ndarray) -> SensorFrame:
        """Send (20,) joint position targets, clipped to :mod:`joint_limits`; advance one control period."""
        q = np.asarray(joint_targets, dtype=np.float64)
        if q.shape != (NUM_JOINTS,):
            raise ValueError(f"joint targets must have shape ({NUM_JOINTS},), got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise ValueError(f"joint targets must be finite, got {q}")
        q = joint_limits.clip(q)
        n, k = self.config.substeps, self._latency_steps
        gyro, accel = self._step(k, self._target)
        self._target = q
        gyro, accel = self._step(n - k, q, sums=(gyro, accel))
        self._frame = self._make_frame(gyro / n, accel / n, self.control_dt)
        return self._frame

    def stand_up(self, page: int) -> SensorFrame:
        """Play ROBOTIS action page 122, 123 or 9 to its end as position targets at physics rate (no joint-limit
        clipping: these are the manufacturer's motions, see joint_limits), and return the final frame."""
        if page not in PAGES:
            raise ConfigError("page", page, " | ".join(str(p) for p in PAGES))
        player = KeyframePlayer(PAGES[page], self.observe().joint_pos, speed=self.config.stand_up_speed)
        dt, n = self.config.timestep, self.config.substeps
        ticks = math.ceil(player.duration / self.control_dt - 1e-9)
        t = 0.0
        gyro = accel = np.zeros(3)
        for _ in range(ticks):
            gyro, accel = np.zeros(3), np.zeros(3)
            for _ in range(n):
                self.data.ctrl[:] = player(t) - self._offsets
                self._apply_backlash()
                mujoco.mj_step(self.model, self.data)
                gyro += self.data.sensordata[self._gyro_adr : self._gyro_adr + 3]
                accel += self.data.sensordata[self._accel_adr : self._accel_adr + 3]
                t += dt
            self._frame = self._make_frame(gyro / n, accel / n, self.control_dt, render=False)
        self._target = player(player.duration)
        self._frame = self._make_frame(gyro / n, accel / n, 0.0)  # the same reading again, now with the camera
        return self._frame

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ----- simulator only --------------------------------------------------------------------------------------
    def seed(self, seed: int | None) -> None:
        """PRIVILEGED (simulator only). Restart the random streams (textures, start poses, sensor noise, this
        robot's gyro bias) from ``seed``; the following ``new_episode(teleport=True)`` then matches the first
        episode of ``SimOP3(config, seed)`` without rebuilding the model."""
        self._rng = np.random.default_rng(seed)
        noise = self.config.sensor_noise
        self._gyro_bias = self._rng.normal(0, self.config.gyro_bias_std, 3) if noise else np.zeros(3)
        self._filter.reset()

    def new_episode(self, teleport: bool) -> SensorFrame:
        """PRIVILEGED (simulator only). Draw new floor/wall textures and light; if ``teleport``, place the robot at
        a random position and heading clear of the walls, standing in walk-ready, and let it settle."""
        self.appearance = randomize_appearance(self.world, self._rng)
        if self._renderer is not None:
            self._renderer.upload_textures(self.world.floor_tex, self.world.wall_tex)
        if teleport:
            xy, heading = self._random_start()
            self._place(np.array([xy[0], xy[1], 0.0]), heading)
        else:
            mujoco.mj_forward(self.model, self.data)
            self._frame = self._make_frame(*self._read_imu(), 0.0)
        return self._frame

    def set_court_size(self, court_size: tuple[float, float]) -> np.ndarray:
        """PRIVILEGED (simulator only). Move the court's walls to ``court_size`` (side lengths x, y in metres) with
        the robot where it is — on hardware, a person moving a pen's walls between episodes; never a teleport.

        Where the robot stands closer than ``start_margin`` to a new wall's place (or beyond it), the new pen is
        built around it instead, ``start_margin`` inside its nearest walls, as a person would. The simulator's frame
        has the court's centre at its origin, so there that is the robot's position shifted by the returned (x, y)
        offset (zero when it already stood inside): the floor is a uniform, unbounded plane whose textures are drawn
        anew at every episode, so neither the physics nor anything the robot senses depends on the shift.

        Why a recompile rather than rewriting the wall geoms' positions in the compiled model: the collision
        broad- and mid-phase keep bounding volumes of the world body's geoms computed at compile time, which a
        rewritten position or size would silently leave stale. A compile takes ~0.1 s and happens only when the
        court changes; the physics state (positions, velocities, controls, warm start, time) is carried over, so
        the next step continues the same motion."""
        size = (float(court_size[0]), float(court_size[1]))
        candidate = dataclasses.replace(self.config, court_size=size)  # checks the sizes (ConfigError)
        shift = np.zeros(2)
        if self.world.layout.half_x * 2 == size[0] and self.world.layout.half_y * 2 == size[1]:
            return shift
        if self.world.layout.extra_wall is not None:
            raise ConfigError("context", candidate.context, "a context without the extra wall (its place in a "
                                                            "resized court is not defined)")
        world = build_world(get_location(candidate.location), get_context(candidate.context), size,
                            candidate.timestep)
        reach = np.array([world.layout.half_x, world.layout.half_y]) - candidate.start_margin
        xy = self.data.qpos[0:2]
        shift = np.clip(xy, -reach, reach) - xy
        apply_calibration(world.model, world.foot_geoms, candidate)
        data = mujoco.MjData(world.model)
        data.time = self.data.time
        for name in ("qpos", "qvel", "act", "ctrl", "qacc_warmstart"):
            getattr(data, name)[:] = getattr(self.data, name)
        data.qpos[0:2] += shift
        # the new model's textures are the compile-time checkers: keep the episode's drawn ones and its light
        world.model.tex_data[:] = self.model.tex_data
        for field in ("mat_rgba", "mat_texrepeat", "light_diffuse", "light_dir"):
            getattr(world.model, field)[:] = getattr(self.model, field)
        world.model.vis.headlight.ambient[:] = self.model.vis.headlight.ambient
        mujoco.mj_forward(world.model, data)
        had_renderer = self._renderer is not None
        self.close()
        self.world, self.model, self.data, self.config = world, world.model, data, candidate
        if had_renderer:
            self._renderer = Renderer(self.model)
            self._renderer.upload_textures(self.world.floor_tex, self.world.wall_tex)
        return shift

    def lie_down(self, side: str) -> SensorFrame:
        """PRIVILEGED (simulator only). Put the robot lying on its ``"front"`` or ``"back"`` where it stands, joints
        in walk-ready, settled — the starting point of the stand-up motions (for tests and tuning)."""
        if side not in ("front", "back"):
            raise ConfigError("side", side, "front | back")
        pos, quat = self.true_pose()
        heading = 2 * math.atan2(quat[3], quat[0])
        pitch = math.pi / 2 if side == "front" else -math.pi / 2
        tilt = np.array([math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0])
        yaw = np.array([math.cos(heading / 2), 0.0, 0.0, math.sin(heading / 2)])
        self._reset_state(np.array([pos[0], pos[1], 0.12]), _quat_mul(yaw, tilt))
        self._settle(2.0)
        return self._frame

    def true_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """PRIVILEGED (simulator only): torso position xyz in the world and orientation quaternion (w, x, y, z)."""
        return self.data.qpos[0:3].copy(), self.data.qpos[3:7].copy()

    def true_velocity(self) -> np.ndarray:
        """PRIVILEGED (simulator only): torso linear velocity in the world frame (m/s)."""
        return self.data.qvel[0:3].copy()

    def wall_contact(self) -> bool:
        """PRIVILEGED (simulator only): the robot touches a wall now (for evaluation metrics)."""
        ncon = self.data.ncon
        if ncon == 0:
            return False
        return bool(np.isin(self.data.contact.geom[:ncon], self.world.wall_geoms).any())

    def render_top_down(self, size: int = 480) -> np.ndarray:
        """The court from above, image x = world x, image up = world y; (size, size, 3) uint8."""
        return self._viewer().render(self.data, "top_down", size, size)

    def render_third_person(self, width: int = 480, height: int = 360) -> np.ndarray:
        """A camera following the robot from behind-right; (height, width, 3) uint8."""
        return self._viewer().render(self.data, "third_person", width, height)

    def render_egocentric(self, size: int | None = None) -> np.ndarray:
        """What the robot's camera sees now, without noise; (size, size, 3) uint8."""
        size = size or self.config.image_size
        return self._viewer().render(self.data, "egocentric", size, size)

    # ----- internals -------------------------------------------------------------------------------------------
    def _viewer(self) -> Renderer:
        if self._renderer is None:  # camera off: a renderer only when someone asks for a picture
            self._renderer = Renderer(self.model)
            self._renderer.upload_textures(self.world.floor_tex, self.world.wall_tex)
        return self._renderer

    def _step(self, n: int, target: np.ndarray, sums=None) -> tuple[np.ndarray, np.ndarray]:
        """n physics steps holding ``target``; returns the sums of gyro and accelerometer readings (plus ``sums``)."""
        gyro, accel = (np.zeros(3), np.zeros(3)) if sums is None else sums
        goal = target - self._offsets
        self.data.ctrl[:] = goal
        g, a = self._gyro_adr, self._accel_adr
        loose = self._loose.size > 0
        for _ in range(n):
            if loose:
                self.data.ctrl[self._loose] = goal[self._loose]
                self._apply_backlash()
            mujoco.mj_step(self.model, self.data)
            gyro += self.data.sensordata[g : g + 3]
            accel += self.data.sensordata[a : a + 3]
        return gyro, accel

    def _apply_backlash(self) -> None:
        """Rewrite the loose joints' controls (set to their goals) so that each servo pushes only on the part of
        its position error beyond the gap: ctrl = q + deadzone(goal - q). The position actuator's force
        kp (ctrl - q) is then kp · deadzone(goal - q), zero within ±gap. Called before every physics step."""
        if self._loose.size == 0:
            return
        q = self.data.qpos[self._loose_qadr]
        error = self.data.ctrl[self._loose] - q
        self.data.ctrl[self._loose] = q + np.sign(error) * np.maximum(np.abs(error) - self._loose_gap, 0.0)

    def _read_imu(self) -> tuple[np.ndarray, np.ndarray]:
        g, a = self._gyro_adr, self._accel_adr
        return self.data.sensordata[g : g + 3].copy(), self.data.sensordata[a : a + 3].copy()

    def _make_frame(self, gyro: np.ndarray, accel: np.ndarray, dt: float, render: bool = True) -> SensorFrame:
        cfg, rng = self.config, self._rng
        q = self.data.qpos[7:] + self._offsets
        gyro = gyro + self._gyro_bias
        if cfg.sensor_noise:
            q = q + rng.normal(0, cfg.encoder_noise_ticks * ENCODER_RESOLUTION, NUM_JOINTS)
            gyro = gyro + rng.normal(0, cfg.gyro_noise, 3)
            accel = accel + rng.normal(0, cfg.accel_noise, 3)
        q = np.round(q / ENCODER_RESOLUTION) * ENCODER_RESOLUTION
        orientation = self._filter.update(gyro, accel, dt) if dt > 0 else self._filter.q.copy()
        image = None
        if render and cfg.camera and self._renderer is not None:
            image = self._renderer.render(self.data, "egocentric", cfg.image_size, cfg.image_size)
        return SensorFrame(time=float(self.data.time), joint_pos=q, accel=np.asarray(accel, dtype=np.float64),
                           gyro=np.asarray(gyro, dtype=np.float64), orientation=orientation, image=image)

    def _standing_base_pose(self) -> tuple[np.ndarray, float]:
        """Torso orientation that puts the walk-ready feet flat, and the torso height that puts them on the floor."""
        m, d = self.model, mujoco.MjData(self.model)
        d.qpos[0:7] = [0, 0, 0, 1, 0, 0, 0]
        d.qpos[7:] = WALK_READY - self._offsets
        mujoco.mj_kinematics(m, d)
        foot = self.world.foot_geoms[0]
        level = np.zeros(4)
        mujoco.mju_mat2Quat(level, d.geom_xmat[foot].reshape(3, 3).T.ravel())
        d.qpos[3:7] = level
        mujoco.mj_kinematics(m, d)
        lowest = min(self._box_bottom(d, g) for g in self.world.foot_geoms)
        return level, -lowest + 0.0005

    def _box_bottom(self, d: mujoco.MjData, geom: int) -> float:
        half = self.model.geom_size[geom]
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
        return float(np.min(d.geom_xpos[geom][2] + corners @ d.geom_xmat[geom].reshape(3, 3).T[:, 2]))

    def _random_start(self) -> tuple[np.ndarray, float]:
        # Starts keep to the court the walls would bound without the context's walls_away (the "open" context).
        layout, margin = self.world.layout, self.config.start_margin + self.world.context.walls_away
        if self.config.start_pose is not None:  # a fixed evaluation start (SimConfig.start_pose)
            x, y, heading = (float(v) for v in self.config.start_pose)
            xy = np.array([x, y])
            if not layout.inside(xy, margin=0.15) or layout.distance_to_extra_wall(xy) < 0.15:
                raise ConfigError("start_pose", self.config.start_pose, "a position in the court clear of its walls")
            return xy, heading
        for _ in range(1000):
            xy = self._rng.uniform([-layout.half_x + margin, -layout.half_y + margin],
                                   [layout.half_x - margin, layout.half_y - margin])
            if layout.distance_to_extra_wall(xy) >= margin + 0.05:
                return xy, float(self._rng.uniform(-math.pi, math.pi))
        raise RuntimeError("no start position clear of the walls; court too small for start_margin")

    def _reset_state(self, pos: np.ndarray, quat: np.ndarray) -> None:
        """Put the robot at rest at a pose; the clock keeps running (frame times are monotonic, as on hardware)."""
        now = self.data.time
        mujoco.mj_resetData(self.model, self.data)
        self.data.time = now
        self.data.qpos[0:3] = pos
        self.data.qpos[3:7] = quat
        self.data.qpos[7:] = WALK_READY - self._offsets
        self._target = WALK_READY.copy()
        self.data.ctrl[:] = self._target - self._offsets
        mujoco.mj_forward(self.model, self.data)

    def _place(self, xy0: np.ndarray, heading: float) -> None:
        level, z = self._standing_base
        yaw = np.array([math.cos(heading / 2), 0.0, 0.0, math.sin(heading / 2)])
        self._reset_state(np.array([xy0[0], xy0[1], z]), _quat_mul(yaw, level))
        self._settle(self.config.settle_s)

    def _settle(self, seconds: float) -> None:
        """Hold the current targets for ``seconds``; then restart the orientation filter from the resting IMU."""
        n = self.config.substeps
        ticks = max(1, round(seconds / self.control_dt))
        self._step(n * (ticks - 1), self._target)
        gyro, accel = self._step(n, self._target)
        self._filter.reset(accel / n)
        self._frame = self._make_frame(gyro / n, accel / n, self.control_dt)
