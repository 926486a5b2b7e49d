"""Joint ranges: shapes, walk-ready inside, left/right mirrored through the model's real joint axes."""

import mujoco
import numpy as np
import pytest

from wildwalk.robot.base import JOINT_NAMES
from wildwalk.robot.joint_limits import JOINT_LOWER, JOINT_UPPER, WALK_READY, clip
from wildwalk.sim.model import load_op3_spec

PAIRS = [(JOINT_NAMES.index(n), JOINT_NAMES.index("r" + n[1:])) for n in JOINT_NAMES if n.startswith("l_")]


@pytest.fixture(scope="module")
def kinematics():
    model = load_op3_spec().compile()
    data = mujoco.MjData(model)

    def body_positions(q):
        data.qpos[:7] = [0, 0, 0, 1, 0, 0, 0]
        data.qpos[7:] = q
        mujoco.mj_kinematics(model, data)
        return {model.body(i).name: data.xpos[i].copy() for i in range(1, model.nbody)}

    return model, body_positions


def test_shapes_and_walk_ready_inside():
    assert JOINT_LOWER.shape == JOINT_UPPER.shape == WALK_READY.shape == (20,)
    assert np.all(JOINT_LOWER < JOINT_UPPER)
    assert np.all((JOINT_LOWER <= WALK_READY) & (WALK_READY <= JOINT_UPPER))


def test_right_ranges_are_left_negated():
    for left, right in PAIRS:
        assert JOINT_LOWER[right] == pytest.approx(-JOINT_UPPER[left]), JOINT_NAMES[right]
        assert JOINT_UPPER[right] == pytest.approx(-JOINT_LOWER[left]), JOINT_NAMES[right]


def test_walk_ready_is_mirror_symmetric():
    """Kills sign and value mutations of one side of the walk-ready pose (a lopsided start pose for every episode).
    ROBOTIS page 9 itself is symmetric to 0.01 rad: its shoulder rolls are 0.79 and -0.80."""
    for left, right in PAIRS:
        assert WALK_READY[right] == pytest.approx(-WALK_READY[left], abs=0.011), JOINT_NAMES[right]


def test_the_shared_limits_cannot_be_changed_by_a_caller():
    """Kills dropping the read-only flags: one module writing into these would change every other's limits."""
    for array in (JOINT_LOWER, JOINT_UPPER, WALK_READY):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 0.0


def test_negated_right_angles_mirror_the_body_in_the_model(kinematics):
    """The rule 'right = -left' holds only if the model's right axes mirror the left ones: check by kinematics."""
    _, body_positions = kinematics
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(JOINT_LOWER, JOINT_UPPER)
        for left, right in PAIRS:
            q[right] = -q[left]
        q[0] = 0.0  # head pan turns the head off the mirror plane
        pos = body_positions(q)
        for name, p in pos.items():
            if name.startswith("l_"):
                mirrored = pos["r_" + name[2:]] * [1, -1, 1]
                np.testing.assert_allclose(p, mirrored, atol=2e-3, err_msg=name)


def test_signs_mean_what_the_table_says(kinematics):
    _, body_positions = kinematics
    base = body_positions(np.zeros(20))
    q = np.zeros(20)
    q[JOINT_NAMES.index("l_hip_pitch")] = JOINT_LOWER[JOINT_NAMES.index("l_hip_pitch")]  # full flexion
    assert body_positions(q)["l_ank_roll_link"][0] > base["l_ank_roll_link"][0] + 0.1  # left foot forward
    q = np.zeros(20)
    q[JOINT_NAMES.index("l_hip_roll")] = JOINT_LOWER[JOINT_NAMES.index("l_hip_roll")]  # full abduction
    assert body_positions(q)["l_ank_roll_link"][1] > base["l_ank_roll_link"][1] + 0.05  # left foot outwards
    q = np.zeros(20)
    q[JOINT_NAMES.index("l_sho_roll")] = JOINT_UPPER[JOINT_NAMES.index("l_sho_roll")]  # arm down
    assert body_positions(q)["l_el_link"][2] < base["l_el_link"][2] - 0.04


def test_clip():
    q = clip(np.full(20, 10.0))
    np.testing.assert_array_equal(q, JOINT_UPPER)
    np.testing.assert_array_equal(clip(WALK_READY), WALK_READY)
    with pytest.raises(ValueError):
        clip(np.zeros(19))
