"""Body velocity from joint encoders and the orientation estimate, assuming the lowest foot stands still.

This is the paper's (and Hafner et al.'s) proprioceptive velocity: with no motion capture, the robot infers how
its torso moves over the ground from how its legs move relative to it. Forward kinematics of the MuJoCo model
gives each foot's sole centre in the torso frame, p(q). Rotated by the yaw-free part of the orientation estimate,
h = R_tilt · p is the foot relative to the torso in the *heading frame* (z vertical, x forward). The lower foot is
assumed in stationary ground contact (no slip), so the torso moves opposite to it:

    x_torso = x_foot − Rz(ψ) h   ⇒   v_heading = −(h_t − Rz(−Δψ) h_{t−1}) / Δt

where Δψ is the gyro-integrated heading change over the step (turning on the stance foot moves the torso too).
The result is in the heading frame: v[0] forward, v[1] left, v[2] up. It is wrong whenever the lowest foot slips
or is in the air (while falling, sitting, kicking); the reward clips it for that reason.

Only joint positions, roll/pitch and the gyro enter, so the same code runs on the real robot; the model is used
purely as a kinematic description (no simulation state is read).
"""

from __future__ import annotations

import functools

import numpy as np

import wildwalk.sim  # noqa: F401  (selects headless GL before mujoco is first imported)
import mujoco  # noqa: E402

from wildwalk.robot.base import JOINT_NAMES, SensorFrame  # noqa: E402
from wildwalk.task.attitude import rot_z, tilt_matrix  # noqa: E402

# Sole centre of each foot in its ank_roll_link frame: the foot boxes (op3.xml, class "foot") sit at
# (0.024, ±0.013, −0.0265) with half-height 0.004, so the bottom face's centre is 0.0305 m below the link.
FOOT_BODIES = ("l_ank_roll_link", "r_ank_roll_link")
SOLE_OFFSETS = (np.array([0.024, 0.013, -0.0305]), np.array([0.024, -0.013, -0.0305]))
TORSO_BODY = "body_link"


@functools.cache
def kinematic_model() -> mujoco.MjModel:
    """The OP3's kinematic tree (Menagerie ``robotis_op3``, via the sim's loader) without meshes: forward
    kinematics only, fast to compile.

    The robot description is the same for the simulated and the real robot, so this is not simulator state.
    """
    from wildwalk.sim.model import load_op3_spec

    spec = load_op3_spec()
    for geom in list(spec.geoms):
        if geom.type == mujoco.mjtGeom.mjGEOM_MESH:
            spec.delete(geom)
    for mesh in list(spec.meshes):
        spec.delete(mesh)
    return spec.compile()


class LegKinematics:
    """Sole centres of both feet in the torso frame as a function of the 20 joint positions."""

    def __init__(self, model: mujoco.MjModel | None = None):
        self.model = kinematic_model() if model is None else model
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._qadr = np.array([m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in JOINT_NAMES])
        self._feet = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in FOOT_BODIES]
        self._torso = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, TORSO_BODY)
        if min(self._feet) < 0 or self._torso < 0:
            raise ValueError("model lacks the OP3's body_link / ank_roll_link bodies")

    def soles_in_torso(self, joint_pos: np.ndarray) -> np.ndarray:
        """(2, 3): left and right sole centres in the torso (body_link) frame, metres."""
        d = self.data
        d.qpos[:] = self.model.qpos0
        d.qpos[self._qadr] = joint_pos
        mujoco.mj_kinematics(self.model, d)
        torso_pos, torso_rot = d.xpos[self._torso], d.xmat[self._torso].reshape(3, 3)
        out = np.empty((2, 3))
        for i, (body, offset) in enumerate(zip(self._feet, SOLE_OFFSETS, strict=True)):
            world = d.xpos[body] + d.xmat[body].reshape(3, 3) @ offset
            out[i] = torso_rot.T @ (world - torso_pos)
        return out


class VelocityEstimator:
    """Stateful no-slip velocity estimate over consecutive sensor frames (heading frame, m/s)."""

    def __init__(self, nominal_dt: float, kinematics: LegKinematics | None = None):
        self.nominal_dt = nominal_dt
        self.kinematics = LegKinematics() if kinematics is None else kinematics
        self._prev_feet: np.ndarray | None = None  # (2, 3) feet in the heading frame at the previous frame
        self._prev_time = 0.0
        self.velocity = np.zeros(3)
        self.stance_foot = 0  # 0 left, 1 right

    def feet_in_heading_frame(self, frame: SensorFrame) -> np.ndarray:
        return self.kinematics.soles_in_torso(frame.joint_pos) @ tilt_matrix(frame.orientation).T

    def reset(self, frame: SensorFrame) -> None:
        self._prev_feet = self.feet_in_heading_frame(frame)
        self._prev_time = float(frame.time)
        self.velocity = np.zeros(3)

    def update(self, frame: SensorFrame, heading_delta: float) -> np.ndarray:
        """Velocity over the step ending at ``frame``; ``heading_delta`` is the heading change over that step."""
        feet = self.feet_in_heading_frame(frame)
        if self._prev_feet is None:
            self._prev_feet, self._prev_time = feet, float(frame.time)
            return self.velocity.copy()
        dt = float(frame.time) - self._prev_time
        if not (0.0 < dt < 10 * self.nominal_dt):
            dt = self.nominal_dt
        # The stance foot: the lower one, averaged over both ends of the step so that a foot touching down at the
        # very end of the step does not take over a step it spent in the air.
        self.stance_foot = int(np.argmin(feet[:, 2] + self._prev_feet[:, 2]))
        now, before = feet[self.stance_foot], self._prev_feet[self.stance_foot]
        self.velocity = -(now - rot_z(-heading_delta) @ before) / dt
        self._prev_feet, self._prev_time = feet, float(frame.time)
        return self.velocity.copy()
