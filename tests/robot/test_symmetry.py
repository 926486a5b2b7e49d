"""The OP3's mirror symmetry (wildwalk.robot.symmetry) against the real MuJoCo model.

Why these checks: a learner that augments with mirrored transitions (dmpo.mirror_probability) trusts that the
reflection of a recorded transition is one the robot could make. A wrong partner or sign would feed it physically
impossible data with the reward of a good step — a silent poison. So the table is checked against the model's
joint axes, limits and walk-ready pose, and by physics: a mirrored start with mirrored targets must evolve as the
mirror image, joints and IMU alike.
"""

from __future__ import annotations

import mujoco
import numpy as np

from wildwalk.robot.base import JOINT_NAMES
from wildwalk.robot.joint_limits import JOINT_LOWER, JOINT_UPPER, WALK_READY
from wildwalk.robot.symmetry import (AXIAL_MIRROR_SIGN, JOINT_MIRROR_INDEX, JOINT_MIRROR_SIGN, POLAR_MIRROR_SIGN,
                                     mirror_joints)
from wildwalk.sim.model import load_op3_spec

M = np.diag([1.0, -1.0, 1.0])  # the sagittal-plane reflection, torso frame = world frame at the model's zero pose


def compiled():
    spec = load_op3_spec()
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[5, 5, 0.1])
    model = spec.compile()
    return model, mujoco.MjData(model)


def test_partners_and_signs_follow_from_the_model_axes():
    model, data = compiled()
    mujoco.mj_forward(model, data)
    for i, name in enumerate(JOINT_NAMES):
        j = JOINT_MIRROR_INDEX[i]
        a, b = data.xaxis[model.joint(name).id], data.xaxis[model.joint(JOINT_NAMES[j]).id]
        # rotation θ about a reflects to −θ about M a; the partner turns about b, so its angle is −(M a · b) θ
        assert np.isclose(-(M @ a) @ b, JOINT_MIRROR_SIGN[i], atol=1e-6), name
        # the partner's axis line is the reflected axis line (where along it the anchor sits does not matter)
        d = data.xanchor[model.joint(JOINT_NAMES[j]).id] - M @ data.xanchor[model.joint(name).id]
        assert np.linalg.norm(d - (d @ b) * b) < 1e-3, name
    assert sorted(JOINT_MIRROR_INDEX) == list(range(len(JOINT_NAMES)))
    assert np.array_equal(JOINT_MIRROR_INDEX[JOINT_MIRROR_INDEX], np.arange(len(JOINT_NAMES)))  # an involution


def test_limits_are_mirror_symmetric_and_walk_ready_nearly():
    ends = mirror_joints(np.stack([JOINT_LOWER, JOINT_UPPER]))  # a sign −1 swaps the range ends
    lo, hi = ends.min(axis=0), ends.max(axis=0)
    assert np.allclose(lo, JOINT_LOWER) and np.allclose(hi, JOINT_UPPER)
    # walk-ready is symmetric within 0.1 rad (the head pans 0.04 rad, a shoulder rolls 0.01 more than the other):
    # why the learner mirrors actions through joint targets rather than by flipping action signs
    assert np.max(np.abs(mirror_joints(WALK_READY) - WALK_READY)) < 0.1


def test_a_mirrored_start_with_mirrored_targets_evolves_as_the_mirror_image():
    rng = np.random.default_rng(0)
    model, a = compiled()
    b = mujoco.MjData(model)
    qadr = np.array([model.jnt_qposadr[model.joint(n).id] for n in JOINT_NAMES])
    vadr = np.array([model.jnt_dofadr[model.joint(n).id] for n in JOINT_NAMES])
    act = np.array([model.actuator(f"{n}_act").id for n in JOINT_NAMES])
    q0 = np.clip(WALK_READY + rng.uniform(-0.2, 0.2, len(JOINT_NAMES)), JOINT_LOWER, JOINT_UPPER)
    a.qpos[:3], a.qpos[3:7] = [0.05, 0.02, 0.30], [0.995, 0.03, 0.05, 0.07] / np.linalg.norm([0.995, 0.03, 0.05, 0.07])
    a.qpos[qadr] = q0
    a.qvel[:3], a.qvel[3:6] = [0.1, 0.05, 0.0], [0.2, -0.3, 0.1]
    # the reflection of the state: position y, quaternion (w, −x, y, −z), linear velocity y, angular (−x, y, −z)
    b.qpos[:3], b.qpos[3:7] = M @ a.qpos[:3], a.qpos[3:7] * [1, -1, 1, -1]
    b.qpos[qadr] = mirror_joints(q0)
    b.qvel[:3], b.qvel[3:6] = M @ a.qvel[:3], AXIAL_MIRROR_SIGN * a.qvel[3:6]
    b.qvel[vadr] = mirror_joints(a.qvel[vadr])
    accel, gyro = model.sensor("accel"), model.sensor("gyro")
    for step in range(400):  # 0.8 s of physics: the robot drops onto the floor and moves its joints
        if step % 25 == 0:
            target = np.clip(WALK_READY + rng.uniform(-0.4, 0.4, len(JOINT_NAMES)), JOINT_LOWER, JOINT_UPPER)
        a.ctrl[act], b.ctrl[act] = target, mirror_joints(target)
        mujoco.mj_step(model, a)
        mujoco.mj_step(model, b)
    assert a.qpos[2] < 0.3  # it did fall onto the floor (contacts were part of the test)
    # contacts amplify float differences (and the meshes are not exactly symmetric): millimetres and milliradians,
    # where a wrong partner or sign is off by tenths
    assert np.allclose(b.qpos[qadr], mirror_joints(a.qpos[qadr]), atol=1e-2)
    assert np.allclose(b.sensordata[gyro.adr[0]:gyro.adr[0] + 3],
                       AXIAL_MIRROR_SIGN * a.sensordata[gyro.adr[0]:gyro.adr[0] + 3], atol=5e-2)
    assert np.allclose(b.sensordata[accel.adr[0]:accel.adr[0] + 3],
                       POLAR_MIRROR_SIGN * a.sensordata[accel.adr[0]:accel.adr[0] + 3], atol=0.3)
    assert np.allclose(b.qpos[:3], M @ a.qpos[:3], atol=5e-3)
    assert np.allclose(b.qpos[3:7], a.qpos[3:7] * [1, -1, 1, -1], atol=2e-2)  # the pose agent's quaternion rule


def test_robotis_own_symmetric_motions_are_their_own_mirror_images():
    """The get-up pages were decoded from the real robot's motion file (ROBOTIS' joint convention, not the model's):
    those symmetric motions map onto themselves under the table, so it holds for the real OP3's joint angles too
    (hip pitch is ±1.93 rad in page 122: a wrong sign would be off by nearly 4 rad)."""
    from wildwalk.robot.motions import PAGES

    for page in (9, 122, 123):
        for keyframe in PAGES[page].keyframes:
            q = np.array(keyframe.pose)
            assert np.max(np.abs(mirror_joints(q) - q)) < 0.1, (page, keyframe)
