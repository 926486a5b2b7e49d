"""The OP3 model loads offline from the asset package, in the documented actuator order, prepared for speed."""

import mujoco
import numpy as np

from wildwalk.robot.base import JOINT_NAMES
from wildwalk.sim.model import BODY_BIT, FLOOR_BIT, FOOT_BIT, WALL_BIT, load_op3_spec, op3_xml_path


def test_loads_offline_from_installed_package():
    path = op3_xml_path()
    assert "site-packages" in str(path) or "dist-packages" in str(path)
    model = load_op3_spec().compile()
    assert model.nu == 20 and model.nq == 7 + 20
    assert 3.0 < model.body_subtreemass[1] < 3.3  # about 3.15 kg


def test_actuator_and_joint_order_match_the_robotis_joint_order():
    model = load_op3_spec().compile()
    assert tuple(model.actuator(i).name.removesuffix("_act") for i in range(model.nu)) == JOINT_NAMES
    assert tuple(model.joint(model.actuator_trnid[i, 0]).name for i in range(model.nu)) == JOINT_NAMES
    np.testing.assert_allclose(model.actuator_gainprm[:, 0], 21.1)
    np.testing.assert_allclose(model.actuator_forcerange, np.tile([-5.0, 5.0], (20, 1)))


def test_visual_meshes_gone_collision_meshes_drawn_and_contacts_masked():
    model = load_op3_spec().compile()
    assert model.nmeshface < 20_000  # the full-resolution visual meshes have ~900k faces
    robot = np.flatnonzero(model.geom_bodyid > 0)
    assert np.all(model.geom_group[robot] == 1)  # drawn
    feet = robot[model.geom_type[robot] == mujoco.mjtGeom.mjGEOM_BOX]
    assert len(feet) == 4
    assert np.all(model.geom_contype[feet] == FOOT_BIT)
    assert np.all(model.geom_conaffinity[feet] & FLOOR_BIT) and np.all(model.geom_conaffinity[feet] & WALL_BIT)
    others = np.setdiff1d(robot, feet)
    assert np.all(model.geom_contype[others] == BODY_BIT)
    assert not np.any(model.geom_conaffinity[others] & (BODY_BIT | FOOT_BIT))  # no self-collision of links
    assert model.site("imu").bodyid == model.body("body_link").id
    assert {model.sensor(i).name for i in range(model.nsensor)} == {"accel", "gyro"}
