"""``wildwalk op3-check``: drive a real OP3 (or ``wildwalk emulate-op3``) through the real-time actor for a while
with a harmless scripted policy, and print the loop's timing and the safety layer's counts.

For bringing a robot up before learning on it: it proves that sensors arrive, that commands reach the servos
through the ``none`` module, that the loop keeps 20 Hz on the robot's computer (jitter, deadline misses, sensor
age), and that the e-stop works (type ``e`` + Enter, or publish ``true`` on ``/wildwalk/estop``). The policy
either holds walk-ready (``stand``) or sways head and arms gently with the legs still (``sway``); if the robot is
lying down, the task's stand-up controller gets it up first, as at the start of every training episode.
"""

from __future__ import annotations

import argparse
import json
import os
import threading

import numpy as np

POLICIES = ("stand", "sway")


class ScriptedPolicy:
    """Walk-ready (all-zero actions), or a slow sway of head and arms; legs stay at walk-ready."""

    def __init__(self, kind: str):
        self.kind, self.t = kind, 0

    def update(self, version, params) -> None:
        pass

    def act(self, obs, rng, deterministic: bool = False) -> np.ndarray:
        self.t += 1
        a = np.zeros(20, np.float32)
        if self.kind == "sway":
            a[0:8] = 0.3 * np.sin(0.3 * self.t + np.arange(8))
        return a


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seconds", type=float, default=30.0, help="how long to run (default 30)")
    parser.add_argument("--policy", default="sway", choices=POLICIES)
    parser.add_argument("--robot-id", default="op3", help="name in the operations log")
    parser.add_argument("--stale-after", type=float, default=0.2, help="seconds before sensors count as stale")
    from wildwalk.robot.base import BATTERY_LIFE_S

    parser.add_argument("--battery-every-s", type=float, default=BATTERY_LIFE_S,
                        help=f"robot on-time between battery-change prompts (default {BATTERY_LIFE_S:g})")
    parser.add_argument("--log", default=None, help="append operations events (JSON lines) to this file")
    parser.add_argument("--no-camera", action="store_true", help="do not subscribe to the camera")
    parser.add_argument("--json", action="store_true", help="print the summary as one JSON object")


def run(args: argparse.Namespace) -> int:
    from wildwalk.realtime.actor import RealtimeActor, RealtimeActorConfig
    from wildwalk.realtime.operations import ConsoleOperator, OperationsConfig, OperationsLog, UnattendedOperator
    from wildwalk.robot.ros_op3 import RosOP3, RosOP3Config
    from wildwalk.task.env import OP3CourtEnv

    if not (os.environ.get("ROS_IP") or os.environ.get("ROS_HOSTNAME")):
        os.environ["ROS_IP"] = "127.0.0.1"  # loopback unless the environment says otherwise
    robot = RosOP3(RosOP3Config(robot_id=args.robot_id, camera=not args.no_camera, stale_after_s=args.stale_after))
    interactive = robot.estop.listen_keyboard()
    try:
        env = OP3CourtEnv(agent="blind", robot=robot)
        ops = OperationsLog(OperationsConfig(robot_id=args.robot_id, battery_every_s=args.battery_every_s,
                                             log_path=args.log))
        actor = RealtimeActor(env, robot, ScriptedPolicy(args.policy), operations=ops,
                              operator=ConsoleOperator() if interactive else UnattendedOperator(),
                              config=RealtimeActorConfig(), actor_id=args.robot_id)
        stop = threading.Event()
        timer = threading.Timer(args.seconds, stop.set)
        timer.start()
        try:
            summary = actor.run(lambda episode: None, stop=stop)
        finally:
            timer.cancel()
        summary["health"] = {k: v for k, v in robot.health().items() if k != "loop"}
    finally:
        robot.close()
    if args.json:
        print(json.dumps(summary))
    else:
        print(robot.stats.report())
        print(f"safety: {summary['safety']}")
        print(f"episodes: {summary['episodes']} ({summary['invalid_episodes']} invalid), steps: {summary['steps']}, "
              f"e-stop: {summary['estop']}")
    return 0
