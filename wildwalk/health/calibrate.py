"""``wildwalk calibrate``: fit the simulated OP3 to one robot by replaying its logged commands (``mujoco.sysid``).

What can be fitted (each a scale of the Menagerie model's value, except the latency): the servo gain kp, joint
damping, friction loss and armature, the command latency, the feet's sliding friction, and the legs' encoder
zero offsets; by default kp, damping, friction loss, latency and the offsets (:data:`DEFAULT_FIT` says why not
the others). The result is a :class:`~wildwalk.robot.sim_op3.SimConfig` calibration (``kp_scale`` …
``joint_offsets``, ``latency_s``) that ``wildwalk train --config`` and the ``--kp-scale`` … flags accept.

How: multiple shooting. The robot's episodes are cut into short segments (``horizon`` ticks, 0.3 s by default);
each starts from the state its sensors logged — joint positions (minus the offsets), joint velocities by central
differences, torso attitude from the IMU's gravity direction with the lowest foot on the floor, body rates from
the gyro — and is rolled out in MuJoCo (``mujoco.rollout``, all segments in one call) under the logged commands,
delayed by the latency inside each 50 ms period exactly as :class:`~wildwalk.robot.sim_op3.SimOP3` applies them.
The residual is the difference between the rollout and the log at every tick: encoder readings (weight 1 / 3 mrad)
and the tick-averaged gyro (1 / 0.05 rad/s, the robot's constant gyro bias profiled out). Short segments keep the
replay on the logged trajectory (a whole-episode replay of a walking robot diverges within a second: contact is
chaotic), and need no state the robot does not log.

The toolbox's pieces are used as they are: :class:`mujoco.sysid.Parameter` / ``ParameterDict`` hold values and
bounds, :func:`mujoco.sysid.optimize` runs the least-squares fit (scipy backend), and
:func:`mujoco.sysid.calculate_intervals` gives 95 % intervals from the Jacobian at the optimum. What does not fit
its default residual (:func:`mujoco.sysid.build_residual_fn`) and is therefore ours: that one rollout starts from
a state assembled from sensors rather than a logged MuJoCo state, that the latency shifts controls *within* each
control period (a parameter of the control signal, not of the model), and that the IMU is compared as a per-tick
average with an unknown bias. Not fitted: the dead band of a loose joint (no MuJoCo parameter; ``wildwalk health``
measures it).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence

import numpy as np

import wildwalk.sim  # noqa: F401  (headless GL before mujoco)
import mujoco  # noqa: E402
import mujoco.rollout  # noqa: E402

from wildwalk.health.signals import JointSignals  # noqa: E402
from wildwalk.robot.base import CONTROL_DT, JOINT_NAMES, NUM_JOINTS  # noqa: E402

# name -> (nominal, lower, upper); scales of the model's values, latency in seconds
SCALARS: dict[str, tuple[float, float, float]] = {
    "kp_scale": (1.0, 0.5, 1.5),
    "damping_scale": (1.0, 0.4, 2.5),
    "frictionloss_scale": (1.0, 0.2, 4.0),
    "armature_scale": (1.0, 0.3, 3.0),
    "latency_s": (0.02, 0.0, 0.045),
    "foot_friction_scale": (1.0, 0.5, 1.5),
}
OFFSET_LIMIT = 0.1  # rad
# What is fitted by default. Armature is not: with the link inertia it trades off against kp and damping (an
# unconstrained fit of robot3 gave kp x1.01, damping x1.54, armature x1.40 for the true x0.9, x1.15, x1.0, with the
# same residual), and a servo's reflected inertia does not wear. Foot friction is not: the feet did not slip in the
# episodes tried, so it is unobservable (interval unbounded); name it in ``fit`` where they did.
DEFAULT_FIT = ("kp_scale", "damping_scale", "frictionloss_scale", "latency_s")
# Encoder offsets are fitted for the legs only: those of the head and arms barely change the dynamics (95 %
# intervals of 0.04 to 0.7 rad on robot3), those of the legs move the feet and so the contacts and the IMU.
OFFSET_JOINTS = np.arange(JOINT_NAMES.index("l_hip_yaw"), NUM_JOINTS)
JOINT_SIGMA, GYRO_SIGMA = 0.003, 0.05  # residual weights: 1 / typical size
UPRIGHT = math.cos(math.radians(35))  # segments start only with the torso within 35 degrees of upright


@dataclasses.dataclass
class Segment:
    signals: JointSignals
    start: int  # tick k: the state at the end of step k starts the segment; steps k+1 … k+H are replayed


def segments(episodes: Sequence[JointSignals], horizon: int, stride: int, limit: int | None = None) -> list[Segment]:
    """Segment starts every ``stride`` ticks where the torso is near upright; at most ``limit``, evenly spread."""
    found = []
    for s in episodes:
        for k in range(1, len(s) - horizon, stride):  # needs measured[k − 1] and measured[k + 1] for the velocity
            if -s.gravity[k, 2] > UPRIGHT and np.all(np.isfinite(s.measured[k - 1 : k + horizon + 1])):
                found.append(Segment(s, k))
    if limit is not None and len(found) > limit:
        found = [found[i] for i in np.linspace(0, len(found) - 1, limit).round().astype(int)]
    return found


def _quat_from_gravity(g: np.ndarray) -> np.ndarray:
    """The torso orientation (w, x, y, z), yaw 0, under which the body-frame gravity direction is ``g``."""
    g = np.asarray(g, dtype=np.float64) / np.linalg.norm(g)
    down = np.array([0.0, 0.0, -1.0])
    axis = np.cross(g, down)
    s, c = np.linalg.norm(axis), float(g @ down)
    if s < 1e-9:
        return np.array([1.0, 0.0, 0.0, 0.0])
    angle = math.atan2(s, c)
    return np.array([math.cos(angle / 2), *(math.sin(angle / 2) * axis / s)])


class Replay:
    """The logged segments of one robot, replayed in the nominal court model with candidate parameters."""

    def __init__(self, episodes: Sequence[JointSignals], horizon: int = 6, stride: int = 5,
                 max_segments: int | None = 80, location: str = "lab", timestep: float = 0.005):
        from wildwalk.sim.arena import build_world
        from wildwalk.sim.locations import get_context, get_location

        self.horizon, self.timestep = int(horizon), float(timestep)
        self.substeps = round(CONTROL_DT / timestep)
        self.segments = segments(episodes, self.horizon, stride, max_segments)
        if not self.segments:
            raise ValueError("no segment to replay (episodes too short, or the robot never upright)")
        world = build_world(get_location(location), get_context("nominal"), None, timestep)
        self.model, self.foot_geoms = world.model, world.foot_geoms
        self._nominal = {k: getattr(self.model, k).copy()
                         for k in ("actuator_gainprm", "actuator_biasprm", "dof_damping", "dof_frictionloss",
                                   "dof_armature", "geom_friction")}
        self._data = mujoco.MjData(self.model)
        self._threads = [mujoco.MjData(self.model) for _ in range(2)]
        m = self.model
        self._gyro = m.sensor_adr[m.sensor("gyro").id]
        self._qadr = 1 + 7  # full-physics state: time, then qpos (free joint 7, then the 20 joints)
        h, k = self.horizon, np.array([seg.start for seg in self.segments])
        self.measured = np.array([seg.signals.measured[s + 1 : s + h + 1] for seg, s in zip(self.segments, k)])
        self.gyro = np.array([seg.signals.gyro[s + 1 : s + h + 1] for seg, s in zip(self.segments, k)])

    def _set_model(self, values: dict[str, float]) -> None:
        m, nom = self.model, self._nominal
        m.actuator_gainprm[:] = nom["actuator_gainprm"]
        m.actuator_biasprm[:] = nom["actuator_biasprm"]
        m.actuator_gainprm[:, 0] *= values.get("kp_scale", 1.0)
        m.actuator_biasprm[:, 1] *= values.get("kp_scale", 1.0)
        m.dof_damping[:] = nom["dof_damping"]
        m.dof_damping[6:] *= values.get("damping_scale", 1.0)
        m.dof_frictionloss[:] = nom["dof_frictionloss"]
        m.dof_frictionloss[6:] *= values.get("frictionloss_scale", 1.0)
        m.dof_armature[:] = nom["dof_armature"]
        m.dof_armature[6:] *= values.get("armature_scale", 1.0)
        m.geom_friction[:] = nom["geom_friction"]
        m.geom_friction[self.foot_geoms, 0] *= values.get("foot_friction_scale", 1.0)

    def _initial_state(self, seg: Segment, offsets: np.ndarray) -> np.ndarray:
        m, d, s, k = self.model, self._data, seg.signals, seg.start
        mujoco.mj_resetData(m, d)
        d.qpos[0:3] = 0.0  # the court's centre; the height follows from the feet below
        d.qpos[3:7] = _quat_from_gravity(s.gravity[k])
        d.qpos[7:] = s.measured[k] - offsets
        mujoco.mj_kinematics(m, d)
        d.qpos[2] = -min(self._box_bottom(d, g) for g in self.foot_geoms) + 0.0005
        d.qvel[3:6] = s.gyro[k]  # a free joint's angular velocity is in the body frame, as the gyro's
        d.qvel[6:] = (s.measured[k + 1] - s.measured[k - 1]) / (2 * CONTROL_DT)
        d.ctrl[:] = s.command[k] - offsets
        state = np.zeros(mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS))
        mujoco.mj_getState(m, d, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        return state

    def _box_bottom(self, d: mujoco.MjData, geom: int) -> float:
        half = self.model.geom_size[geom]
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
        return float(np.min(d.geom_xpos[geom][2] + corners @ d.geom_xmat[geom].reshape(3, 3).T[:, 2]))

    def predict(self, values: dict[str, float], offsets: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(encoder readings (S, H, 20), tick-averaged gyro (S, H, 3)) of every segment under ``values``."""
        offsets = np.zeros(NUM_JOINTS) if offsets is None else np.asarray(offsets, dtype=np.float64)
        self._set_model(values)
        h, n = self.horizon, self.substeps
        # the fraction of each physics step that still sees the previous command (the latency, continuous)
        lag = values.get("latency_s", SCALARS["latency_s"][0]) / self.timestep
        old = np.clip(lag - np.tile(np.arange(n), h), 0.0, 1.0)[:, None]
        states, controls = [], []
        for seg in self.segments:
            s, k = seg.signals, seg.start
            new = np.repeat(s.command[k + 1 : k + h + 1], n, axis=0)
            previous = np.repeat(s.command[k : k + h], n, axis=0)
            controls.append(old * previous + (1 - old) * new - offsets)
            states.append(self._initial_state(seg, offsets))
        state, sensordata = mujoco.rollout.rollout(self.model, self._threads, np.array(states), np.array(controls))
        q = state[:, n - 1 :: n, self._qadr : self._qadr + NUM_JOINTS] + offsets
        g = self._gyro
        gyro = sensordata[:, :, g : g + 3].reshape(len(self.segments), h, n, 3).mean(axis=2)
        return q, gyro

    def residuals(self, values: dict[str, float], offsets: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Per signal: joints (S, H, 20) rad, gyro (S, H, 3) rad/s with its mean (the robot's bias) removed."""
        q, gyro = self.predict(values, offsets)
        dg = gyro - self.gyro
        return {"joints": q - self.measured, "gyro": dg - dg.mean(axis=(0, 1))}


def residual_summary(res: dict[str, np.ndarray]) -> dict[str, float]:
    """RMS per signal: every joint (rad), the head+arm and leg groups, all joints, the gyro (rad/s)."""
    j = res["joints"]
    out = {name: float(np.sqrt(np.mean(j[:, :, i] ** 2))) for i, name in enumerate(JOINT_NAMES)}
    out["upper_joints"] = float(np.sqrt(np.mean(j[:, :, :8] ** 2)))
    out["leg_joints"] = float(np.sqrt(np.mean(j[:, :, 8:] ** 2)))
    out["joints"] = float(np.sqrt(np.mean(j**2)))
    out["gyro"] = float(np.sqrt(np.mean(res["gyro"] ** 2)))
    return out


@dataclasses.dataclass
class Calibration:
    values: dict[str, float]
    offsets: np.ndarray | None
    intervals: dict[str, float]  # 95 % half-widths
    before: dict[str, float]  # residual RMS per signal with the nominal model
    after: dict[str, float]
    segments: int
    evaluations: int
    seconds: float

    def sim_options(self) -> dict:
        """The SimConfig fields this calibration sets."""
        out = {k: float(v) for k, v in self.values.items()}
        if self.offsets is not None:
            out["joint_offsets"] = tuple(float(v) for v in self.offsets)
        return out

    def as_dict(self) -> dict:
        return {"values": self.values, "intervals_95": self.intervals,
                "joint_offsets": None if self.offsets is None else [float(v) for v in self.offsets],
                "residual_before": self.before, "residual_after": self.after, "segments": self.segments,
                "evaluations": self.evaluations, "seconds": self.seconds}


def calibrate(episodes: Sequence[JointSignals], fit: Sequence[str] = DEFAULT_FIT, offsets: bool = True,
              max_iters: int = 40, horizon: int = 6, stride: int = 5, max_segments: int | None = 80,
              location: str = "lab") -> Calibration:
    """Fit ``fit`` (names of :data:`SCALARS`) and, with ``offsets``, the legs' encoder offsets to ``episodes``."""
    from mujoco import sysid

    unknown = set(fit) - set(SCALARS)
    if unknown:
        raise ValueError(f"unknown parameters {sorted(unknown)}; known: {', '.join(SCALARS)}")
    replay = Replay(episodes, horizon, stride, max_segments, location)
    params = sysid.ParameterDict()
    for name in SCALARS:
        nominal, lo, hi = SCALARS[name]
        params.add(sysid.Parameter(name, nominal, lo, hi, frozen=name not in fit))
    if offsets:
        n = len(OFFSET_JOINTS)
        params.add(sysid.Parameter("joint_offsets", np.zeros(n), -OFFSET_LIMIT * np.ones(n), OFFSET_LIMIT * np.ones(n)))
    calls = [0]

    def unpack(p) -> tuple[dict[str, float], np.ndarray | None]:
        values = {name: float(p[name].value[0]) for name in SCALARS}
        if not offsets:
            return values, None
        full = np.zeros(NUM_JOINTS)
        full[OFFSET_JOINTS] = p["joint_offsets"].value
        return values, full

    def vector(res: dict[str, np.ndarray]) -> np.ndarray:
        return np.concatenate([res["joints"].ravel() / JOINT_SIGMA, res["gyro"].ravel() / GYRO_SIGMA])

    def residual_fn(x, p):
        p.update_from_vector(x)
        calls[0] += 1
        return [vector(replay.residuals(*unpack(p)))], None, None

    start = time.time()
    before = replay.residuals(*unpack(params))
    fitted, result = sysid.optimize(params, residual_fn, optimizer="scipy", verbose=False, max_iters=max_iters,
                                    x_scale="jac")
    values, fitted_offsets = unpack(fitted)
    after = replay.residuals(values, fitted_offsets)
    intervals: dict[str, float] = {}
    jac = getattr(result, "jac", None)
    if jac is not None and np.size(jac):
        _, half = sysid.calculate_intervals([vector(after)], np.asarray(jac))
        for n, w in zip(fitted.get_non_frozen_parameter_names(), half):  # offsets come as joint_offsets[i]
            if n.startswith("joint_offsets["):
                n = f"offset.{JOINT_NAMES[OFFSET_JOINTS[int(n[len('joint_offsets['):-1])]]}"
            intervals[n] = float(w)
    return Calibration({k: v for k, v in values.items() if k in fit}, fitted_offsets, intervals,
                       residual_summary(before), residual_summary(after), len(replay.segments), calls[0],
                       time.time() - start)


def plot_calibration(result: Calibration, path, robot: str = ""):
    """Replay residual per joint and of the gyro, nominal model against calibrated (PNG)."""
    from pathlib import Path

    from wildwalk.eval.curves import pyplot

    plt = pyplot()
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(12, 4), gridspec_kw={"width_ratios": [6, 1]})
    x = np.arange(NUM_JOINTS)
    ax.bar(x - 0.2, [result.before[j] * 1000 for j in JOINT_NAMES], 0.4, label="nominal model")
    ax.bar(x + 0.2, [result.after[j] * 1000 for j in JOINT_NAMES], 0.4, label="calibrated")
    ax.set_xticks(x, JOINT_NAMES, rotation=60, ha="right", fontsize=8)
    ax.set_ylabel("replay residual RMS (mrad)")
    ax.set_title(f"{robot}: joints, {result.segments} replayed segments")
    ax.legend()
    ax2.bar([0, 1], [result.before["gyro"], result.after["gyro"]], color=["C0", "C1"])
    ax2.set_xticks([0, 1], ["nominal", "calibrated"])
    ax2.set_ylabel("gyro residual RMS (rad/s)")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
