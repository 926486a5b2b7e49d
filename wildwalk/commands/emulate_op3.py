"""``wildwalk emulate-op3``: a simulated OP3 in real time behind op3_manager's and usb_cam_node's ROS interface.

Start a ROS master first (``roscore``, or ``rosmaster --core -p PORT``), export ``ROS_MASTER_URI``, then run this;
the driver (:class:`wildwalk.robot.ros_op3.RosOP3`) and anything built on it then talk to it exactly as to the
robot. Everything stays on the loopback interface unless ``--ros-ip`` names another address. Prints one line
``wildwalk emulate-op3: ready`` when its topics are up, and its loop timing as JSON when it stops (Ctrl-C,
SIGTERM, or ``--duration``). See :mod:`wildwalk.emulator.op3_manager` for what differs from the real robot.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading

from wildwalk.emulator.op3_manager import STARTS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from wildwalk.sim.locations import LOCATIONS

    parser.add_argument("--location", default="lab", help=f"simulated court: {' | '.join(LOCATIONS)}")
    parser.add_argument("--context", default="nominal", help="the simulated robot's context (e.g. robot3: worn servos)")
    parser.add_argument("--seed", type=int, default=0, help="seed for textures, start pose and sensor noise")
    parser.add_argument("--start", default="stand", choices=STARTS, help="standing, or lying on front / back")
    parser.add_argument("--no-camera", action="store_true", help="do not render or publish camera frames")
    parser.add_argument("--camera-size", type=int, default=128, help="published square frame size (pixels)")
    parser.add_argument("--camera-every", type=int, default=1, help="publish a camera frame every N 50 ms cycles")
    parser.add_argument("--no-noise", action="store_true", help="noise-free simulated sensors")
    parser.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    parser.add_argument("--master-uri", default=None, help="ROS master (default: $ROS_MASTER_URI)")
    parser.add_argument("--ros-ip", default=None, help="address to bind and advertise (default: $ROS_IP or 127.0.0.1)")


def run(args: argparse.Namespace) -> int:
    from wildwalk.emulator.op3_manager import EmulatorConfig, OP3Emulator

    if args.master_uri:
        os.environ["ROS_MASTER_URI"] = args.master_uri
    os.environ.setdefault("ROS_MASTER_URI", "http://127.0.0.1:11311")
    if args.ros_ip or not (os.environ.get("ROS_IP") or os.environ.get("ROS_HOSTNAME")):
        os.environ["ROS_IP"] = args.ros_ip or "127.0.0.1"  # loopback only unless asked
    config = EmulatorConfig(location=args.location, context=args.context, seed=args.seed, camera=not args.no_camera,
                            camera_size=args.camera_size, camera_every=args.camera_every,
                            sensor_noise=not args.no_noise, start=args.start)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    emulator = OP3Emulator(config)

    def ready() -> None:
        print("wildwalk emulate-op3: ready", flush=True)

    try:
        emulator.run(stop, duration_s=args.duration, on_ready=ready)
    finally:
        summary = {"emulator_loop": emulator.stats.summary(), "events": emulator.events[-50:]}
        emulator.close()
        print(json.dumps(summary), flush=True)
    return 0
