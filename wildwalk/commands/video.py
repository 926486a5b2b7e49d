"""``wildwalk video``: an MP4 of a run's latest policy — its camera view beside a third-person view."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from wildwalk.commands.policy_source import add_policy_source, resolve_policy_source


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_policy_source(parser, "film")
    parser.add_argument("--out", type=Path, default=None, help="MP4 file (default: RUN/videos/<context>.mp4)")
    parser.add_argument("--context", default=None,
                        help="evaluation context (see wildwalk eval --help; default: the run's training context)")
    parser.add_argument("--seed", type=int, default=12345, help="seed of the evaluation env (default: 12345)")
    parser.add_argument("--max-steps", type=int, default=None,
                        help="stop the episode after this many control steps (default: the task's episode length)")


def run(args: argparse.Namespace) -> int:
    from wildwalk.eval.video import record_video

    resolve_policy_source(args)
    out = args.out or args.run_dir / "videos" / f"{args.context or 'policy'}.mp4"
    print(json.dumps(record_video(args.run_dir, out, args.context, args.seed, args.max_steps), sort_keys=True))
    return 0
