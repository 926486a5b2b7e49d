"""Parts of the real-time stack that need no ROS: the ticker, loop statistics, camera conversion, operations log,
the keyboard e-stop, and the driver's configuration checks."""

from __future__ import annotations

import json
import os
import time

import numpy as np
import pytest

from wildwalk.errors import ConfigError
from wildwalk.realtime.estop import EStop
from wildwalk.realtime.operations import OperationsConfig, OperationsLog
from wildwalk.realtime.stats import LoopStats
from wildwalk.realtime.ticker import Ticker
from wildwalk.robot import camera_image


class FakeClock:
    """A settable clock, so the ticker's arithmetic can be checked exactly (real sleeping is tested on ROS)."""

    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now

    def sleep(self, s):
        self.now += s


def test_ticker_keeps_absolute_deadlines_and_skips_missed_slots():
    clock = FakeClock()
    ticker = Ticker(0.05, clock=clock, sleep=clock.sleep)
    first = ticker.wait()
    assert first.index == 0 and first.jitter == 0
    clock.now += 0.07  # the work took longer than a period: the next tick is late, not re-timed
    late = ticker.wait()
    assert late.index == 1 and late.jitter == pytest.approx(0.02) and late.skipped == 0
    following = ticker.wait()  # back on the original schedule
    assert following.due == pytest.approx(100.10)
    clock.now += 0.23  # stalled (now 100.33): slots 3-5 (due 100.15-100.25) are skipped, not replayed in a burst
    after_stall = ticker.wait()
    assert after_stall.skipped == 3 and after_stall.index == 6 and after_stall.jitter == pytest.approx(0.03)


def test_ticker_runs_at_its_rate_on_the_real_clock():
    ticker = Ticker(0.01)
    start = time.monotonic()
    ticks = [ticker.wait() for _ in range(30)]
    elapsed = time.monotonic() - start
    assert 0.25 < elapsed < 1.5
    assert all(b.index == a.index + 1 + b.skipped for a, b in zip(ticks, ticks[1:]))  # skips are counted


def test_loop_stats_summary_and_report():
    stats = LoopStats(0.05)
    for v in (0.001, 0.002, 0.003, 0.010):
        stats.record("jitter", v)
    stats.count("ticks", 4)
    stats.count("deadline_misses")
    s = stats.summary()
    assert s["jitter_ms"]["max"] == pytest.approx(10.0) and s["jitter_ms"]["n"] == 4
    assert s["deadline_miss_rate"] == pytest.approx(0.25)
    assert "jitter" in stats.report()


def test_camera_frames_become_the_agents_64x64_rgb():
    h, w = 720, 1280
    bgr = np.zeros((h, w, 3), np.uint8)
    bgr[:, :, 0] = 200  # blue in BGR order
    bgr[:, 280:1000, 2] = 100  # a red band exactly where the centre 720×720 square is
    img = camera_image.to_agent_image(bgr.tobytes(), w, h, "bgr8", w * 3, size=64)
    assert img.shape == (64, 64, 3) and img.dtype == np.uint8
    assert np.all(img[:, :, 0] == 100) and np.all(img[:, :, 2] == 200)  # channels swapped to RGB, band fills it
    mono = camera_image.to_agent_image(bytes(range(256)) * 64, 128, 128, "mono8", size=64)
    assert mono.shape == (64, 64, 3) and np.all(mono[..., 0] == mono[..., 1])
    padded = camera_image.decode(bytes(10 * 3 * 4 + 4 * 8), 10, 4, "rgb8", step=38)  # rows with padding
    assert padded.shape == (4, 10, 3)
    with pytest.raises(ValueError, match="encoding"):
        camera_image.decode(b"", 1, 1, "yuv422")


