"""SimOP3 end to end on real MuJoCo: standing, walls, sensors, camera, stand-up, limits, seeding, config errors."""

import math

import mujoco
import numpy as np
import pytest

from wildwalk.errors import ConfigError
from wildwalk.robot.base import Robot, SensorFrame
from wildwalk.robot.imu_filter import roll_pitch
from wildwalk.robot.joint_limits import JOINT_LOWER, JOINT_UPPER, WALK_READY
from wildwalk.robot.sim_op3 import ENCODER_RESOLUTION, SimConfig, SimOP3


def _tilt(quat) -> float:
    """Angle between the torso's z axis and world up."""
    w, x, y, z = quat
    return math.acos(np.clip(1 - 2 * (x * x + y * y), -1, 1))


@pytest.fixture(scope="module")
def robot():
    r = SimOP3(SimConfig(), seed=7)
    yield r
    r.close()


@pytest.fixture(scope="module")
def blind():
    r = SimOP3(SimConfig(camera=False, context="extra-wall"), seed=3)
    yield r
    r.close()


def test_is_a_robot_and_frames_are_well_formed(robot):
    assert isinstance(robot, Robot)
    frame = robot.act(WALK_READY)
    assert isinstance(frame, SensorFrame) and frame.is_finite()
    assert frame.joint_pos.shape == (20,) and frame.accel.shape == (3,) and frame.gyro.shape == (3,)
    assert frame.orientation.shape == (4,) and abs(np.linalg.norm(frame.orientation) - 1) < 1e-9
    assert frame.image.shape == (64, 64, 3) and frame.image.dtype == np.uint8
    assert frame.image.std() > 3  # not blank
    assert frame.time == pytest.approx(robot.sim_time)
    ticks = frame.joint_pos / ENCODER_RESOLUTION
    np.testing.assert_allclose(ticks, np.round(ticks), atol=1e-6)  # 4096 steps per turn
    assert robot.observe() is frame


def test_stands_holding_walk_ready(blind):
    blind.new_episode(teleport=True)
    for _ in range(60):  # 3 s
        frame = blind.act(WALK_READY)
    pos, quat = blind.true_pose()
    assert pos[2] > 0.22 and _tilt(quat) < math.radians(15)
    assert np.linalg.norm(blind.true_velocity()) < 0.05
    # The orientation estimate from gyro + accelerometer agrees with the truth in roll and pitch.
    true_rp = roll_pitch(quat)
    np.testing.assert_allclose(roll_pitch(frame.orientation), true_rp, atol=math.radians(3))
    assert np.linalg.norm(frame.accel) == pytest.approx(9.81, abs=0.3)
    np.testing.assert_allclose(frame.joint_pos, WALK_READY, atol=0.08)


def test_teleport_starts_clear_of_walls_with_varied_headings(blind):
    layout = blind.world.layout
    headings = []
    last_time = blind.observe().time
    for _ in range(8):
        frame = blind.new_episode(teleport=True)
        assert frame.time > last_time  # the robot's clock is monotonic across teleports
        last_time = frame.time
        pos, quat = blind.true_pose()
        assert layout.inside(pos[:2], margin=blind.config.start_margin - 0.05)
        assert layout.distance_to_extra_wall(pos[:2]) > blind.config.start_margin - 0.05
        assert pos[2] > 0.22 and _tilt(quat) < math.radians(15)  # standing, settled
        assert not blind.wall_contact()
        headings.append(2 * math.atan2(quat[3], quat[0]))
    assert np.ptp(np.unwrap(headings)) > 1.0


def test_walls_stop_it(blind):
    """Shove the robot hard towards a wall for 3 s: it ends against the wall, never beyond it."""
    blind.new_episode(teleport=True)
    layout = blind.world.layout
    blind.data.qpos[0:2] = [layout.half_x - 0.5, -layout.half_y / 2]  # half a metre from wall_px
    blind.data.qvel[0] = 1.5  # and already moving towards it
    touched = False
    for _ in range(60):
        blind.data.xfrc_applied[blind.world.torso_body, :3] = [15.0, 0, 0]  # +x, towards wall_px
        blind.act(WALK_READY)
        touched |= blind.wall_contact()
        assert np.all(blind.data.xpos[1:, 0] < layout.half_x + 0.01)  # every body inside the inner face
    blind.data.xfrc_applied[:] = 0
    assert touched
    assert blind.true_pose()[0][0] > layout.half_x - 0.5


def test_act_clips_to_joint_limits_and_rejects_bad_input(blind):
    blind.new_episode(teleport=True)
    for sign in (1, -1):
        blind.act(np.full(20, 5.0 * sign))
        commanded = blind.data.ctrl + blind.world.joint_offsets
        assert np.all(commanded >= JOINT_LOWER - 1e-9) and np.all(commanded <= JOINT_UPPER + 1e-9)
    with pytest.raises(ValueError, match="finite"):
        blind.act(np.full(20, np.nan))
    with pytest.raises(ValueError, match="shape"):
        blind.act(np.zeros(12))


@pytest.mark.parametrize("side,page", [("front", 122), ("back", 123)])
def test_stand_up_from_lying(blind, side, page):
    blind.new_episode(teleport=True)
    blind.lie_down(side)
    assert blind.true_pose()[0][2] < 0.12
    frame = blind.stand_up(page)
    for _ in range(20):
        frame = blind.act(WALK_READY)
    pos, quat = blind.true_pose()
    assert pos[2] > 0.22 and _tilt(quat) < math.radians(20), (side, page, pos)
    assert frame.is_finite()


