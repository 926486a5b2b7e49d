"""A neighbour on the learner's machine cannot read or redirect the secrets it writes, and a robot whose IMU
fails holds its pose rather than letting commands through unchecked."""

from __future__ import annotations

import math
import os
import stat

import numpy as np
import pytest

from wildwalk.distributed import auth
from wildwalk.replay.durable import atomic_write
from wildwalk.robot.joint_limits import WALK_READY
from wildwalk.robot.safety import SafetyLayer


def _mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def test_finding7_secrets_are_0600_whatever_waited_at_the_old_temp_names(tmp_path):
    tokens, robot_token = tmp_path / "tokens.txt", tmp_path / "lab.token"
    # what an attacker could prepare under the old fixed temp names: a world-writable file and a symlink
    planted = tmp_path / ".tmp-tokens.txt"
    planted.write_text("")
    os.chmod(planted, 0o666)
    elsewhere = tmp_path / "attacker-reads-this"
    os.symlink(elsewhere, tmp_path / ".tmp-lab.token")
    token = auth.add_robot(tokens, "lab", robot_token)
    assert _mode(tokens) == 0o600 and _mode(robot_token) == 0o600
    assert not elsewhere.exists() and planted.read_text() == ""  # neither redirected nor reused
    assert auth.read_token_file(robot_token) == token
    # a tokens file someone made world-readable is 0600 again after the next change
    os.chmod(tokens, 0o644)
    auth.add_robot(tokens, "home")
    assert _mode(tokens) == 0o600
    auth.revoke_robot(tokens, "home")
    assert _mode(tokens) == 0o600
    # TLS private keys too
    auth.init_tls(tmp_path / "tls")
    assert _mode(tmp_path / "tls" / auth.SERVER_KEY) == 0o600 and _mode(tmp_path / "tls" / auth.CA_KEY) == 0o600


def test_finding7_atomic_write_sets_the_mode_and_leaves_no_temp_files(tmp_path):
    target = tmp_path / "ep.npz"
    target.write_bytes(b"old")
    os.chmod(target, 0o666)
    atomic_write(target, b"new")
    assert target.read_bytes() == b"new" and _mode(target) == 0o644
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ep.npz"]


@pytest.mark.parametrize("orientation", [
    np.array([np.nan, 0.0, 0.0, 0.0]),  # NaN IMU
    np.zeros(4),  # zeroed quaternion
    np.array([np.inf, 0.0, 0.0, 1.0]),
    np.array([3.0, 0.0, 0.0, 0.0]),  # not a unit quaternion: garbled
    None,  # no estimate at all
])
def test_finding8_a_faulty_imu_holds_the_pose(orientation):
    layer = SafetyLayer(initial_pose=WALK_READY)
    move = WALK_READY + 0.01
    sent = layer.filter(move, orientation)
    assert sent.held == "bad_orientation"
    np.testing.assert_array_equal(sent.targets, WALK_READY)
    assert layer.counts["bad_orientation"] == 1 and layer.counts["sent"] == 0
    # once the IMU is healthy again, commands pass
    assert layer.filter(move, np.array([1.0, 0.0, 0.0, 0.0])).held is None


def test_finding8_a_fall_is_still_a_fall_on_a_slightly_unnormalised_quaternion():
    layer = SafetyLayer(initial_pose=WALK_READY)
    a = math.radians(80)
    tilted = 1.02 * np.array([math.cos(a / 2), 0.0, math.sin(a / 2), 0.0])
    assert layer.filter(WALK_READY, tilted).held == "inclination"