def test_operations_log_battery_prompts_and_file(tmp_path):
    path = tmp_path / "ops" / "operations.jsonl"
    ops = OperationsLog(OperationsConfig(robot_id="op3-a", battery_every_s=60.0, log_path=str(path)))
    ops.uptime(40.0)
    assert not ops.battery_due()
    ops.downtime("repair", 300.0)  # waiting for a repair does not drain the battery
    assert not ops.battery_due()
    ops.uptime(25.0)
    assert ops.battery_due()
    ops.battery_changed(120.0)
    assert not ops.battery_due()
    ops.intervention("helped it up")
    rows = [json.loads(line) for line in path.read_text().splitlines()]
    assert [r["event"] for r in rows] == ["uptime", "downtime", "uptime", "battery_change", "intervention"]
    assert all(r["robot"] == "op3-a" for r in rows)
    s = ops.summary()
    assert s["uptime_s"] == 65.0 and s["downtime_s"] == {"repair": 300.0, "battery_change": 120.0}
    assert s["interventions"] == 1 and s["battery_changes"] == 1
    with pytest.raises(ConfigError, match="battery_every_s"):
        OperationsConfig(battery_every_s=0)


def test_estop_key_on_a_terminal():
    """A real pseudo-terminal: the key listener only runs where a person could type."""
    master, slave = os.openpty()
    stop = EStop()
    with os.fdopen(slave, "rb", buffering=0) as tty:
        assert stop.listen_keyboard(stream=tty)
        os.write(master, b"e\n")
        deadline = time.monotonic() + 5
        while not stop.is_set() and time.monotonic() < deadline:
            time.sleep(0.01)
        stop.close()
    os.close(master)
    assert stop.is_set() and stop.reason == "keyboard"
    stop.clear()
    assert not stop.is_set()


def test_estop_ignores_a_non_terminal_and_latches():
    stop = EStop()
    with open(os.devnull, "rb") as not_a_tty:
        assert not stop.listen_keyboard(stream=not_a_tty)
    stop.trigger("first")
    stop.trigger("second")
    assert stop.reason == "first"  # the first cause is kept


def test_driver_config_is_validated():
    from wildwalk.robot.ros_op3 import RosOP3Config

    with pytest.raises(ConfigError, match="stale_after_s"):
        RosOP3Config(stale_after_s=0.01)
    with pytest.raises(ConfigError, match="image_size"):
        RosOP3Config(image_size=65)


def test_a_command_goes_out_when_submitted_and_the_next_frame_is_read_after_it():
    """The simulator's contract on the real-time loop: the frame ``act(q)`` returns was read after ``q`` went out
    (SimOP3.act applies q, then steps). A loop that queued q for its next tick would send it just after that
    tick's read, and every frame would answer the previous command (one period more delay than in simulation).
    A late policy still holds at the ticks it missed, once per tick, and nothing extra is sent otherwise."""
    from wildwalk.realtime.loop import ControlLoop, SensorReading
    from wildwalk.robot.joint_limits import WALK_READY
    from wildwalk.robot.safety import SafetyLayer

    sent: list[tuple[float, np.ndarray]] = []

    def read() -> SensorReading:
        t = time.monotonic()
        return SensorReading(joint_pos=WALK_READY.copy(), joint_time=t, accel=np.array([0.0, 0.0, 9.81]),
                             gyro=np.zeros(3), orientation=np.array([1.0, 0.0, 0.0, 0.0]), imu_time=t)

    loop = ControlLoop(0.05, read, lambda q: sent.append((time.monotonic(), q.copy())), SafetyLayer(), EStop(),
                       stale_after_s=0.5)
    try:
        loop.latest(2.0)
        for k in range(8):
            q = WALK_READY.copy()
            q[0] += 0.01 * (k + 1)
            before = len(sent)
            after = loop.submit(q)
            out = [t for t, targets in sent[before:] if np.allclose(targets, q)]  # (a tick's hold may come first)
            assert out, "q was not sent when submitted"  # out at once, not at the next tick
            frame = loop.next_frame(after, 2.0)
            assert frame.time > out[0]  # the answering frame was read after q went out
        counts = loop.stats.summary()["counts"]
        assert counts.get("hold_no_command", 0) <= 1  # a prompt consumer: no tick had to hold (bar a hiccup)
        time.sleep(0.26)  # nobody acts for five periods: each tick holds, re-sending the last safe command
        held = loop.stats.summary()["counts"]["hold_no_command"] - counts.get("hold_no_command", 0)
        assert 3 <= held <= 7 and np.allclose(sent[-1][1], q)
    finally:
        loop.stop()
