"""Body velocity from joint encoders and the orientation estimate, assuming the lowest foot point stands still.

This is the paper's (and Hafner et al.'s) proprioceptive velocity: with no motion capture, the robot infers how
its torso moves over the ground from how its legs move relative to it. Forward kinematics of the MuJoCo model
gives the corners of both soles in the torso frame, p(q). Rotated by the yaw-free part of the orientation
estimate, h = R_tilt · p are the sole points relative to the torso in the *heading frame* (z vertical, x forward).
The lowest point is assumed in stationary ground contact (no slip), so the torso moves opposite to it:

    x_torso = x_contact − Rz(ψ) h   ⇒   v_heading = −(h_t − Rz(−Δψ) h_{t−1}) / Δt

where Δψ is the gyro-integrated heading change over the step (turning on the stance foot moves the torso too).
The result is in the heading frame: v[0] forward, v[1] left, v[2] up.

Why the sole's corners and not its centre: a walking foot rolls over its heel at touch-down and its toe at
push-off, and then the point that stays put is an edge, not the centre. On a scripted open-loop gait in
simulation the corner version estimated the mean forward speed at 95-98% of the truth (the centre: 76-85%)
and cut the vertical error by a third (``python -m wildwalk.task.velocity_eval --walk``). The lowest point is
chosen by its height averaged over both ends of the step, so a foot touching down at the very end of a step does
not take over a step it spent in the air. The estimate is wrong whenever that point slips or nothing touches the
ground (falling, sitting, kicking); the reward clips it for that reason.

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

FOOT_BODIES = ("l_ank_roll_link", "r_ank_roll_link")
TORSO_BODY = "body_link"


def kinematic_spec() -> mujoco.MjSpec:
    """The OP3's description (Menagerie ``robotis_op3``, via the sim's loader) without meshes, not yet compiled."""
    from wildwalk.sim.model import load_op3_spec

    spec = load_op3_spec()
    for geom in list(spec.geoms):
        if geom.type == mujoco.mjtGeom.mjGEOM_MESH:
            spec.delete(geom)
    for mesh in list(spec.meshes):
        spec.delete(mesh)
    return spec


@functools.cache
def kinematic_model() -> mujoco.MjModel:
    """The OP3's kinematic tree without meshes: forward kinematics only, fast to compile.

    The robot description is the same for the simulated and the real robot, so this is not simulator state.
    """
    return kinematic_spec().compile()


def sole_points(model: mujoco.MjModel, body: int) -> np.ndarray:
    """(n, 3) corners of the bottom faces of a foot's box geoms (op3.xml class "foot"), in the foot body's frame."""
    points = []
    for g in np.flatnonzero((model.geom_bodyid == body) & (model.geom_type == mujoco.mjtGeom.mjGEOM_BOX)):
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, model.geom_quat[g])
        sx, sy, sz = model.geom_size[g]
        for cx in (-sx, sx):
            for cy in (-sy, sy):
                points.append(model.geom_pos[g] + rot.reshape(3, 3) @ np.array([cx, cy, -sz]))
    if not points:
        raise ValueError(f"body {model.body(body).name!r} has no box geoms to stand on")
    return np.array(points)


class LegKinematics:
    """Sole corner points of both feet in the torso frame as a function of the 20 joint positions."""

    def __init__(self, model: mujoco.MjModel | None = None):
        self.model = kinematic_model() if model is None else model
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._qadr = np.array([m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in JOINT_NAMES])
        self._feet = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in FOOT_BODIES]
        self._torso = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, TORSO_BODY)
        if min(self._feet) < 0 or self._torso < 0:
            raise ValueError("model lacks the OP3's body_link / ank_roll_link bodies")
        self._points = [sole_points(m, b) for b in self._feet]
        # which foot (0 left, 1 right) each row of points_in_torso() belongs to
        self.foot_of_point = np.concatenate([np.full(len(p), i) for i, p in enumerate(self._points)])

    def points_in_torso(self, joint_pos: np.ndarray) -> np.ndarray:
        """(n, 3): all sole corner points, left foot first, in the torso (body_link) frame, metres."""
        d = self.data
        d.qpos[:] = self.model.qpos0
        d.qpos[self._qadr] = joint_pos
        mujoco.mj_kinematics(self.model, d)
        torso_pos, torso_rot = d.xpos[self._torso], d.xmat[self._torso].reshape(3, 3)
        world = [d.xpos[b] + pts @ d.xmat[b].reshape(3, 3).T for b, pts in zip(self._feet, self._points, strict=True)]
        return (np.concatenate(world) - torso_pos) @ torso_rot

    def soles_in_torso(self, joint_pos: np.ndarray) -> np.ndarray:
        """(2, 3): the centre of each sole (mean of its corners) in the torso frame."""
        pts = self.points_in_torso(joint_pos)
        return np.array([pts[self.foot_of_point == i].mean(axis=0) for i in range(2)])


def contact_point(points: np.ndarray, prev_points: np.ndarray) -> int:
    """The sole point assumed to stand still over a step: the lowest on average over both ends of it (heading-frame
    points at the step's end and start; module docstring). Its depth is the reward's support height."""
    return int(np.argmin(points[:, 2] + prev_points[:, 2]))


def foot_height_difference(points: np.ndarray, foot_of_point: np.ndarray) -> float:
    """Height of the right sole's lowest point above the left's (m) from heading-frame sole points: > 0 while the
    right foot is lifted, < 0 while the left is."""
    z = points[:, 2]
    return float(z[foot_of_point == 1].min() - z[foot_of_point == 0].min())


class VelocityEstimator:
    """Stateful no-slip velocity estimate over consecutive sensor frames (heading frame, m/s)."""

    def __init__(self, nominal_dt: float, kinematics: LegKinematics | None = None):
        self.nominal_dt = nominal_dt
        self.kinematics = LegKinematics() if kinematics is None else kinematics
        self._prev_points: np.ndarray | None = None  # sole points in the heading frame at the previous frame
        self._prev_time = 0.0
        self.velocity = np.zeros(3)
        self.stance_foot = 0  # 0 left, 1 right: the foot of the contact point last used
        # How far the lowest sole point is below the torso (heading frame, m): ≈ 0.245 standing in walk-ready,
        # ≈ 0.12 or less sitting. The reward pays velocity only when the robot can be standing on that point.
        self.support_height = 0.0
        # How far the right sole's lowest point is above the left's (heading frame, m; negative: the left is higher):
        # which foot is lifted, for the reward's stepping term. 0 with both feet on the floor.
        self.foot_height_difference = 0.0

    def points_in_heading_frame(self, frame: SensorFrame) -> np.ndarray:
        return self.kinematics.points_in_torso(frame.joint_pos) @ tilt_matrix(frame.orientation).T

    def reset(self, frame: SensorFrame) -> None:
        self._prev_points = self.points_in_heading_frame(frame)
        self._prev_time = float(frame.time)
        self.velocity = np.zeros(3)
        self.support_height = float(-self._prev_points[:, 2].min())
        self.foot_height_difference = foot_height_difference(self._prev_points, self.kinematics.foot_of_point)

    def update(self, frame: SensorFrame, heading_delta: float) -> np.ndarray:
        """Velocity over the step ending at ``frame``; ``heading_delta`` is the heading change over that step."""
        points = self.points_in_heading_frame(frame)
        if self._prev_points is None:
            self._prev_points, self._prev_time = points, float(frame.time)
            self.support_height = float(-points[:, 2].min())
            self.foot_height_difference = foot_height_difference(points, self.kinematics.foot_of_point)
            return self.velocity.copy()
        dt = float(frame.time) - self._prev_time
        if not (0.0 < dt < 10 * self.nominal_dt):
            dt = self.nominal_dt
        contact = contact_point(points, self._prev_points)
        self.stance_foot = int(self.kinematics.foot_of_point[contact])
        self.velocity = -(points[contact] - rot_z(-heading_delta) @ self._prev_points[contact]) / dt
        self.support_height = float(-points[contact, 2])
        self.foot_height_difference = foot_height_difference(points, self.kinematics.foot_of_point)
        self._prev_points, self._prev_time = points, float(frame.time)
        return self.velocity.copy()
