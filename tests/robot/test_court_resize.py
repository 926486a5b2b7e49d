"""Moving a simulated court's walls with the robot in it (SimOP3.set_court_size), on real MuJoCo: the moved walls
stop the robot and are what its camera sees, the motion carries on unchanged, and a wall is never moved onto it:
a robot too close to a new wall's place gets the smaller pen built around it."""

import numpy as np
import pytest

from wildwalk.errors import ConfigError
from wildwalk.robot.joint_limits import WALK_READY
from wildwalk.robot.sim_op3 import SimConfig, SimOP3

START = (0.8, 0.0, 0.0)  # facing +x, 0.7 m from where a 3 x 3 m court's +x wall stands


def _robot(court, camera=False, start=START, seed=3):
    return SimOP3(SimConfig(court_size=court, start_pose=start, camera=camera, sensor_noise=False), seed=seed)


def test_a_shrunk_court_is_the_court_built_at_that_size_and_the_motion_carries_on():
    moved, built = _robot((8.0, 8.0), camera=True), _robot((3.0, 3.0), camera=True)
    try:
        before = moved.render_egocentric()
        np.testing.assert_array_equal(moved.set_court_size((3.0, 3.0)), [0.0, 0.0])
        assert moved.world.layout.half_x == 1.5 and moved.config.court_size == (3.0, 3.0)
        np.testing.assert_array_equal(moved.model.geom_pos, built.model.geom_pos)
        np.testing.assert_array_equal(moved.model.geom_size, built.model.geom_size)
        for _ in range(20):
            frame_m, frame_b = moved.act(WALK_READY), built.act(WALK_READY)
        # the physics continues exactly as in the court built at that size, and the camera sees the moved wall
        np.testing.assert_array_equal(moved.data.qpos, built.data.qpos)
        np.testing.assert_array_equal(frame_m.joint_pos, frame_b.joint_pos)
        np.testing.assert_array_equal(frame_m.image, frame_b.image)
        assert np.abs(frame_m.image.astype(int) - before.astype(int)).mean() > 5  # a wall 0.7 m ahead, not 3.2 m
    finally:
        moved.close()
        built.close()


def _shove(robot) -> tuple[bool, float]:
    """Shove the robot towards +x for 3 s: (touched a wall, the furthest any of its bodies got along x)."""
    robot.data.qvel[0] = 1.5
    touched, furthest = False, -np.inf
    for _ in range(60):
        robot.data.xfrc_applied[robot.world.torso_body, :3] = [15.0, 0, 0]
        robot.act(WALK_READY)
        touched |= robot.wall_contact()
        furthest = max(furthest, float(robot.data.xpos[1:, 0].max()))
    return touched, furthest


def test_a_moved_wall_stops_the_robot():
    moved, unmoved = _robot((8.0, 8.0), start=(1.0, 0.0, 0.0)), _robot((8.0, 8.0), start=(1.0, 0.0, 0.0))
    try:
        np.testing.assert_array_equal(moved.set_court_size((3.2, 3.2)), [0.0, 0.0])
        touched, furthest = _shove(moved)
        assert touched and furthest < 1.6  # against the moved +x wall's inner face
        touched, furthest = _shove(unmoved)
        assert not touched and furthest > 1.6  # the same shove in the 8 x 8 m court carries it past that place
    finally:
        moved.close()
        unmoved.close()


def test_a_robot_in_a_new_wall_s_way_gets_the_pen_built_around_it_and_bad_sizes_are_refused():
    robot, inside = _robot((8.0, 8.0), start=(2.5, -0.3, 0.0)), _robot((3.0, 3.0), start=(1.0, -0.3, 0.0))
    try:
        before = robot.data.qpos.copy()
        shift = robot.set_court_size((3.0, 3.0))
        # the +x wall would stand 1 m behind it: the pen is placed so that it stands start_margin inside
        np.testing.assert_allclose(shift, [1.0 - before[0], 0.0])
        np.testing.assert_allclose(robot.data.qpos[0], 1.0)
        np.testing.assert_array_equal(robot.data.qpos[1:], before[1:])  # height, attitude, joints as they were
        for _ in range(20):  # and it moves on as one placed at that spot of that court does
            robot.act(WALK_READY)
            inside.act(WALK_READY)
        np.testing.assert_allclose(robot.data.qpos[7:], inside.data.qpos[7:], atol=1e-3)
        with pytest.raises(ConfigError, match="court_size"):
            robot.set_court_size((40.0, 4.0))
    finally:
        robot.close()
        inside.close()
    extra = SimOP3(SimConfig(context="extra-wall", camera=False), seed=1)
    with pytest.raises(ConfigError, match="extra wall"):
        extra.set_court_size((6.0, 6.0))
    extra.close()
