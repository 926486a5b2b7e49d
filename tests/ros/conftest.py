"""Fixtures for the ROS tests: a real ROS master on a free loopback port, the OP3 emulator, the driver.

The master is Debian's ``rosmaster`` started the way ``roscore`` starts it (``rosmaster --core -p PORT``) but
without roscore's second process, ``rosout``: that log aggregator is a roscpp node whose TCP server binds to all
interfaces whatever ROS_IP says, and these tests stay on the loopback interface. ``WILDWALK_TEST_ROSCORE=full``
runs the full ``roscore -p PORT`` instead. ROS_MASTER_URI, ROS_IP=127.0.0.1 and a private ROS_HOME are set for the
whole session before any node starts (rospy allows one node per process, bound to the first master it meets).
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from wildwalk.robot.transport import ros1_available

STARTUP_S = 180.0  # the emulator builds the court and its renderer first; the CI machine is shared and slow


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(proc: subprocess.Popen, timeout_s: float = 15.0) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)


@pytest.fixture(scope="session")
def roscore(tmp_path_factory):
    if not ros1_available() or shutil.which("rosmaster") is None:
        message = "ROS 1 not installed (Debian: ros-core python3-rospy ...; then scripts/link_ros_python.sh)"
        if os.environ.get("CI"):  # `make test` installs ROS: in CI its absence is a broken install step, not a skip
            pytest.fail(message)
        pytest.skip(message)  # a developer's machine without ROS can still run everything else
    import rosgraph

    port = _free_port()
    uri = f"http://127.0.0.1:{port}"
    home = tmp_path_factory.mktemp("ros_home")
    os.environ.update(ROS_MASTER_URI=uri, ROS_IP="127.0.0.1", ROS_HOME=str(home), ROS_LOG_DIR=str(home / "log"))
    os.environ.pop("ROS_HOSTNAME", None)
    full = os.environ.get("WILDWALK_TEST_ROSCORE") == "full"
    cmd = ["roscore", "-p", str(port)] if full else ["rosmaster", "--core", "-p", str(port)]
    log = open(home / "master.log", "w")
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=os.environ.copy(),
                            start_new_session=True)
    deadline = time.monotonic() + 60
    while not rosgraph.is_master_online(master_uri=uri):
        if proc.poll() is not None or time.monotonic() > deadline:
            _stop(proc)
            pytest.fail(f"ROS master did not start: {(home / 'master.log').read_text()[-2000:]}")
        time.sleep(0.1)
    yield uri
    _stop(proc)
    log.close()


class EmulatorProcess:
    """``wildwalk emulate-op3`` as a child process, its output collected by a thread (the pipe never fills)."""

    def __init__(self, args: list[str]):
        self.proc = subprocess.Popen([sys.executable, "-m", "wildwalk.cli", "emulate-op3", *args],
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                     env=os.environ.copy())
        self.lines: list[str] = []
        self._ready = threading.Event()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line.rstrip())
            if "emulate-op3: ready" in line:
                self._ready.set()

    def wait_ready(self, timeout_s: float) -> None:
        if not self._ready.wait(timeout_s):
            raise RuntimeError("emulator not ready:\n" + "\n".join(self.lines[-40:]))

    def stop(self) -> str:
        _stop(self.proc)
        return "\n".join(self.lines)


@pytest.fixture(scope="session")
def emulator(roscore):
    emu = EmulatorProcess(["--seed", "0", "--camera-size", "128"])
    try:
        emu.wait_ready(STARTUP_S)
    except RuntimeError as exc:
        emu.stop()
        pytest.fail(str(exc))
    yield emu
    output = emu.stop()
    print("\n[emulator output]\n" + output[-3000:])


class EmulatorControl:
    """The emulator-only test topics (reset, sensor pause) and its PRIVILEGED true pose, from the test process."""

    def __init__(self):
        from wildwalk.robot import op3_ros_api as api
        from wildwalk.robot.transport import RosTransport, message_class

        self.api = api
        self.t = RosTransport("wildwalk_test")
        self._string, self._float = message_class("std_msgs/String"), message_class("std_msgs/Float64")
        self.t.advertise(api.EMULATOR_RESET, self._string)
        self.t.advertise(api.EMULATOR_PAUSE_SENSORS, self._float)
        self.pose: tuple[np.ndarray, np.ndarray] | None = None
        self.t.subscribe(api.EMULATOR_TRUE_POSE, message_class("geometry_msgs/Pose"), self._on_pose)
        self._wait_connected(api.EMULATOR_RESET)
        self._wait_connected(api.EMULATOR_PAUSE_SENSORS)

    def _wait_connected(self, topic: str, timeout_s: float = 20.0) -> None:
        deadline = time.monotonic() + timeout_s
        while self.t.subscriber_count(topic) == 0:
            assert time.monotonic() < deadline, f"emulator never subscribed to {topic}"
            time.sleep(0.05)

    def _on_pose(self, msg) -> None:
        p, q = msg.position, msg.orientation
        self.pose = (np.array([p.x, p.y, p.z]), np.array([q.w, q.x, q.y, q.z]))

    def reset(self, how: str) -> None:
        self.t.publish(self.api.EMULATOR_RESET, self._string(data=how))

    def pause_sensors(self, seconds: float) -> None:
        self.t.publish(self.api.EMULATOR_PAUSE_SENSORS, self._float(data=float(seconds)))

    def close(self) -> None:
        self.t.close()


@pytest.fixture
def control(emulator):
    c = EmulatorControl()
    yield c
    c.close()


@pytest.fixture
def robot(emulator, control):
    """A driver connected to the emulator, the simulated robot freshly placed standing."""
    from wildwalk.robot.joint_limits import WALK_READY
    from wildwalk.robot.ros_op3 import RosOP3, RosOP3Config

    # 0.5 s before sensors count as stale: tolerant of a loaded 2-core machine (the robot default is 0.2 s).
    r = RosOP3(RosOP3Config(connect_timeout_s=60, stale_after_s=0.5))
    control.reset("stand")
    for _ in range(30):  # 1.5 s: the reset has happened and the orientation filter has settled
        r.act(WALK_READY)
    yield r
    r.close()
