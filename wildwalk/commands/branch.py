"""``wildwalk branch``: a copy of a run as it was at one checkpoint (:mod:`wildwalk.training.branch`), to resume
twice — with and without a change — for a paired comparison from the same learner and replay."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--run-dir", type=Path, required=True, help="the run to branch off (left as it is)")
    parser.add_argument("--out", type=Path, required=True, help="the new run directory (must not exist or be empty)")
    at = parser.add_mutually_exclusive_group(required=True)
    at.add_argument("--checkpoint", default=None, metavar="FILE", help="branch at this checkpoint (a file name in "
                                                                        "RUN/checkpoints/)")
    at.add_argument("--env-steps", type=int, default=None, metavar="N",
                    help="branch at the last checkpoint at or before N env steps")


def run(args: argparse.Namespace) -> int:
    from wildwalk.training.branch import branch_run

    record = branch_run(args.run_dir, args.out, checkpoint=args.checkpoint, env_steps=args.env_steps)
    print(json.dumps(record, sort_keys=True))
    print(f"resume it with: wildwalk train --resume --run-dir {args.out} [changed settings] (with --lockstep true, two "
          "branches stay one run until a changed setting first matters)")
    return 0
