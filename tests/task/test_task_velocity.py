"""The no-slip velocity estimate against the simulator's true torso velocity on a scripted motion."""

from __future__ import annotations

import numpy as np
import pytest

from wildwalk.robot.joint_limits import WALK_READY
from wildwalk.task.velocity import LegKinematics, VelocityEstimator
from wildwalk.task.velocity_eval import measure_velocity_error, measure_walk


def test_estimate_tracks_true_velocity_on_a_scripted_motion():
    result = measure_velocity_error(seconds=6.0, seed=0, sensor_noise=True)
    print(result)  # the figures the report quotes (pytest -s)
    assert result["max_true_inclination_deg"] < 25  # the motion itself is sane: the robot stayed on its feet
    fwd_err, left_err, up_err = result["rms_error"]
    fwd_true, _, up_true = result["rms_true"]
    assert fwd_err < 0.3 * fwd_true and fwd_err < 0.02  # m/s
    assert up_err < 0.3 * up_true
    assert left_err < 0.02
    assert result["correlation"][0] > 0.9 and result["correlation"][2] > 0.9


def test_leg_kinematics_is_symmetric_in_walk_ready():
    soles = LegKinematics().soles_in_torso(np.array(WALK_READY))
    left, right = soles
    assert np.allclose(left[[0, 2]], right[[0, 2]], atol=2e-3)
    assert left[1] == pytest.approx(-right[1]) and left[1] > 0.03
    assert -0.27 < left[2] < -0.2  # feet about a leg's length below the torso


def test_walking_gait_is_estimated_and_paid_more_than_standing():
    """A scripted open-loop gait (stance switches, heel and toe rolls, some slip) through the whole env."""
    result = measure_walk(seconds=5.0, seed=0)
    print(result)
    assert not result["fell"]
    true, est = result["true_mean_forward_speed"], result["estimated_mean_forward_speed"]
    assert true > 0.05  # the gait does walk forward
    assert abs(est - true) < 0.25 * true  # the no-slip estimate gets the mean speed right
    assert result["reward_per_step_walking"] > result["reward_per_step_standing"] + 0.08
    assert result["reward_per_step_standing"] > 0.05  # and standing beats lying (0, see test_task_reward)


class PlantedFoot:
    """Sole points of a torso that moves over a planted foot, as the kinematics would report them: each frame's
    points are set by the test from the world geometry (the estimator asks for them by joint positions)."""

    def __init__(self):
        self.points = None
        self.foot_of_point = np.array([0, 0, 1, 1])  # two points of the stance foot, two of the swing foot

    def points_in_torso(self, joint_pos):
        return self.points


def _rot_z(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@pytest.mark.parametrize("speed", [0.0, 0.2])
def test_estimate_while_turning_is_the_torso_velocity_in_the_new_heading_frame(make_frame, speed):
    """A torso turning left at 2 rad/s — on the spot, or walking a 0.1 m-radius circle — over a foot planted on
    the ground: the estimate must be the torso's true displacement over each step, in the heading frame at its end.

    The reference comes from the world geometry alone: torso at x_k with heading ψ_k, foot at p, the foot seen
    from the torso at Rz(−ψ_k)(p − x_k). Mutations killed: the sign of the heading rotation flipped, the heading
    change ignored (a torso spinning on the spot would read 0.2 m/s of sideways motion)."""
    dt, omega = 0.05, 2.0
    planted = np.array([0.03, 0.04, -0.245])  # world, relative to the torso's start
    swing = np.array([[0.05, -0.04, -0.20], [0.01, -0.04, -0.20]])  # the other foot, in the air (torso frame)
    kin = PlantedFoot()
    est = VelocityEstimator(dt, kinematics=kin)

    def torso(k):
        psi = omega * k * dt
        r = speed / omega  # a circle of radius r to the left, travelled at ``speed`` along the heading
        return np.array([r * np.sin(psi), r * (1 - np.cos(psi)), 0.0]), psi

    def set_points(k):
        x, psi = torso(k)
        stance = _rot_z(-psi) @ (planted - x)
        kin.points = np.vstack([stance, stance + [0.02, 0.0, 0.0], swing])

    set_points(0)
    est.reset(make_frame(0.0))
    for k in range(1, 8):
        set_points(k)
        v = est.update(make_frame(k * dt), omega * dt)
        (x0, _), (x1, psi1) = torso(k - 1), torso(k)
        true = _rot_z(-psi1) @ (x1 - x0) / dt
        np.testing.assert_allclose(v, true, atol=1e-9)
        assert est.stance_foot == 0
    assert np.linalg.norm(v) == pytest.approx(speed * np.sinc(omega * dt / 2 / np.pi), abs=1e-9)  # chord / dt


def test_sole_points_are_the_bottom_corners_of_the_foot_boxes_of_the_simulated_robot():
    """Forward kinematics of the measured joints puts the sole corners where the simulator has the bottom corners
    of the foot boxes: standing in walk-ready the lowest is at the floor (support height = torso height above the
    floor), every corner lies in a box's bottom face. Kills: corners taken on the top face (+sz) or mirrored
    through the box centre, and geoms other than the foot boxes counted (| for & in the geom filter)."""
    import mujoco

    from wildwalk.robot.sim_op3 import SimConfig, SimOP3
    from wildwalk.task.velocity import FOOT_BODIES, LegKinematics

    robot = SimOP3(SimConfig(camera=False, sensor_noise=False), seed=0)
    try:
        kin = LegKinematics()
        m, d = robot.model, robot.data
        feet = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in FOOT_BODIES]
        boxes = [g for g in range(m.ngeom) if m.geom_bodyid[g] in feet and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX]
        assert len(kin.foot_of_point) == 4 * len(boxes)  # four bottom corners per foot box, nothing else
        # PRIVILEGED ground truth: the lowest point of every foot box in the world, from the simulator's own state.
        lowest = min(d.geom_xpos[g][2] - abs(d.geom_xmat[g].reshape(3, 3)[2]) @ m.geom_size[g] for g in boxes)
        torso_z = robot.true_pose()[0][2]
        pts = kin.points_in_torso(robot.observe().joint_pos)
        _, quat = robot.true_pose()
        from wildwalk.task.attitude import rotation_matrix

        world_z = (pts @ rotation_matrix(quat).T)[:, 2]
        assert abs((torso_z + world_z.min()) - lowest) < 0.004  # FK's lowest corner is the boxes' lowest point
        assert abs(lowest) < 0.01  # and that is on the floor: the robot stands on it
    finally:
        robot.close()