def test_latency_delays_the_command():
    responses = {}
    for latency in (0.0, 0.04):
        r = SimOP3(SimConfig(camera=False, latency_s=latency, sensor_noise=False), seed=0)
        target = WALK_READY.copy()
        target[0] += 0.5  # turn the head
        r.act(target)
        responses[latency] = r.data.qpos[7] - WALK_READY[0]
        r.close()
    assert responses[0.0] > 1.5 * responses[0.04] > 0


def test_seed_reproduces_and_episodes_look_different():
    a, b, c = (SimOP3(SimConfig(), seed=s) for s in (11, 11, 12))
    try:
        fa, fb, fc = a.observe(), b.observe(), c.observe()
        np.testing.assert_array_equal(fa.image, fb.image)
        np.testing.assert_array_equal(fa.joint_pos, fb.joint_pos)
        np.testing.assert_array_equal(a.true_pose()[0], b.true_pose()[0])
        assert not np.array_equal(fa.image, fc.image)
        c.seed(11)  # re-seeding an existing robot gives the same first episode as building it with that seed
        fc = c.new_episode(teleport=True)
        np.testing.assert_array_equal(fc.image, fa.image)
        np.testing.assert_array_equal(c.true_pose()[0], a.true_pose()[0])
        images = [fa.image] + [a.new_episode(teleport=False).image for _ in range(3)]
        for i in range(len(images) - 1):
            assert np.abs(images[i].astype(int) - images[i + 1].astype(int)).mean() > 2
    finally:
        for r in (a, b, c):
            r.close()


def test_contexts_change_what_they_should():
    black = SimOP3(SimConfig(context="black-floor", location="lab"), seed=1)
    worn = SimOP3(SimConfig(context="robot3", camera=False), seed=1)
    try:
        floor_pixels = black.render_top_down(96)[40:56, 30:40]  # a patch of floor near the court centre
        assert floor_pixels.mean() < 40
        # robot3's encoders are offset: standing in walk-ready, it reads walk-ready but its joints are elsewhere.
        np.testing.assert_allclose(worn.data.qpos[7:] + worn.world.joint_offsets, WALK_READY, atol=0.08)
        assert np.abs(worn.world.joint_offsets).max() > 0.01
    finally:
        black.close()
        worn.close()


def test_open_floor_has_the_walls_far_and_starts_where_the_court_would_be():
    """The "open" context: walls 8 m farther out on every side, random starts inside the location's own court
    (so its evaluations start as nominal ones do, with no wall near)."""
    nominal = SimOP3(SimConfig(camera=False), seed=2)
    open_floor = SimOP3(SimConfig(camera=False, context="open"), seed=2)
    try:
        court, far = nominal.world.layout, open_floor.world.layout
        assert (far.half_x, far.half_y) == (court.half_x + 8.0, court.half_y + 8.0)
        for _ in range(12):
            open_floor.new_episode(teleport=True)
            xy = open_floor.true_pose()[0][:2]
            assert court.inside(xy, margin=open_floor.config.start_margin - 0.05)  # where a nominal start lies
            assert min(far.half_x - abs(xy[0]), far.half_y - abs(xy[1])) > 8.0  # every wall > 8 m away
    finally:
        nominal.close()
        open_floor.close()


def test_views_render(robot):
    top = robot.render_top_down(128)
    third = robot.render_third_person(160, 120)
    assert top.shape == (128, 128, 3) and third.shape == (120, 160, 3)
    assert top.std() > 3 and third.std() > 3


def test_config_errors_name_the_field():
    for kwargs, field in [({"location": "moon"}, "location"), ({"context": "x"}, "context"),
                          ({"latency_s": 0.2}, "latency_s"), ({"timestep": 0.003}, "timestep"),
                          ({"court_size": (0.5, 4.0)}, "court_size"), ({"image_size": 65}, "image_size"),
                          ({"gyro_noise": -1.0}, "gyro_noise")]:
        with pytest.raises(ConfigError, match=field):
            SimConfig(**kwargs)


def test_the_court_is_drawn_without_what_made_rendering_slow(robot):
    """Rendering speed is measured by ``wildwalk bench`` (``python -m wildwalk.sim.bench``: ~2,000 frames/s on an idle
    core, target 1,000), not timed here; this checks the model settings whose loss cost 3-20x in llvmpipe before:
    no shadows, no reflections, one quad per box face, and planes drawn as one cell instead of a fine grid."""
    import mujoco

    from wildwalk.sim.arena import PLANE_GRID

    m = robot.model
    assert not m.light_castshadow.any()
    assert float(m.mat_reflectance.max()) == 0.0
    assert m.vis.quality.numquads == 1
    planes = m.geom_type == mujoco.mjtGeom.mjGEOM_PLANE
    assert planes.sum() >= 6 and np.all(m.geom_size[planes, 2] == PLANE_GRID)


def test_own_body_is_visible_to_the_camera(robot):
    """The robot is drawn (collision meshes) in its own camera: an arm raised in front of the lens shows up."""
    robot.new_episode(teleport=True)
    q = WALK_READY.copy()
    q[0:2] = [0.64, -0.78]  # head turned left and down
    robot.data.qpos[7:] = q
    mujoco.mj_forward(robot.model, robot.data)
    arm_down = robot.render_egocentric()
    q[2:5] = [-1.9, 1.59, -0.77]  # left arm raised in front of the head (outside the policy's ranges)
    robot.data.qpos[7:] = q
    mujoco.mj_forward(robot.model, robot.data)
    arm_up = robot.render_egocentric()
    assert np.abs(arm_up.astype(int) - arm_down.astype(int)).mean() > 10
