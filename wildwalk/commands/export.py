"""``wildwalk export``: the acting part of a run's newest checkpoint as a small policy directory (see
:mod:`wildwalk.training.policy_file`) — to share, to run on a robot without the learner, or to ship in
``wildwalk/pretrained/``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from wildwalk.errors import WildwalkError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--run-dir", type=Path, required=True, help="the run whose checkpoint to export")
    parser.add_argument("--out", type=Path, required=True, help="directory to write (config.json, policy.msgpack)")
    parser.add_argument("--checkpoint", default=None, metavar="FILE",
                        help="export this checkpoint (a file name in RUN/checkpoints/) instead of the newest: the "
                             "one `wildwalk eval --select` chose")
    parser.add_argument("--eval-json", type=Path, default=None,
                        help="a `wildwalk eval --json` result of this checkpoint, recorded in provenance.json")


def run(args: argparse.Namespace) -> int:
    from wildwalk.training.policy_file import export_policy

    evaluation = None
    if args.eval_json is not None:
        try:
            evaluation = json.loads(args.eval_json.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise WildwalkError(f"--eval-json {args.eval_json}: {exc}") from exc
    print(json.dumps(export_policy(args.run_dir, args.out, evaluation, args.checkpoint), sort_keys=True))
    return 0
