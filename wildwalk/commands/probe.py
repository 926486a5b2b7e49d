"""``wildwalk probe``: small excitation episodes (noise about walk-ready) from a simulated robot of a context, or
through ROS from a real or emulated OP3, into RUN/episodes — what ``wildwalk health`` and ``calibrate`` read
(:mod:`wildwalk.health.probe`)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--run-dir", type=Path, required=True, help="the run directory to write episodes/ into")
    parser.add_argument("--name", default=None,
                        help="the robot's name in the episodes (default: the context's name; op3 with --ros)")
    parser.add_argument("--context", default="robot3", help="the simulated robot's context, without --ros (robot3)")
    parser.add_argument("--ros", action="store_true", help="probe the OP3 at ROS_MASTER_URI through RosOP3")
    parser.add_argument("--stale-after", type=float, default=0.5,
                        help="with --ros: seconds before sensors count as stale (0.5: tolerant of a loaded machine)")
    parser.add_argument("--episodes", type=int, default=4, help="probe episodes (default 4)")
    parser.add_argument("--steps", type=int, default=300, help="steps per episode at most (default 300)")
    parser.add_argument("--seed", type=int, default=0)


def run(args: argparse.Namespace) -> int:
    from wildwalk.health.probe import probe_into_run

    start = time.monotonic()

    def report(i, episode) -> None:
        print(f"episode {i}: {len(episode.actions)} steps, terminated={episode.info.get('terminated')}, "
              f"invalid={episode.info.get('invalid')} ({time.monotonic() - start:.0f} s)", flush=True)

    loop = probe_into_run(args.run_dir, args.context, args.episodes, args.steps, args.seed, args.name, args.ros,
                          args.stale_after, on_episode=report)
    if loop:
        print("loop", loop, flush=True)
    return 0
