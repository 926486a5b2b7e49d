"""``wildwalk serve``: the learner, its replay and the robot gateway on one host — robots anywhere connect to it
with ``wildwalk actor``.

    wildwalk serve --run-dir runs/op3 --add-robot lab-op3     # once per robot: prints the robot's token file
    wildwalk serve --run-dir runs/op3                        # serve (TLS material made in RUN/tls on first use)
    wildwalk serve --run-dir runs/op3 --revoke-robot lab-op3  # takes effect at once, no restart
    wildwalk serve --run-dir runs/op3 --resume               # after a crash or a stop

It listens on 127.0.0.1 unless ``--listen HOST:PORT`` says otherwise (``--listen 0.0.0.0:50051`` for robots on
other hosts: then name the learner's host with ``--tls-host`` when the TLS material is made).
"""

from __future__ import annotations

import argparse
import logging
import math
import signal
import threading
from pathlib import Path

from wildwalk.commands import train as train_command
from wildwalk.errors import WildwalkError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("gateway")
    g.add_argument("--listen", default="127.0.0.1:50051", metavar="HOST:PORT",
                   help="address to listen on (default: loopback only, 127.0.0.1:50051; port 0: any free port)")
    g.add_argument("--tls-dir", type=Path, default=None, metavar="DIR",
                   help="server.pem/server.key (and the ca.pem robots trust); default RUN/tls, made if missing")
    g.add_argument("--tokens", type=Path, default=None, metavar="FILE",
                   help="the learner's robot tokens, '<name> <token>' per line (default RUN/tokens.txt); "
                        "re-read on every change")
    g.add_argument("--init-tls", type=Path, default=None, metavar="DIR",
                   help="only make a CA and a server certificate in DIR, then exit")
    g.add_argument("--tls-host", action="append", default=None, metavar="NAME",
                   help="host name or IP the server certificate is for (repeatable; default localhost, 127.0.0.1, ::1)")
    g.add_argument("--add-robot", default=None, metavar="NAME",
                   help="only issue a token for robot NAME (written to --robot-token-file), then exit")
    g.add_argument("--robot-token-file", type=Path, default=None, metavar="FILE",
                   help="with --add-robot: where to write the robot's token (default RUN/robots/NAME.token)")
    g.add_argument("--revoke-robot", default=None, metavar="NAME", help="only revoke robot NAME's token, then exit")
    g.add_argument("--max-episode-mb", type=_positive_mb, default=256.0, help="largest encoded episode accepted (MB)")
    train_command.add_arguments(parser)  # the run: --run-dir, --resume, --config, --quiet, every setting
    parser.usage = ("wildwalk serve [--run-dir DIR] [--resume] [--listen HOST:PORT] [--tls-dir DIR] "
                    "[--tokens FILE] [--config FILE] [--SETTING VALUE ...]\n"
                    "       wildwalk serve --init-tls DIR [--tls-host NAME ...]\n"
                    "       wildwalk serve --run-dir DIR --add-robot NAME | --revoke-robot NAME")


def _positive_mb(text: str) -> float:
    """A size in MB: a finite number > 0 (argparse turns the ValueError into a one-line usage error)."""
    value = float(text)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(text)
    return value


_positive_mb.__name__ = "size in MB (a finite number > 0)"


def _split_address(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit():
        raise WildwalkError(f"--listen must be HOST:PORT, got {text!r}")
    return host.strip("[]") or "127.0.0.1", int(port)


def run(args: argparse.Namespace) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    from wildwalk.distributed import auth

    hosts = tuple(args.tls_host) if args.tls_host else auth.DEFAULT_HOSTS
    if args.init_tls is not None:
        paths = auth.init_tls(args.init_tls, hosts)
        print(f"TLS material in {args.init_tls}: give robots {paths['ca']} (and only that file)")
        return 0
    if args.run_dir is None and (args.tokens is None or args.tls_dir is None):
        raise WildwalkError("wildwalk serve needs --run-dir DIR (or both --tokens and --tls-dir)")
    run_dir = args.run_dir
    tokens = args.tokens or run_dir / "tokens.txt"
    if args.add_robot is not None:
        target = args.robot_token_file or (run_dir / "robots" / f"{args.add_robot}.token" if run_dir else None)
        if target is None:
            raise WildwalkError("--add-robot needs --robot-token-file FILE or --run-dir DIR")
        auth.add_robot(tokens, args.add_robot, target)
        print(f"robot {args.add_robot}: token in {target} — copy it to the robot and pass --token-file")
        return 0
    if args.revoke_robot is not None:
        found = auth.revoke_robot(tokens, args.revoke_robot)
        print(f"robot {args.revoke_robot}: " + ("token revoked" if found else f"had no token in {tokens}"))
        return 0 if found else 1

    tls_dir = args.tls_dir or run_dir / "tls"
    if not (tls_dir / auth.SERVER_CERT).exists():
        auth.init_tls(tls_dir, hosts)
    host, port = _split_address(args.listen)
    config = train_command.resolve_config(args)
    from wildwalk.distributed.learner_host import GatewayLearner

    learner = GatewayLearner(config, run_dir, auth.ServerTLS.load(tls_dir), tokens, host=host, port=port,
                             resume=args.resume, quiet=args.quiet,
                             max_episode_bytes=int(args.max_episode_mb * (1 << 20)))
    # Ctrl-C / SIGTERM: stop the gateway first (so nothing is acknowledged that the last checkpoint's logs
    # miss), then the learner, which checkpoints.
    # (in a thread: the handler runs on the learner's thread, which may hold a lock an upload in flight needs)
    stopper = lambda *_: threading.Thread(target=learner.shutdown, name="shutdown").start()  # noqa: E731
    previous = {s: signal.signal(s, stopper) for s in (signal.SIGINT, signal.SIGTERM)}
    print(f"serving on {learner.address} (TLS; robots trust {tls_dir / auth.CA_CERT}; tokens {tokens})", flush=True)
    try:
        summary = learner.run()
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    print(f"run {run_dir}: {summary['env_steps']:,} env steps, {summary['sgd_steps']:,} SGD steps, "
          f"{summary['episodes']:,} episodes in {summary['time']:.0f} s", flush=True)
    return 0
