"""``wildwalk actor``: one robot, anywhere, feeding a ``wildwalk serve`` learner over TLS.

    wildwalk actor --server learner.example:50051 --token-file lab-op3.token --ca-cert ca.pem --robot ros

The robot gets the run's config from the learner, acts on the newest weights it can get (the last ones while the
learner is away), spools every finished episode to its own disk (``--spool``) and uploads the spool oldest first.
Ctrl-C ends the episode in progress (it is kept), then tries for ``--drain-s`` seconds to upload what is spooled;
what is left is sent the next time the robot starts.
"""

from __future__ import annotations

import argparse
import logging
import signal
import threading
from pathlib import Path

from wildwalk.errors import WildwalkError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--server", required=True, metavar="HOST:PORT", help="the learner's gateway")
    parser.add_argument("--token-file", type=Path, required=True, metavar="FILE",
                        help="this robot's token (from `wildwalk serve --add-robot NAME`)")
    parser.add_argument("--ca-cert", type=Path, required=True, metavar="FILE",
                        help="the learner's ca.pem: the only certificate authority this robot trusts")
    parser.add_argument("--tls-server-name", default=None, metavar="NAME",
                        help="the name in the learner's certificate, if it differs from the --server host")
    parser.add_argument("--robot", choices=("sim", "ros"), default="sim",
                        help="sim: the simulated OP3 (or the run's gym env); ros: the real OP3 over ROS 1")
    parser.add_argument("--location", default=None, help="where the robot is (the court's location in sim)")
    parser.add_argument("--spool", type=Path, default=None, metavar="DIR",
                        help="episodes waiting for upload, weights and config cache (default spool-<token name>)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=None, help="stop after this many episodes")
    parser.add_argument("--drain-s", type=float, default=30.0, help="seconds to keep uploading after a stop")
    parser.add_argument("--heartbeat-s", type=float, default=5.0)
    parser.add_argument("--max-backoff-s", type=float, default=30.0,
                        help="longest wait between reconnection attempts while the learner is away")


def run(args: argparse.Namespace) -> int:
    stop = threading.Event()
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        return _run(args, stop)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def _run(args: argparse.Namespace, stop: threading.Event) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    from wildwalk.distributed.auth import read_token_file
    from wildwalk.distributed.client import GatewayClient
    from wildwalk.distributed.robot_link import run_robot

    host, sep, port = args.server.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise WildwalkError(f"--server must be HOST:PORT (e.g. 127.0.0.1:50051), got {args.server!r}")
    if not args.ca_cert.exists():
        raise WildwalkError(f"--ca-cert {args.ca_cert} does not exist (the learner's RUN/tls/ca.pem)")
    name = args.token_file.stem
    client = GatewayClient(args.server, read_token_file(args.token_file), args.ca_cert.read_bytes(),
                           server_name=args.tls_server_name,
                           max_reconnect_s=args.max_backoff_s)
    try:
        link = run_robot(client, args.spool or Path(f"spool-{name}"), robot=args.robot, location=args.location,
                         seed=args.seed, name=name, max_episodes=args.episodes, stop=stop, drain_s=args.drain_s,
                         heartbeat_s=args.heartbeat_s, max_backoff_s=args.max_backoff_s)
    finally:
        client.close()
    left = len(link.spool)
    print(f"robot {name}: {link.finished} episodes finished, {len(link.uploader.uploaded)} uploaded, "
          f"{left} still spooled, {len(link.uploader.rejected)} refused by the learner", flush=True)
    return 0
