"""The one ``wildwalk`` command. Each subcommand lives in ``wildwalk/commands/<name>.py`` and provides
``add_arguments(parser)`` and ``run(args) -> int``; this module only dispatches, and imports a subcommand's
module (and so JAX or MuJoCo) only when that subcommand runs, so ``wildwalk --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from wildwalk.errors import WildwalkError

# name -> (module, one-line help). Keep in the order a new user meets them.
COMMANDS: dict[str, tuple[str, str]] = {
    "show": ("wildwalk.commands.show", "picture of the court from above beside the robot's camera view"),
    "train": ("wildwalk.commands.train", "learn to walk on one machine (actors, replay and learner in one process)"),
    "eval": ("wildwalk.commands.eval", "evaluate a run's latest policy (mean action) and print its metrics"),
    "plot": ("wildwalk.commands.plot", "learning curves of a run as PNG files (vs env steps and experiment time)"),
    "video": ("wildwalk.commands.video", "MP4 of a run's latest policy: its camera view beside a third-person view"),
    "export": ("wildwalk.commands.export", "a run's trained policy alone (no learner state): small, to share or ship"),
    "branch": ("wildwalk.commands.branch", "a copy of a run cut at one checkpoint, to resume with and without a change"),
    "report": ("wildwalk.commands.report", "one self-contained HTML page: config, curves, Table 2, trajectories, video"),
    "emulate-op3": ("wildwalk.commands.emulate_op3", "a simulated OP3 behind the real robot's ROS topics"),
    "op3-check": ("wildwalk.commands.op3_check", "drive a real or emulated OP3 in real time; print loop timing"),
    "serve": ("wildwalk.commands.serve", "learner, replay and the robot gateway on one host (robots connect with actor)"),
    "actor": ("wildwalk.commands.actor", "one robot (sim or ROS OP3) feeding a `wildwalk serve` learner over TLS"),
    "health": ("wildwalk.commands.health", "per robot and joint: servo tracking, delay, dead band; flags worn joints"),
    "probe": ("wildwalk.commands.probe", "small noise episodes about walk-ready from a robot, for health and calibrate"),
    "calibrate": ("wildwalk.commands.calibrate", "fit the simulator to one robot from its episodes (mujoco.sysid)"),
    "bench": ("wildwalk.commands.bench", "performance figures: simulation, rendering, learner, inference, replay, gateway"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="wildwalk", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.set_defaults(_module=module)
        # Arguments are added lazily in main() for the chosen command only.
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    # First pass: find the subcommand without its arguments.
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in COMMANDS:
        parser.parse_args(argv)  # prints help or the error naming the unknown command
        return 2
    name = argv[0]
    module = importlib.import_module(COMMANDS[name][0])
    cmd_parser = argparse.ArgumentParser(prog=f"wildwalk {name}", description=COMMANDS[name][1])
    module.add_arguments(cmd_parser)
    args = cmd_parser.parse_args(argv[1:])
    try:
        return int(module.run(args) or 0)
    except WildwalkError as exc:  # a user's mistake: say what, without a traceback
        print(f"wildwalk {name}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
