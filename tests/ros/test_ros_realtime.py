"""The real-time actor on the driver against the emulator: stalled sensors hold, the e-stop stops, timing is
reported, a late policy holds. Assertions are about behaviour, with timing bounds loose enough for a loaded
2-core machine."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from wildwalk.realtime.actor import RealtimeActor, RealtimeActorConfig
from wildwalk.realtime.operations import OperationsConfig, OperationsLog, UnattendedOperator
from wildwalk.robot import op3_ros_api as api
from wildwalk.robot.transport import RosTransport, message_class
from wildwalk.task.env import OP3CourtEnv

pytestmark = pytest.mark.filterwarnings("ignore:notifyAll:DeprecationWarning")


class SwayPolicy:
    """Small sinusoidal actions (arms and head sway, legs still): every command differs from the last, so a held
    command is visible on the wire; the robot stays standing."""

    def __init__(self, delay_every: int = 0, delay_s: float = 0.0):
        self.t = 0
        self.delay_every, self.delay_s = delay_every, delay_s

    def update(self, version, params) -> None:
        pass

    def act(self, obs, rng, deterministic=False):
        self.t += 1
        if self.delay_every and self.t % self.delay_every == 0:
            time.sleep(self.delay_s)  # a policy that is sometimes later than the 50 ms period
        a = np.zeros(20, np.float32)
        a[0:8] = 0.3 * np.sin(0.4 * self.t + np.arange(8))
        return a


class GoalRecorder:
    """Every joint goal the driver puts on the wire, with its arrival time (monotonic)."""

    def __init__(self):
        self.t = RosTransport("wildwalk_test")
        self.msgs: list[tuple[float, np.ndarray]] = []
        self._lock = threading.Lock()
        self.t.subscribe(api.SET_JOINT_STATES, message_class("sensor_msgs/JointState"), self._on)

    def _on(self, msg) -> None:
        with self._lock:
            self.msgs.append((time.monotonic(), np.array(msg.position)))

    def between(self, t0: float, t1: float) -> list[np.ndarray]:
        with self._lock:
            return [q for t, q in self.msgs if t0 <= t <= t1]

    def close(self) -> None:
        self.t.close()


def _actor(robot, policy, steps: int, tmp_path=None, battery_every_s: float = 1800.0) -> RealtimeActor:
    env = OP3CourtEnv(agent="blind", robot=robot)
    ops = OperationsLog(OperationsConfig(robot_id="emulated-op3", battery_every_s=battery_every_s,
                                         log_path=None if tmp_path is None else str(tmp_path / "ops.jsonl")))
    return RealtimeActor(env, robot, policy, config=RealtimeActorConfig(max_episode_steps=steps, sensor_recover_s=5),
                         operations=ops, operator=UnattendedOperator(), actor_id="emulated-op3")


def _longest_identical_run(msgs: list[np.ndarray]) -> int:
    best = run = 1 if msgs else 0
    for a, b in zip(msgs, msgs[1:]):
        run = run + 1 if np.array_equal(a, b) else 1
        best = max(best, run)
    return best


def test_a_stalled_sensor_stream_stops_the_episode_and_holds(robot, control, tmp_path):
    recorder = GoalRecorder()
    actor = _actor(robot, SwayPolicy(), steps=400, tmp_path=tmp_path)
    episodes = []
    thread = threading.Thread(target=lambda: actor.run(episodes.append, max_episodes=1), daemon=True)
    thread.start()
    time.sleep(3.0)  # reset and stand-up check done, the policy sways
    control.pause_sensors(2.0)
    t_pause = time.monotonic()
    thread.join(timeout=30)
    assert not thread.is_alive()
    time.sleep(max(0.0, t_pause + 3.0 - time.monotonic()))  # the stall is over; the loop held all along
    recorder_msgs = recorder.between(t_pause, t_pause + 2.0)
    recorder.close()
    (episode,) = episodes
    assert episode.info["invalid"] and episode.info["fault"] == "clock stalled"  # never trained on
    assert len(episode.actions) < 400  # stopped early, not at its step limit
    counts = robot.stats.summary()["counts"]
    assert counts.get("stale_ticks", 0) >= 5 and counts.get("hold_stale_sensors", 0) >= 5
    # While the sensors were stale the same safe pose went out again and again.
    assert _longest_identical_run(recorder_msgs) >= 10
    assert robot.stale_reason is None  # the stream came back
    assert (tmp_path / "ops.jsonl").read_text().count('"event": "uptime"') == 1


def test_the_estop_topic_stops_the_policy(robot):
    recorder = GoalRecorder()
    actor = _actor(robot, SwayPolicy(), steps=2000)
    summary = {}
    thread = threading.Thread(target=lambda: summary.update(actor.run(lambda e: None)), daemon=True)
    thread.start()
    time.sleep(3.0)
    stopper = RosTransport("wildwalk_test")
    stopper.advertise(robot.config.estop_topic, message_class("std_msgs/Bool"))
    deadline = time.monotonic() + 10
    while stopper.subscriber_count(robot.config.estop_topic) == 0 and time.monotonic() < deadline:
        time.sleep(0.02)
    stopper.publish(robot.config.estop_topic, message_class("std_msgs/Bool")(data=True))
    t_stop = time.monotonic()
    thread.join(timeout=10)
    assert not thread.is_alive(), "the actor kept running after the e-stop"
    assert time.monotonic() - t_stop < 5
    time.sleep(1.0)
    held = recorder.between(t_stop + 0.3, t_stop + 1.3)
    recorder.close()
    stopper.close()
    assert "topic" in str(summary["estop"])
    assert len(held) >= 8 and all(np.array_equal(held[0], q) for q in held)  # one pose, held
    assert robot.safety.counts["estop"] >= 8  # every tick since the stop held
    page_before = robot.last_page
    assert robot.stand_up(122).is_finite()
    assert robot.last_page is page_before  # no get-up while stopped
    robot.estop.clear()


def test_loop_timing_is_reported_and_a_late_policy_holds(robot):
    # Every 4th step the policy takes 120 ms, more than two control periods: those ticks must hold.
    # A battery lasts 1 s here, so the operator is asked for a change between the two episodes.
    actor = _actor(robot, SwayPolicy(delay_every=4, delay_s=0.12), steps=30, battery_every_s=1.0)
    start = time.monotonic()
    summary = actor.run(lambda e: None, max_episodes=2)
    elapsed = time.monotonic() - start
    loop = summary["loop"]
    print("\n" + robot.stats.report())
    for series in ("jitter_ms", "sensor_age_ms", "command_lead_ms", "inference_ms", "tick_work_ms"):
        assert series in loop and loop[series]["n"] > 0, series
    assert loop["inference_ms"]["max"] >= 110  # the slow steps were timed
    counts = loop["counts"]
    assert counts["deadline_misses"] >= 10  # 60 steps / 4
    assert counts.get("hold_no_command", 0) >= 10  # ... and each missed tick re-sent the last safe command
    assert 0.5 * elapsed / 0.05 < counts["ticks"] < 1.5 * elapsed / 0.05 + 40  # about 20 Hz
    assert loop["jitter_ms"]["p50"] < 25
    assert summary["episodes"] == 2 and summary["steps"] == 60
    assert actor.operator.asked == ["change the battery of emulated-op3"]
    ops = summary["operations"]
    assert ops["battery_changes"] == 1 and ops["uptime_s"] > 2.5


def test_op3_check_command_reports_the_loop(emulator, tmp_path):
    import json
    import os
    import subprocess
    import sys

    log = tmp_path / "ops.jsonl"
    out = subprocess.run([sys.executable, "-m", "wildwalk.cli", "op3-check", "--seconds", "4", "--json",
                          "--stale-after", "0.5", "--log", str(log), "--robot-id", "emu"],
                         capture_output=True, text=True, timeout=120, env=os.environ.copy())
    assert out.returncode == 0, out.stderr[-2000:]
    summary = json.loads(out.stdout.strip().splitlines()[-1])
    assert summary["steps"] > 20 and summary["loop"]["counts"]["ticks"] > 40
    assert summary["loop"]["jitter_ms"]["n"] > 40 and summary["estop"] is None
    assert '"robot": "emu"' in log.read_text()
