"""``wildwalk report``: one self-contained HTML page about a run (see :mod:`wildwalk.eval.report`)."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--run-dir", type=Path, required=True, help="the run to report on")
    parser.add_argument("--out", type=Path, default=None, help="HTML file (default: RUN/report.html)")
    parser.add_argument("--episodes", type=int, default=2,
                        help="episodes per context for contexts not evaluated yet (default: 2)")
    parser.add_argument("--seed", type=int, default=12345, help="seed of the evaluation envs (default: 12345)")
    parser.add_argument("--no-video", action="store_true", help="leave the video out")
    parser.add_argument("--video-steps", type=int, default=None,
                        help="length of a newly recorded video in control steps (default: one whole episode)")


def run(args: argparse.Namespace) -> int:
    from wildwalk.eval.report import build_report

    print(build_report(args.run_dir, args.out, args.episodes, args.seed, not args.no_video, args.video_steps))
    return 0
