"""The loose-knee context: 0.05 rad of free play on the left knee, measurable as such, everything else nominal."""

import numpy as np
import pytest

from wildwalk.errors import ConfigError
from wildwalk.robot.base import JOINT_NAMES
from wildwalk.robot.joint_limits import WALK_READY
from wildwalk.robot.sim_op3 import SimConfig, SimOP3
from wildwalk.sim.locations import RobotVariant, get_context

L_KNEE, R_KNEE = JOINT_NAMES.index("l_knee"), JOINT_NAMES.index("r_knee")
GAP = dict(get_context("loose-knee").robot.backlash)["l_knee"]


def _play(robot: SimOP3, joint: int, torque: float = 1.0) -> float:
    """Lying on its back, legs in the air, servos holding walk-ready: how far the joint moves between being pushed
    with +torque and with -torque (N m) — 2 torque / kp for a sound servo, plus twice the gap for a loose one."""
    robot.lie_down("back")
    positions = []
    for sign in (1.0, -1.0):
        robot.data.qfrc_applied[:] = 0.0
        robot.data.qfrc_applied[6 + joint] = sign * torque
        for _ in range(20):
            frame = robot.act(WALK_READY)
        positions.append(frame.joint_pos[joint])
    robot.data.qfrc_applied[:] = 0.0
    return positions[0] - positions[1]


@pytest.fixture(scope="module")
def robots():
    made = {ctx: SimOP3(SimConfig(context=ctx, camera=False, sensor_noise=False), seed=0)
            for ctx in ("nominal", "loose-knee")}
    yield made
    for r in made.values():
        r.close()


def test_the_loose_knee_has_free_play_of_twice_its_gap(robots):
    assert GAP == 0.05
    nominal, loose = (_play(robots[c], L_KNEE) for c in ("nominal", "loose-knee"))
    assert 1.4 * GAP < loose - nominal < 2.2 * GAP  # measured: 0.086 (the leg's friction takes some)
    # the other knee is as tight as on the nominal robot
    assert _play(robots["loose-knee"], R_KNEE) == pytest.approx(_play(robots["nominal"], R_KNEE), abs=0.01)


def test_standing_the_loose_knee_sags_into_its_gap(robots):
    sag = {}
    for ctx, robot in robots.items():
        robot.new_episode(teleport=True)
        sag[ctx] = robot.observe().joint_pos - WALK_READY  # settled in walk-ready: measured minus commanded
    extra = np.abs(sag["loose-knee"]) - np.abs(sag["nominal"])
    assert 0.5 * GAP < extra[L_KNEE] < GAP  # measured: 0.04
    assert np.argmax(np.abs(extra)) == L_KNEE
    # everything but the knee is the nominal model
    a, b = robots["nominal"].model, robots["loose-knee"].model
    np.testing.assert_array_equal(a.dof_damping, b.dof_damping)
    np.testing.assert_array_equal(a.actuator_gainprm, b.actuator_gainprm)
    assert np.count_nonzero(robots["loose-knee"].world.backlash) == 1
    assert not np.any(robots["nominal"].world.backlash)


def test_backlash_is_checked():
    with pytest.raises(ConfigError, match="backlash"):
        RobotVariant(backlash=(("l_kneee", 0.05),))
    with pytest.raises(ConfigError, match="backlash"):
        RobotVariant(backlash=(("l_knee", -0.01),))
